"""Acceleration from measured velocities: the label's ydd is rarely measured directly."""

from __future__ import annotations

import math

import numpy as np

from resadapt.errors import ConfigError
from resadapt.learning._common import as_vector, load_kernels, positive_float, positive_int

# the state vector: previous velocity held, steps since it, estimate exists, refusals
_HAVE_LAST, _GAP, _HAVE_EST, _REJECTED, _STATE_LEN = range(5)


class FiniteDifferenceAccel:
    """Backward-difference acceleration [unit/s^2] of n velocities [unit/s] sampled every dt [s].

    ``update(v)`` returns a_t = (v_t - v_prev) / (dt * steps since v_prev), optionally through
    a first-order low-pass with cutoff ``cutoff_hz`` [Hz]:

        a_hat += alpha (a_t - a_hat),  alpha = h / (h + 1 / (2 pi cutoff_hz)),  h = that interval.

    The raw difference lags the true acceleration by half a step; the filter adds about
    1 / (2 pi cutoff_hz) seconds of lag in exchange for less noise. ``update`` returns None
    while no estimate exists (the first sample) and for a refused sample: a velocity with a
    non-finite entry is counted in ``n_rejected`` and skipped, the estimate holds, and the next
    valid sample is differenced against the last valid one over the longer interval.
    """

    def __init__(self, n: int, dt: float, cutoff_hz: float | None = None, backend: str = "auto"):
        self.n = n
        self.dt = dt
        self.cutoff_hz = cutoff_hz
        self.backend = backend
        self._n = positive_int("n", n)
        self._dt = positive_float("dt", dt)
        if cutoff_hz is not None:
            fc = positive_float("cutoff_hz", cutoff_hz)
            if fc >= 0.5 / self._dt:
                raise ConfigError(
                    f"cutoff_hz must be below the Nyquist frequency {0.5 / self._dt:g} Hz, "
                    f"got {cutoff_hz!r}"
                )
            self._tau = 1.0 / (2.0 * math.pi * fc)
        else:
            self._tau = None
        # -1: no low-pass (the kernels' encoding of tau = None)
        self._params = np.array([self._dt, -1.0 if self._tau is None else self._tau])
        self._state = np.zeros(_STATE_LEN)
        self._last = np.zeros(self._n)
        self._estimate = np.zeros(self._n)
        kernels = load_kernels(backend)
        self._kernel = _np_difference if kernels is None else _compiled_difference()
        self.reset()

    def update(self, velocity) -> np.ndarray | None:
        """Feed the velocity of this step; the acceleration estimate (n,) or None (see class)."""
        v = velocity
        if v.__class__ is not np.ndarray or v.dtype != np.float64 or v.shape != (self._n,):
            v = as_vector(velocity, self._n, "velocity")
        if self._kernel(v, self._state, self._last, self._estimate, self._params):
            return self._estimate.copy()
        return None

    @property
    def ready(self) -> bool:
        """True once an estimate exists (from the second valid sample on)."""
        return bool(self._state[_HAVE_EST])

    @property
    def kernel_arrays(self) -> tuple[np.ndarray, ...] | None:
        """``(state, last, estimate, params)``, the arrays :func:`compiled_difference` updates
        in place: a compiled caller runs ``kernel(v, *kernel_arrays)`` (True: ``estimate``
        holds this step's acceleration), which is :meth:`update` without its Python call and
        copy. None on the numpy backend."""
        if self._kernel is _np_difference:
            return None
        return self._state, self._last, self._estimate, self._params

    @property
    def value(self) -> np.ndarray | None:
        """The latest estimate (a copy), or None."""
        return self._estimate.copy() if self.ready else None

    @property
    def n_rejected(self) -> int:
        """Velocities refused as non-finite since construction or ``reset``."""
        return int(self._state[_REJECTED])

    def reset(self) -> None:
        """Forget the previous velocity and the estimate."""
        self._state[:] = 0.0
        self._last[:] = 0.0
        self._estimate[:] = 0.0

    def __repr__(self) -> str:
        return (f"FiniteDifferenceAccel(n={self.n!r}, dt={self.dt!r}, "
                f"cutoff_hz={self.cutoff_hz!r}, backend={self.backend!r})")


