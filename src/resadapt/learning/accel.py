"""Acceleration from measured velocities: the label's ydd is rarely measured directly."""

from __future__ import annotations

import math

import numpy as np

from resadapt.errors import ConfigError
from resadapt.learning._common import as_vector, positive_float, positive_int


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

    def __init__(self, n: int, dt: float, cutoff_hz: float | None = None):
        self.n = n
        self.dt = dt
        self.cutoff_hz = cutoff_hz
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
        self.reset()

    def update(self, velocity) -> np.ndarray | None:
        """Feed the velocity of this step; the acceleration estimate (n,) or None (see class)."""
        v = as_vector(velocity, self._n, "velocity")
        if not np.isfinite(v).all():
            self.n_rejected += 1
            self._gap += 1
            return None
        if self._last is None:
            self._last = v.copy()
            self._gap = 0
            return None
        h = self._dt * (self._gap + 1)
        raw = (v - self._last) / h
        self._last[:] = v
        self._gap = 0
        if self._tau is None or self._estimate is None:
            self._estimate = raw
        else:
            self._estimate = self._estimate + (h / (h + self._tau)) * (raw - self._estimate)
        return self._estimate.copy()

    @property
    def ready(self) -> bool:
        """True once an estimate exists (from the second valid sample on)."""
        return self._estimate is not None

    @property
    def value(self) -> np.ndarray | None:
        """The latest estimate (a copy), or None."""
        return None if self._estimate is None else self._estimate.copy()

    def reset(self) -> None:
        """Forget the previous velocity and the estimate."""
        self._last: np.ndarray | None = None
        self._estimate: np.ndarray | None = None
        self._gap = 0
        self.n_rejected = 0

    def __repr__(self) -> str:
        return f"FiniteDifferenceAccel(n={self.n!r}, dt={self.dt!r}, cutoff_hz={self.cutoff_hz!r})"