def _np_difference(v, state, last, estimate, params) -> bool:
    """One update of the difference (see the class) on its state; True if an estimate exists
    after it. The compiled twin below does the same in one call."""
    if not np.isfinite(v).all():
        state[_REJECTED] += 1
        state[_GAP] += 1
        return False
    if not state[_HAVE_LAST]:
        last[:] = v
        state[_HAVE_LAST] = 1.0
        state[_GAP] = 0.0
        return False
    h = params[0] * (state[_GAP] + 1)
    raw = (v - last) / h
    last[:] = v
    state[_GAP] = 0.0
    tau = params[1]
    if tau < 0 or not state[_HAVE_EST]:
        estimate[:] = raw
    else:
        estimate[:] = estimate + (h / (h + tau)) * (raw - estimate)
    state[_HAVE_EST] = 1.0
    return True


_COMPILED = None


def compiled_difference():
    """The compiled kernel of :meth:`FiniteDifferenceAccel.update` (see ``kernel_arrays``)."""
    return _compiled_difference()


def _compiled_difference():
    """The numba twin of :func:`_np_difference` (compiled on first use, cached on disk)."""
    global _COMPILED
    if _COMPILED is None:
        import numba

        @numba.njit(cache=True)
        def difference(v, state, last, estimate, params):
            n = v.shape[0]
            for i in range(n):
                if not np.isfinite(v[i]):
                    state[_REJECTED] += 1
                    state[_GAP] += 1
                    return False
            if state[_HAVE_LAST] == 0.0:
                for i in range(n):
                    last[i] = v[i]
                state[_HAVE_LAST] = 1.0
                state[_GAP] = 0.0
                return False
            h = params[0] * (state[_GAP] + 1)
            tau = params[1]
            filt = tau >= 0 and state[_HAVE_EST] != 0.0
            gain = h / (h + tau) if filt else 1.0
            for i in range(n):
                raw = (v[i] - last[i]) / h
                last[i] = v[i]
                if filt:
                    estimate[i] = estimate[i] + gain * (raw - estimate[i])
                else:
                    estimate[i] = raw
            state[_GAP] = 0.0
            state[_HAVE_EST] = 1.0
            return True

        _COMPILED = difference
    return _COMPILED


class MeasuredAccel:
    """Acceleration read directly from sensors (an accelerometer, a differenced gyro), as the
    label's ydd: the mean of the last ``window`` readings of n values.

    ``update(a)`` returns that mean (n,), or None until ``window`` consecutive finite readings
    exist: a reading with a non-finite entry (not measured yet, a sensor fault) restarts the
    count, so a returned mean never spans one. The mean of the readings over the last
    ``window`` control steps is what a learner pairs with the mean of the same steps' inputs
    and nominal predictions (``ResidualStep(label_average=window)``): for ``window`` > 1 it
    trades a delay of (window - 1) / 2 steps, matched on both sides, for noise reduced by
    sqrt(window).
    """

    def __init__(self, n: int, window: int = 1):
        self.n = n
        self.window = window
        self._n = positive_int("n", n)
        self._window = positive_int("window", window)
        self._buffer = np.zeros((self._window, self._n))
        self._count = 0
        self._head = 0
        self.n_rejected = 0

    def update(self, accel) -> np.ndarray | None:
        """Feed this step's reading; the mean of the last ``window`` readings, or None."""
        a = accel
        if a.__class__ is not np.ndarray or a.dtype != np.float64 or a.shape != (self._n,):
            a = as_vector(accel, self._n, "accel")
        if not np.isfinite(a).all():
            self.n_rejected += 1
            self._count = 0
            return None
        self._buffer[self._head] = a
        self._head = (self._head + 1) % self._window
        self._count = min(self._count + 1, self._window)
        if self._count < self._window:
            return None
        return self._buffer.mean(axis=0)

    @property
    def ready(self) -> bool:
        """True once ``window`` consecutive finite readings exist."""
        return self._count == self._window

    def reset(self) -> None:
        """Forget the readings."""
        self._buffer[:] = 0.0
        self._count = self._head = 0

    def __repr__(self) -> str:
        return f"MeasuredAccel(n={self.n!r}, window={self.window!r})"
