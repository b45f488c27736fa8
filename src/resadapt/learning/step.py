"""The paper's per-step loop, once: :class:`ResidualStep` around any control-affine model.

A controller that uses ydd = a u + b (d outputs y, m inputs u) gets the online residual of
Sun et al. (2021) by four calls per control step::

    step = ResidualStep(learner, n_inputs=m, n_outputs=d)          # once
    step.learn(ydd_measured, fresh)     # label the sample held from the last step, learn it
    a, b = step.correct(a_bar, b_bar)   # a_bar + a_res, b_bar + b_res, gain-checked
    u = solve_for_input(a, b)           # the controller's own law or QP
    step.hold(u)                        # u and this step's a_bar, b_bar: the next label's sample

Evaluate the way the robot runs: the sample (u_t, a_bar_t, b_bar_t) is labelled only once
ydd over [t, t+1] has been measured, at step t+1, and the correction used at step t is fitted
on samples up to t-1.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from resadapt.errors import ConfigError, ShapeError
from resadapt.learning._common import F64, as_vector, load_kernels, positive_int
from resadapt.learning._layout import (
    F_RIDGE,
    F_RIDGE_BIAS,
    O_B,
    O_C,
    O_MU,
    O_NU,
    O_W,
    O_X,
    S_MIN,
    S_N,
)
from resadapt.learning._step_layout import (
    _EVENTS,
    CHECK_HURWITZ,
    CHECK_SYMMETRIC,
    DEFINITE_RTOL,
    GATE_REFUSED,
    GATE_SHRUNK,
    GATE_USED,
    P_ALPHA,
    P_CHECK,
    P_EIG_BEHIND,
    P_EVENT,
    P_EXCITATION,
    P_FALLBACK_NOW,
    P_FALLBACKS,
    P_FLOOR,
    P_GATE_HOLD,
    P_GATE_K,
    P_GATE_NOMINAL,
    P_GATE_RUN,
    P_GATED,
    P_GATED_NOW,
    P_HAVE_EIG,
    P_HAVE_FILTER,
    P_HAVE_HELD,
    P_INNOVATION,
    P_LEARNED,
    P_LEARNED_NOW,
    P_MODEL_READY,
    P_OWN_FIT,
    P_PARITY,
    P_PREV_FRESH,
    P_RATIO,
    P_REFUSED,
    P_ROWS,
    P_SCALE_ALPHA,
    P_SCALE_N,
    P_SCALE_WARMUP,
    P_SHRUNK,
    P_SHRUNK_NOW,
    P_SIZE,
    P_SKIPPED,
    P_WARM,
    P_WINDOW_STATS,
    T_A_BAR,
    T_B_BAR,
    T_F,
    T_F_LEN,
    T_S,
    T_S_LEN,
    T_SIZE,
    T_WS,
    T_WS_LEN,
    T_YDD,
    workspace_layout,
)
from resadapt.learning.window import SlidingWindowRidge

__all__ = ["GATE_REFUSED", "GATE_SHRUNK", "GATE_USED", "GainCheck", "HurwitzGainCheck",
           "MovingAverage", "ResidualStep", "SymmetricGainCheck", "trust_options"]

GainCheck = Callable[[np.ndarray, np.ndarray], bool]
_ND = np.ndarray


def kernel_ready(ydd, a_bar, b_bar, shape_y: tuple, shape_a: tuple) -> bool:
    """True when the label ``ydd`` and the model ``a_bar``, ``b_bar`` are already what the
    compiled update takes unchanged: float64 C arrays of shapes ``shape_y``, ``shape_a``,
    ``shape_y``. The common case of an update's argument check, as one expression (no array
    is converted or copied); anything else goes through ``ResidualStep._checked``, which
    converts or raises ShapeError."""
    return (ydd.__class__ is _ND and a_bar.__class__ is _ND and b_bar.__class__ is _ND
            and F64 is ydd.dtype is a_bar.dtype is b_bar.dtype
            and ydd.shape == shape_y and a_bar.shape == shape_a and b_bar.shape == shape_y
            and ydd.flags.c_contiguous and a_bar.flags.c_contiguous
            and b_bar.flags.c_contiguous)

# The innovation scale: averaged over this many samples first, then a running mean with this
# half-life in samples (a window's worth at the paper's k = 100: slower than a push, faster
# than a gait change).
SCALE_WARMUP = 10
SCALE_HALFLIFE = 50.0


def trust_options(learner_config) -> dict:
    """The trust settings of a ``LearnerConfig`` (``learner.*`` keys) as ResidualStep
    keyword arguments, so every robot builds its step from the same keys. The excitation floor
    and the warm start act on a sliding window's statistics: for another method they are off
    (set explicitly, the run refuses them, ``experiments.run.METHOD_KEYS``)."""
    window = learner_config.method == "window"
    return {"gate": learner_config.gate, "gate_hold": learner_config.gate_hold,
            "gate_nominal": learner_config.gate_nominal,
            "excitation_floor": learner_config.excitation_floor if window else 0.0,
            "warm_start": learner_config.warm_start if window else 0}



class SymmetricGainCheck:
    """Passes when ``x' a x > min_ratio x' a_bar x`` for every x != 0 (a_bar the nominal gain).

    The right test when the nominal gain is symmetric positive definite (an inverse mass
    matrix, a rigid body's blockdiag(I/m, R I^-1 R')): a corrected gain whose symmetric part is
    not definite would push some input the wrong way, and one near singular blows up the input.
    Equivalent to the symmetric part of ``a_bar^(-1/2) a a_bar^(-1/2)`` exceeding ``min_ratio``,
    so the test does not depend on the rows' units. ``min_ratio = -inf`` turns it off.
    """

    kind = CHECK_SYMMETRIC

    def __init__(self, min_ratio: float = 0.0, backend: str = "auto"):
        self.min_ratio = float(min_ratio)
        self.backend = backend
        kernels = _load_step_kernels(backend)
        self._passes = (_np_symmetric_gain_passes if kernels is None
                        else kernels.symmetric_gain_passes)

    def __call__(self, a_bar: np.ndarray, a: np.ndarray) -> bool:
        return bool(self._passes(a_bar, a, self.min_ratio))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(min_ratio={self.min_ratio!r}, backend={self.backend!r})"


class HurwitzGainCheck(SymmetricGainCheck):
    """Passes when every eigenvalue of ``G = a_bar^-1 a`` has real part > ``min_ratio``.

    For nominal gains that are not symmetric (RABBIT's L_g L_f y): relative to the nominal
    gain, G is I where the residual adds nothing and 1/s along an input direction that is s
    times heavier or weaker; an eigenvalue near or below 0 means a window the inputs did not
    excite, and an input pushed the wrong way. 4 x 4 gains are decided without an eigenvalue
    solver (Routh-Hurwitz on det(s I + G - r I)); other sizes use one. ``-inf`` turns it off.
    """

    kind = CHECK_HURWITZ

    def __init__(self, min_ratio: float = 0.0, backend: str = "auto"):
        super().__init__(min_ratio, backend)
        kernels = _load_step_kernels(backend)
        self._passes = (_np_hurwitz_gain_passes if kernels is None
                        else kernels.hurwitz_gain_passes)


class MovingAverage:
    """Mean of the last ``window`` vectors (running sum, re-summed exactly once per window)."""

    def __init__(self, n: int, window: int):
        self.window = positive_int("window", window)
        self.buffer = np.zeros((self.window, n))
        self.total = np.zeros(n)
        self.count = 0
        self.head = 0
        self.mean = np.zeros(n)

    def push(self, x) -> np.ndarray:
        """Add ``x``; the mean of the last ``window`` vectors pushed (a view, overwritten)."""
        old = self.buffer[self.head]
        self.total -= old
        old[:] = x
        self.total += old
        self.head = (self.head + 1) % self.window
        self.count = min(self.count + 1, self.window)
        if self.head == 0 and self.count == self.window:
            self.total[:] = self.buffer.sum(axis=0)
        self.mean[:] = self.total / self.count
        return self.mean

    def reset(self) -> None:
        self.buffer[:] = 0.0
        self.total[:] = 0.0
        self.mean[:] = 0.0
        self.count = self.head = 0


class ResidualStep:
    """One controller's online residual: the held sample, learning, correction, gain check.

    The model is ydd = (a_bar + a_res) u + (b_bar + b_res) with a_bar (d x m), b_bar (d,) from
    any nominal model, fresh every step. ``learner`` (any online learner: ``learn_one``,
    ``predict_one``, ``weight``, ``bias``, ``ready``; e.g. ``SlidingWindowRidge(m, r)``) fits
    the residual of the first ``learned_rows`` rows r (default d; the other rows keep the
    nominal model) on samples

        covariate = u * input_scale,     label = ydd - (a_bar u + b_bar)          (paper eq. 5)

    so a_res = weight * input_scale per column, b_res = bias. ``input_scale`` (m,) puts the
    inputs into units in which one ridge constant suits every column (default ones).

    Options, each off by default:

    - ``gain_check(a_bar, a) -> bool``: when the corrected gain fails it, the step uses the
      nominal gain with the corrected model's value at the last input as offset,
      ``a = a_bar, b = b_bar + a_res u_prev + b_res`` (counted in ``fallbacks``). See
      :class:`SymmetricGainCheck`.
    - ``filter_alpha`` < 1: covariate and label pass through the same first-order low-pass
      (gain per sample; :meth:`restart_filter` restarts it). The model is linear in the sample,
      so the filtered pair obeys the same weight and bias; the filter removes what is faster
      than the residual can follow.
    - ``label_average`` = n > 1: for a measured ydd that is itself a mean over the last n steps
      (a moving-average velocity estimate differenced), the covariate is the mean of the last n
      inputs and the label ydd minus the mean of the last n nominal predictions, so label and
      covariate describe the same interval.
    - ``input_lag`` = L > 0 [control periods, may be fractional]: the measured ydd describes
      the plant L periods behind the input just held (a sensor delay makes the reading old, an
      actuation delay makes the command arrive late; L = (d_sensor + d_actuation) / period).
      The held input becomes the one the plant was actually driven by over the labelled
      interval, ``(1 - f) u[k - n] + f u[k - n - 1]`` with n = floor(L), f = L - n (inputs
      before the first one are zero: the motors had no command yet); the model is affine in
      u, so the time-weighted mean is exact. The gain check's fallback offset uses it too.
      The first samples, whose interval starts before the first held input (the reading then
      was of the robot before the run, or of motors not yet commanded), are dropped uncounted.

    Trust (Theorem 1 of the paper bounds the model error by a term in 1/sigma_min of the
    window's centred inputs; a push is a burst of innovation). Every step records the window's
    ``excitation`` (that sigma_min, in the learner's covariate units; window learners only),
    the ``innovation`` |label - prediction of the model in use| of its sample and its
    ``gate_state`` (used, shrunk, refused). Three mechanisms act on them, each off at 0:

    - ``gate`` = k: a sample whose innovation exceeds k robust sigmas in some row (per-row
      scale tracked over the accepted samples) is kept out of the window, at most
      ``gate_hold`` samples in a row (a lasting change is learned after that);
    - ``excitation_floor`` = tau (covariate units, rms per sample): the scatter's eigenvalues
      below n tau^2 are raised to it, so the weight along a direction the window did not
      excite shrinks toward zero and the bias carries the mean (window learners);
    - ``warm_start`` = n0: the fit is used from n0 window samples on instead of the learner's
      min_samples, with the ridge scaled by min_samples / n until then (window learners).

    With the floor or the warm start the step fits its own model on the learner's window
    statistics (``weight``, ``bias``, ``a_res`` are that model); otherwise the learner's.

    Counters (one name each): ``learned`` (samples the learner accepted), ``refused`` (the
    learner or the finite check refused them: NaN/inf), ``skipped`` (no label could be formed:
    the difference would span a held sensor reading), ``fallbacks`` (steps whose corrected
    gain failed the check), ``gated`` (samples kept out by the innovation test), ``shrunk``
    (steps whose model had a floored direction). ``rejected_samples = refused + skipped``.
    """

    def __init__(self, learner, n_inputs: int, n_outputs: int, *, learned_rows: int | None = None,
                 input_scale=None, gain_check: GainCheck | None = None,
                 filter_alpha: float = 1.0, label_average: int = 1, input_lag: float = 0.0,
                 backend: str = "auto", gate: float = 0.0, gate_hold: int = 100,
                 excitation_floor: float = 0.0, warm_start: int = 0, gate_nominal: bool = True):
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.learned_rows = learned_rows
        self.gain_check = gain_check
        self.filter_alpha = filter_alpha
        self.label_average = label_average
        self.input_lag = input_lag
        self.backend = backend
        self.gate = gate
        self.gate_hold = gate_hold
        self.excitation_floor = excitation_floor
        self.warm_start = warm_start
        m = self._m = positive_int("n_inputs", n_inputs)
        d = self._d = positive_int("n_outputs", n_outputs)
        r = self._r = d if learned_rows is None else positive_int("learned_rows", learned_rows)
        if r > d:
            raise ConfigError(f"learned_rows must be <= n_outputs ({d}), got {learned_rows!r}")
        if not (0.0 < float(filter_alpha) <= 1.0):
            raise ConfigError(f"filter_alpha must be in (0, 1], got {filter_alpha!r}")
        scale = (np.ones(m) if input_scale is None
                 else as_vector(np.array(input_scale, dtype=float), m, "input_scale"))
        if not np.all(np.isfinite(scale)) or np.any(scale == 0.0):
            raise ConfigError(f"input_scale must be finite and non-zero, got {input_scale!r}")
        n_avg = positive_int("label_average", label_average)
        if not (0.0 <= float(input_lag) < math.inf):
            raise ConfigError(f"input_lag must be a finite number >= 0, got {input_lag!r}")
        gate_k = _non_negative("gate", gate)
        hold = positive_int("gate_hold", gate_hold)
        tau = _non_negative("excitation_floor", excitation_floor)
        warm = positive_int("warm_start", warm_start, minimum=0)
        if warm == 1:
            raise ConfigError("warm_start must be 0 (off) or >= 2 samples (a fit needs two)")
        self._kernels = _load_step_kernels(backend)
        k = self._kernels
        if k is None:
            self._k_label, self._k_correct = _np_label_sample, _np_correct_model
            self._k_innov = _np_innovation_test
        else:
            self._k_label, self._k_correct = k.label_sample, k.correct_model
            self._k_innov = k.innovation_test

        # one float workspace for every small array, so a kernel call passes it once
        lay = workspace_layout(m, d, r)
        ws = self._ws = np.zeros(lay["size"])
        self._p = ws[:P_SIZE]
        ws[P_ROWS] = r
        ws[P_ALPHA] = float(filter_alpha)
        ws[P_RATIO] = -np.inf
        ws[P_PREV_FRESH] = 1.0
        ws[P_GATE_K] = gate_k
        ws[P_GATE_HOLD] = hold
        ws[P_SCALE_ALPHA] = 1.0 - 0.5 ** (1.0 / SCALE_HALFLIFE)
        ws[P_SCALE_WARMUP] = SCALE_WARMUP
        ws[P_FLOOR] = tau * tau
        ws[P_WARM] = warm
        ws[P_GATE_NOMINAL] = float(bool(gate_nominal))
        self.gate_nominal = gate_nominal
        self._own_fit = tau > 0.0 or warm > 0
        ws[P_EXCITATION] = np.nan
        ws[P_INNOVATION] = np.nan
        self._external_check = None
        if gain_check is not None:
            kind = getattr(gain_check, "kind", None)
            if kind in (CHECK_SYMMETRIC, CHECK_HURWITZ):  # built in: fused into the kernels
                ws[P_CHECK] = kind
                ws[P_RATIO] = gain_check.min_ratio
            else:
                self._external_check = gain_check

        def block(name, shape):
            o = lay[name]
            return ws[o:o + int(np.prod(shape))].reshape(shape)

        self._scale = block("scale", (m,))
        self._scale[:] = scale
        self.input_scale = self._scale.copy()  # the learner's units of u: covariate = u * this
        self.u_held = block("u_held", (m,))  # the input applied at the last step
        self._slots = ((block("slot0_a", (d, m)), block("slot0_b", (d,))),
                       (block("slot1_a", (d, m)), block("slot1_b", (d,))))
        self.a = block("a", (d, m))  # the model this step (returned by correct / update)
        self.b = block("b", (d,))
        self.covariate = block("covariate", (m,))  # the last sample given to the learner
        self.label = block("label", (r,))
        self._w_own, self._b_own = block("w_own", (r, m)), block("b_own", (r,))
        self._innov, self._iscale = block("innov", (r,)), block("iscale", (r,))
        self._check_work = block("check_work", (3 * max(d, m) ** 2,))
        self._fit_blocks = tuple(ws[lay[name]:lay[name] + size] for name, size in (
            ("eig_v", m * m), ("eig_l", m), ("c_eff", m * m), ("g", m * m), ("z", m * r),
            ("dinv", m)))
        self._avg_u = MovingAverage(m, n_avg) if n_avg > 1 else None
        self._avg_pred = MovingAverage(d, n_avg) if n_avg > 1 else None
        self._pred = np.zeros(d)
        self._no_ydd = np.zeros(d)
        self._pending = 0  # 1 after hold(): the forming sample becomes the held one
        # the shapes every call checks its arguments against (see update)
        self._shape_y, self._shape_a, self._shape_u = (d,), (d, m), (m,)
        self._table = np.zeros(T_SIZE, dtype=np.int64)  # see _bind
        # the inputs of the last n + 2 holds, newest last (only with an input lag)
        self._lag = None
        if input_lag > 0.0:
            n_lag = int(math.floor(input_lag))
            self._lag = (n_lag, float(input_lag) - n_lag, np.zeros((n_lag + 2, m)))
            # holds needed before a held sample's interval lies inside the run
            self._lag_needed = n_lag + 1 + (self._lag[1] > 0.0)
            self._lag_count = 0
        # hold's one-test path (see hold): not with a lag, nor for m = 1 (a (1, 1) u passes it)
        self._hold_len = m if m > 1 and self._lag is None else -1
        self.set_learner(learner)
        if self._own_fit and self._window is None:
            raise ConfigError("excitation_floor and warm_start need a sliding-window learner "
                              f"(learner.method=window), got {type(learner).__name__}")

    # -- the learner ---------------------------------------------------------------------------
    def set_learner(self, learner) -> None:
        """Use ``learner`` from now on (its own samples and parameters; e.g. a saved window)."""
        for attr, want in (("n_inputs", self._m), ("n_outputs", self._r)):
            have = getattr(learner, attr, want)
            if have != want:
                raise ConfigError(f"learner has {attr}={have!r}, the residual step needs {want}")
        self.learner = learner
        views = getattr(learner, "parameter_views", None)
        self._views = views() if callable(views) else None
        # the sliding window whose statistics give the excitation and the own fit (also
        # inside a label-clipping wrapper)
        window = learner if isinstance(learner, SlidingWindowRidge) else getattr(
            learner, "__dict__", {}).get("learner")
        self._window = window if isinstance(window, SlidingWindowRidge) else None
        p = self._p
        p[P_WINDOW_STATS] = float(self._window is not None)
        # a learner without a window (swapped in later: a stub, a restored RLS) is used as it
        # is; the constructor refuses floor and warm start without one
        p[P_OWN_FIT] = float(self._own_fit and self._window is not None)
        if self._window is not None:
            numpy = self._kernels is None or self._window.resolved_backend != "numba"
            self._k_fit = _np_trust_fit if numpy else self._kernels.trust_fit
            self._k_excitation = _np_excitation_now if numpy else self._kernels.excitation_now
        p[P_HAVE_EIG] = 0.0
        p[P_EIG_BEHIND] = 0.0
        self._refit()
        # a compiled sliding window is labelled, advanced and read in one kernel call
        self._fused = None
        self._bound = self._seen = None
        if (self._kernels is not None and isinstance(learner, SlidingWindowRidge)
                and learner.resolved_backend == "numba" and self._avg_u is None
                and self._external_check is None):
            self._fused = self._kernels.update_kernel(self._m, self._d, self._r)
            self._f, self._s = learner._f, learner._s
            self._bound_kernel = self._kernels.bound_update_kernel(self._m, self._d, self._r)
            self._address_own_arrays()

    def _address_own_arrays(self) -> None:
        """The addresses of the step's and the learner's arrays in the table, nothing of the
        caller's bound. (A step cannot be pickled or copied: it holds its kernel module. One
        that could would have to call this on its copy, whose arrays live elsewhere.)"""
        self._bound = self._seen = None
        table = self._table
        table[:] = 0
        for at, length, x in ((T_WS, T_WS_LEN, self._ws), (T_F, T_F_LEN, self._f),
                              (T_S, T_S_LEN, self._s)):
            table[at], table[length] = x.ctypes.data, x.size

    def _bind(self, ydd, a_bar, b_bar) -> None:
        """After a compiled update: when the caller passed these same arrays last time too (a
        controller's own buffers, filled in place), point the address table at them, so that
        later updates with them are one call of one argument. The step keeps them referenced
        (alive, and their memory unmoved: numpy refuses to resize a referenced array).

        The arrays come checked (float64, C order, the step's shapes: :meth:`_checked`); one
        the check had to convert is a new array every call, so it is never seen twice and
        never bound (the table must not point at a temporary copy)."""
        seen = self._seen
        if seen is None or ydd is not seen[0] or a_bar is not seen[1] or b_bar is not seen[2]:
            self._seen = (ydd, a_bar, b_bar)
            return
        table = self._table
        table[T_YDD] = ydd.ctypes.data
        table[T_A_BAR] = a_bar.ctypes.data
        table[T_B_BAR] = b_bar.ctypes.data
        self._bound = seen

    def _checked(self, method: str, ydd, a_bar=None, b_bar=None):
        """``(ydd, a_bar, b_bar)`` as float64 C arrays of shapes (d,), (d, m), (d,), before any
        state changes; ShapeError naming the call, the argument, the expected and the given
        shape. ``ydd`` None stays None (no estimate yet); ``a_bar`` None: only ydd is checked.
        Arrays that are already what the kernels take pass unchanged (one test each); others
        are converted as ``np.asarray(x, dtype=float, order="C")`` does (lists, tuples, other
        dtypes, strided views), so they give the numbers the equal float64 array gives."""
        if ydd is not None and not (ydd.__class__ is np.ndarray and ydd.dtype is F64
                                    and ydd.shape == self._shape_y and ydd.flags.c_contiguous):
            ydd = _as_f64(ydd, self._shape_y, method, "ydd")
        if a_bar is None:
            return ydd, None, None
        if not (a_bar.__class__ is np.ndarray and a_bar.dtype is F64
                and a_bar.shape == self._shape_a and a_bar.flags.c_contiguous):
            a_bar = _as_f64(a_bar, self._shape_a, method, "a_bar")
        if not (b_bar.__class__ is np.ndarray and b_bar.dtype is F64
                and b_bar.shape == self._shape_y and b_bar.flags.c_contiguous):
            b_bar = _as_f64(b_bar, self._shape_y, method, "b_bar")
        return ydd, a_bar, b_bar

    def _refit(self) -> None:
        """Excitation and own fit from the learner's window as it is now."""
        p = self._p
        if self._window is None:
            p[P_MODEL_READY] = float(self.learner.ready)
            return
        w = self._window
        self._k_fit(w._f, w._s, p, *self._fit_blocks, self._w_own.reshape(-1), self._b_own,
                    self._m, self._r)

    def _parameters(self) -> tuple[np.ndarray, np.ndarray]:
        if self._p[P_OWN_FIT]:
            return self._w_own, self._b_own
        if self._views is not None:
            return self._views
        return self.learner.weight, self.learner.bias

    def _take_held(self) -> None:
        """The sample formed before the last ``hold`` becomes the held one (done lazily, by the
        next step's first call, so that ``hold`` is one copy)."""
        if self._pending:
            p = self._p
            p[P_PARITY] = 1.0 - p[P_PARITY]
            p[P_HAVE_HELD] = 1.0
            self._pending = 0

    @property
    def _held(self) -> tuple[np.ndarray, np.ndarray]:
        return self._slots[(int(self._p[P_PARITY]) + self._pending) % 2]

    @property
    def _forming(self) -> tuple[np.ndarray, np.ndarray]:
        return self._slots[(1 + int(self._p[P_PARITY]) + self._pending) % 2]

    # -- a control step ------------------------------------------------------------------------
    def update(self, ydd, a_bar: np.ndarray, b_bar: np.ndarray, fresh: bool = True,
               usable: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`learn` then :meth:`correct` in one call, the corrected (a, b) of this step;
        for a compiled sliding window, one compiled call. ``learned_now`` says whether the held
        sample was learned, ``fallback`` whether the gain check failed.

        Arguments, as in every call of the step (``learn``, ``correct``, ``hold``,
        ``begin_update``): ``ydd`` (d,) or None, ``a_bar`` (d, m), ``b_bar`` (d,). Anything
        numpy reads as a float64 array of that shape is accepted (lists, tuples, float32 or
        int arrays, strided views: converted, the same numbers as the equal float64 array);
        another shape raises :class:`~resadapt.errors.ShapeError` naming the expected and the
        given shape, before anything changes (the held sample, the counters, the learner).
        Non-finite values are data, not misuse: the sample is refused (``refused``).

        The same three float64 C arrays given twice in a row (a controller's buffers, filled
        in place) are bound: from then on a call with them is one identity test and one
        compiled call, checked when they were bound."""
        bound = self._bound
        if bound is not None and ydd is bound[0] and a_bar is bound[1] and b_bar is bound[2]:
            # the arrays of the address table (see _bind): begin_update, then one call
            if self._lag is not None and self._lag_count < self._lag_needed:
                usable = False
            self._ws[P_EVENT] = _EVENTS[fresh][usable][1][self._pending]
            self._pending = 0
            self._bound_kernel(self._table)  # shapes checked when bound
            return self.a, self.b
        if not kernel_ready(ydd, a_bar, b_bar, self._shape_y, self._shape_a):
            ydd, a_bar, b_bar = self._checked("update", ydd, a_bar, b_bar)
        fused = self._fused
        if fused is None:
            if self._lag is not None and self._lag_count < self._lag_needed:
                usable = False
            self._learn(ydd, fresh, usable)
            return self._correct(a_bar, b_bar)
        pending = self._pending
        if ydd is None:
            self._begin(None, fresh, usable)
            ok = fused(self._no_ydd, a_bar, b_bar, self._ws, self._f, self._s)
        else:
            if self._lag is not None and self._lag_count < self._lag_needed:
                usable = False
            self._ws[P_EVENT] = _EVENTS[fresh][usable][1][pending]
            self._pending = 0
            ok = fused(ydd, a_bar, b_bar, self._ws, self._f, self._s)
        if ok < 0:  # not after the check above; the kernel changed nothing, nor does this
            self._pending = pending
            raise ShapeError(f"update: the compiled step refused ydd {np.shape(ydd)}, a_bar "
                             f"{a_bar.shape}, b_bar {b_bar.shape}")
        if ydd is not None:
            self._bind(ydd, a_bar, b_bar)
        return self.a, self.b

    def compiled_update(self):
        """``(kernel, ws, f, s)`` when this step's :meth:`update` is one compiled call, else
        None: ``kernel(ydd, a_bar, b_bar, ws, f, s)`` (float64 C arrays; returns < 0 on a
        shape error, having changed nothing) is that call, so a robot's own compiled step can
        make it inside its kernel. Call :meth:`begin_update` first each step and pass the label
        it returns; the arrays stay valid until :meth:`set_learner`."""
        if self._fused is None:
            return None
        return self._fused, self._ws, self._f, self._s

    def begin_update(self, ydd, fresh: bool = True, usable: bool = True) -> np.ndarray:
        """The Python part of a compiled :meth:`update`: records in ``ws`` what this step's
        sample is (fresh, usable, labelled; a hold since the last step) and returns the label
        array the kernel takes (``ydd`` as a float64 C array, or zeros when there is no
        estimate yet). ``ydd`` is checked as in :meth:`update`, before anything is recorded."""
        if ydd is not None and not (ydd.__class__ is np.ndarray and ydd.dtype is F64
                                    and ydd.shape == self._shape_y and ydd.flags.c_contiguous):
            ydd = _as_f64(ydd, self._shape_y, "begin_update", "ydd")
        return self._begin(ydd, fresh, usable)

    def _begin(self, ydd, fresh, usable) -> np.ndarray:
        """:meth:`begin_update` on a checked ``ydd``."""
        if self._lag is not None and self._lag_count < self._lag_needed:
            usable = False
        have = ydd is not None
        self._ws[P_EVENT] = _EVENTS[fresh][usable][have][self._pending]
        self._pending = 0
        return ydd if have else self._no_ydd

    def learn(self, ydd, fresh: bool = True, usable: bool = True) -> bool:
        """Label the held sample with the measured ``ydd`` (d,) and learn it; True if learned.

        ``fresh``: this step's sensor reading is new (not a held one after a fault); a label
        whose difference spans a held reading is skipped (``skipped``). ``usable`` False: the
        sample is dropped without counting (e.g. the hold-off after a biped's impact).
        ``ydd`` None: no acceleration estimate exists yet (dropped, not counted). ``ydd`` is
        checked as in :meth:`update` (also when the sample is dropped), before anything changes.
        """
        ydd = self._checked("learn", ydd)[0]
        return self._learn(ydd, fresh, usable)

    def _learn(self, ydd, fresh, usable) -> bool:
        """:meth:`learn` on a checked ``ydd``."""
        self._take_held()
        p = self._p
        p[P_LEARNED_NOW] = 0.0
        p[P_GATED_NOW] = 0.0
        p[P_INNOVATION] = np.nan
        if self._lag is not None and self._lag_count < self._lag_needed:
            usable = False
        spans_held = not (fresh and p[P_PREV_FRESH])
        p[P_PREV_FRESH] = float(bool(fresh))
        if not p[P_HAVE_HELD]:
            return False
        a_held, b_held = self._held
        u_held = self.u_held
        if self._avg_u is not None:
            np.dot(a_held, u_held, out=self._pred)
            self._pred += b_held
            u_mean = self._avg_u.push(u_held)
            pred_mean = self._avg_pred.push(self._pred)
        if not usable:
            return False
        if spans_held:
            p[P_SKIPPED] += 1
            return False
        if ydd is None:
            return False
        if self._avg_u is not None:
            # label = ydd - mean prediction: the mean input u, and b_bar chosen so that
            # a_bar u + b_bar is the mean prediction
            np.dot(a_held, u_mean, out=self._pred)
            b_held = pred_mean - self._pred
            u_held = u_mean
        if not self._k_label(ydd, a_held, b_held, u_held, self._scale, p, self.covariate,
                             self.label, self._innov):
            p[P_REFUSED] += 1
            return False
        weight, bias = self._parameters()
        if not self._k_innov(self.covariate, self.label, np.asarray(weight), np.asarray(bias), p,
                             self._innov, self._iscale):
            p[P_GATED] += 1
            p[P_GATED_NOW] = 1.0
            return False
        if self.learner.learn_one(self.covariate, self.label):
            p[P_LEARNED] += 1
            p[P_LEARNED_NOW] = 1.0
            self._refit()
            return True
        p[P_REFUSED] += 1
        return False

    def correct(self, a_bar: np.ndarray, b_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The corrected model (a, b) for this step, gain-checked (arrays owned by the step,
        valid until the next call); also keeps a_bar, b_bar as this step's sample. ``a_bar``
        (d, m), ``b_bar`` (d,) are checked as in :meth:`update`, before anything changes."""
        _, a_bar, b_bar = self._checked("correct", None, a_bar, b_bar)
        return self._correct(a_bar, b_bar)

    def _correct(self, a_bar, b_bar) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`correct` on checked arrays."""
        self._take_held()
        weight, bias = self._parameters()
        keep_a, keep_b = self._forming
        fell_back = self._k_correct(a_bar, b_bar, weight, bias, self._scale, self._p,
                                    self.u_held, self.a, self.b, keep_a, keep_b,
                                    self._check_work)
        check = self._external_check
        if check is not None and not check(keep_a, self.a):
            fell_back = True
            _np_fall_back(self.a, keep_a, self.u_held, self._r, self.b)
        self._p[P_FALLBACK_NOW] = float(fell_back)
        if fell_back:
            self._p[P_FALLBACKS] += 1
        if self._p[P_SHRUNK_NOW]:
            self._p[P_SHRUNK] += 1
        return self.a, self.b

    def hold(self, u) -> None:
        """The input u (m,) this step applied: with this step's a_bar, b_bar (from
        :meth:`correct` or :meth:`update`), the sample the next step labels. ``u`` is anything
        numpy reads as m numbers (a list, another dtype: the same values as the equal float64
        array); another shape raises ShapeError before anything changes."""
        try:
            # one test: numpy would broadcast a (1,) u silently (without a lag and for m > 1;
            # otherwise _hold_len is -1 and every u takes the checked path)
            if len(u) == self._hold_len:
                self.u_held[...] = u  # [...] costs about half of [:] on a small array
                self._pending = 1
                return
        except (TypeError, ValueError):  # a scalar, a column, not numbers: the checked path
            pass
        u = _as_f64(u, self._shape_u, "hold", "u")  # raises on any other shape
        if self._lag is None:
            self.u_held[...] = u
        else:
            self._hold_lagged(u)
        self._pending = 1

    def _hold_lagged(self, u) -> None:
        """Push ``u`` into the input history; hold the input of the labelled interval."""
        n, f, past = self._lag
        self._lag_count += 1
        past[:-1] = past[1:]
        past[-1] = u
        self.u_held[:] = past[-1 - n]
        if f > 0.0:
            self.u_held *= 1.0 - f
            self.u_held += f * past[-2 - n]

    # -- events --------------------------------------------------------------------------------
    def permute_held_input(self, order) -> None:
        """Re-order the held input (``u_held = u_held[order]``): the inputs were relabelled,
        e.g. stance and swing legs swapped at a touchdown."""
        self.u_held[:] = self.u_held[np.asarray(order)]
        if self._lag is not None:
            past = self._lag[2]
            past[:] = past[:, np.asarray(order)]

    def restart_filter(self) -> None:
        """Start the sample low-pass afresh at the next learned sample."""
        self._p[P_HAVE_FILTER] = 0.0

    def reset(self) -> None:
        """Forget everything: learner, held sample, filters, counters."""
        self.learner.reset()
        self._pending = 0
        p = self._p
        for i in (P_HAVE_HELD, P_HAVE_FILTER, P_LEARNED, P_REFUSED, P_SKIPPED, P_FALLBACKS,
                  P_LEARNED_NOW, P_FALLBACK_NOW, P_SCALE_N, P_GATE_RUN, P_HAVE_EIG, P_GATED,
                  P_SHRUNK, P_GATED_NOW, P_SHRUNK_NOW, P_EIG_BEHIND):
            p[i] = 0.0
        p[P_PREV_FRESH] = 1.0
        p[P_INNOVATION] = np.nan
        self._iscale[:] = 0.0
        self._refit()
        self.u_held[:] = 0.0
        if self._lag is not None:
            self._lag[2][:] = 0.0
            self._lag_count = 0
        if self._avg_u is not None:
            self._avg_u.reset()
            self._avg_pred.reset()

    # -- counters and inspection ---------------------------------------------------------------
    @property
    def learned(self) -> int:
        """Samples the learner accepted."""
        return int(self._p[P_LEARNED])

    @property
    def refused(self) -> int:
        """Samples refused as non-finite (by the label check or the learner)."""
        return int(self._p[P_REFUSED])

    @property
    def skipped(self) -> int:
        """Samples not labelled because the difference would span a held sensor reading."""
        return int(self._p[P_SKIPPED])

    @property
    def fallbacks(self) -> int:
        """Steps whose corrected gain failed the gain check."""
        return int(self._p[P_FALLBACKS])

    @property
    def fallback(self) -> bool:
        """This step's corrected gain failed the gain check (the nominal gain was used)."""
        return bool(self._p[P_FALLBACK_NOW])

    @property
    def learned_now(self) -> bool:
        """This step learned the held sample."""
        return bool(self._p[P_LEARNED_NOW])

    @property
    def gated(self) -> int:
        """Samples kept out of the window by the innovation test."""
        return int(self._p[P_GATED])

    @property
    def shrunk(self) -> int:
        """Control steps whose model had a direction floored for lack of excitation."""
        return int(self._p[P_SHRUNK])

    @property
    def excitation(self) -> float:
        """sigma_min of the window's centred covariates (learner units) now; NaN while no fit
        is in use or the learner keeps no window. Computed when read (the control step computes
        it only when its fit needs it): one warm-started Jacobi sweep of the window's m x m
        scatter when the window moved since the last read."""
        p = self._p
        if p[P_EIG_BEHIND]:
            w = self._window
            v, lam, c_eff, g = self._fit_blocks[:4]
            return float(self._k_excitation(w._f, w._s, p, v, lam, g, c_eff, self._m))
        return float(p[P_EXCITATION])

    @property
    def innovation(self) -> float:
        """|label - prediction| of this step's sample (label units); NaN: no sample."""
        return float(self._p[P_INNOVATION])

    @property
    def gate_state(self) -> int:
        """This step: GATE_REFUSED (its sample kept out by the innovation test), GATE_SHRUNK
        (the model in use has a floored direction) or GATE_USED."""
        p = self._p
        if p[P_GATED_NOW]:
            return GATE_REFUSED
        return GATE_SHRUNK if p[P_SHRUNK_NOW] else GATE_USED

    def diagnostics(self) -> dict[str, float]:
        """This step's trust channels, as every robot's run records them."""
        return {"residual_excitation": self.excitation, "residual_innovation": self.innovation,
                "residual_gate": float(self.gate_state)}

    @property
    def rejected_samples(self) -> int:
        """Samples not learned: refused (non-finite) plus skipped (spanning a held reading)."""
        return self.refused + self.skipped

    @property
    def ready(self) -> bool:
        """True once the correction is a fit (before that it is zero): the learner's, or with
        a warm start the step's own from ``warm_start`` samples on."""
        if self._p[P_OWN_FIT]:
            return bool(self._p[P_MODEL_READY])
        return bool(self.learner.ready)

    @property
    def weight(self) -> np.ndarray:
        """The learner's weight (r x m, learner units), a copy."""
        return np.array(self._parameters()[0])

    @property
    def bias(self) -> np.ndarray:
        """The learner's bias (r,), a copy."""
        return np.array(self._parameters()[1])

    def parameter_norms(self) -> tuple[float, float]:
        """(|weight|, |bias|), Frobenius and Euclidean, in the learner's units."""
        w, b = self._parameters()
        return float(np.linalg.norm(w)), float(np.linalg.norm(b))

    def a_res(self) -> np.ndarray:
        """The learned correction of a (d x m) in the model's units: weight * input_scale on
        the learned rows, zero elsewhere."""
        out = np.zeros((self._d, self._m))
        out[:self._r] = np.asarray(self._parameters()[0]) * self._scale
        return out

    def b_res(self) -> np.ndarray:
        """The learned correction of b (d,): the bias on the learned rows, zero elsewhere."""
        out = np.zeros(self._d)
        out[:self._r] = self._parameters()[1]
        return out

    def __repr__(self) -> str:
        return (f"ResidualStep({self.learner!r}, n_inputs={self.n_inputs!r}, "
                f"n_outputs={self.n_outputs!r}, learned_rows={self.learned_rows!r}, "
                f"gain_check={self.gain_check!r}, filter_alpha={self.filter_alpha!r}, "
                f"label_average={self.label_average!r}, input_lag={self.input_lag!r}, "
                f"gate={self.gate!r}, "
                f"gate_hold={self.gate_hold!r}, excitation_floor={self.excitation_floor!r}, "
                f"warm_start={self.warm_start!r}, gate_nominal={self.gate_nominal!r})")


# --------------------------------------------------------------------------- kernel selection

def _load_step_kernels(backend: str):
    """The compiled step kernels, or None for the numpy twins below (same rule as learners)."""
    if load_kernels(backend) is None:
        return None
    from resadapt.learning import _step_kernels

    return _step_kernels


def _non_negative(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number >= 0 (0 = off), got {value!r}") from None
    if not (0.0 <= x < math.inf):
        raise ConfigError(f"{name} must be a finite number >= 0 (0 = off), got {value!r}")
    return x


def _as_f64(x, shape: tuple[int, ...], method: str, name: str) -> np.ndarray:
    """``x`` as a float64 C array of exactly ``shape`` (converted as ``np.asarray(x,
    dtype=float, order="C")``); ShapeError naming ``method``, ``name``, the expected and the
    given shape (or what could not be read as numbers)."""
    try:
        out = np.asarray(x, dtype=np.float64, order="C")
    except (TypeError, ValueError):
        raise ShapeError(f"{method}: {name} must be numbers of shape {shape}, got "
                         f"{type(x).__name__} {_short(x)}") from None
    if out.shape != shape:
        raise ShapeError(f"{method}: {name} must have shape {shape}, got {out.shape}")
    return out


def _short(x) -> str:
    text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


# ------------------------------------------------------------------ numpy twins of the kernels

_SIGMA_PER_MEAN_ABS = math.sqrt(math.pi / 2.0)
_MIN_SCALE = 1e-9


def _np_innovation_test(cov, label, w, b, p, e, iscale) -> bool:
    with np.errstate(invalid="ignore", over="ignore"):
        e[:] = label - (w @ cov + b)
        norm2 = float(e @ e)
    p[P_INNOVATION] = math.sqrt(norm2) if math.isfinite(norm2) else norm2
    if not math.isfinite(norm2) or not p[P_MODEL_READY]:
        return True
    n = p[P_SCALE_N]
    warm = n >= p[P_SCALE_WARMUP]
    k = p[P_GATE_K]
    sigma = np.maximum(iscale, _MIN_SCALE) * _SIGMA_PER_MEAN_ABS
    zmax = float(np.max(np.abs(e) / sigma))
    if not warm:
        iscale += (np.abs(e) - iscale) / (n + 1.0)
    else:
        a = np.abs(e)
        if k > 0.0:
            a = np.minimum(a, k * sigma)
        iscale += p[P_SCALE_ALPHA] * (a - iscale)
    p[P_SCALE_N] = n + 1.0
    if warm and k > 0.0:
        if zmax > k:
            if p[P_GATE_RUN] < p[P_GATE_HOLD]:
                p[P_GATE_RUN] += 1.0
                return False
        else:
            p[P_GATE_RUN] = 0.0
    return True


def _np_certainly_definite(c) -> bool:
    """numpy twin of the compiled ``certainly_definite`` (full symmetric ``c``)."""
    trace = float(np.trace(c))
    if not trace > 0.0:
        return False
    try:
        root = np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        return False
    inv_root = np.linalg.inv(root)
    return float(np.sum(inv_root * inv_root)) * DEFINITE_RTOL * trace < 1.0


def _np_scatter(f, s, m) -> np.ndarray:
    oc = int(s[O_C])
    c = np.tril(f[oc:oc + m * m].reshape(m, m))
    return c + np.tril(c, -1).T


def _np_excitation_step(c, p, v, lam) -> float:
    lam_all, vec = np.linalg.eigh(c)
    lam[:] = lam_all
    v[:] = vec.reshape(-1)
    p[P_HAVE_EIG] = 1.0
    p[P_EIG_BEHIND] = 0.0
    lmin = float(lam_all.min())
    p[P_EXCITATION] = math.sqrt(max(lmin, 0.0))
    return lmin


def _np_excitation_now(f, s, p, v, lam, _a, _t, m) -> float:
    if p[P_EIG_BEHIND] > 0.0:
        _np_excitation_step(_np_scatter(f, s, m), p, v, lam)
    return p[P_EXCITATION]


def _np_trust_fit(f, s, p, v, lam, _c_eff, _g, _z, _dinv, w_own, b_own, m, r) -> None:
    # the work blocks of the compiled twin are not needed: numpy allocates
    n, n_min = int(s[S_N]), int(s[S_MIN])
    own = p[P_OWN_FIT] != 0.0
    p[P_SHRUNK_NOW] = 0.0
    warm_at = min(int(p[P_WARM]), n_min) if own and p[P_WARM] > 0 else n_min
    ready = n >= max(warm_at, 2)
    p[P_MODEL_READY] = float(ready)
    if not ready:
        p[P_EXCITATION] = np.nan
        p[P_EIG_BEHIND] = 0.0
        if own:
            w_own[:] = 0.0
            b_own[:] = 0.0
        return
    c = _np_scatter(f, s, m)
    ow, ob = int(s[O_W]), int(s[O_B])
    if not own or (p[P_FLOOR] == 0.0 and n >= n_min and _np_certainly_definite(c)):
        p[P_EIG_BEHIND] += 1.0
        if own:
            w_own[:] = f[ow:ow + r * m]
            b_own[:] = f[ob:ob + r]
        return
    lmin = _np_excitation_step(c, p, v, lam)
    lam_all, vec = lam.copy(), v.reshape(m, m)
    ridge = f[F_RIDGE] * (n_min / n if n < n_min else 1.0)
    floor = n * p[P_FLOOR]
    shrunk = floor > lmin
    if not shrunk and n >= n_min:
        w_own[:] = f[ow:ow + r * m]
        b_own[:] = f[ob:ob + r]
        return
    p[P_SHRUNK_NOW] = float(shrunk)
    add = np.maximum(floor - lam_all, 0.0)
    c_full = c + (vec * add) @ vec.T
    omu, onu, ox = int(s[O_MU]), int(s[O_NU]), int(s[O_X])
    mu, nu = f[omu:omu + m], f[onu:onu + r]
    x = f[ox:ox + m * r].reshape(m, r)
    lb = f[F_RIDGE_BIAS]
    cb = n * lb / (n + lb)
    gm = c_full + ridge * np.eye(m) + cb * np.outer(mu, mu)
    wt = np.linalg.solve(gm, x + cb * np.outer(mu, nu))
    w_own[:] = wt.T.reshape(-1)
    b_own[:] = (nu - wt.T @ mu) * (n / (n + lb))



def _np_label_sample(ydd, a_held, b_held, u_held, scale, p, out_u, out_label, _pred) -> bool:
    rows, alpha = int(p[P_ROWS]), p[P_ALPHA]
    with np.errstate(invalid="ignore", over="ignore"):
        label = ydd[:rows] - a_held[:rows] @ u_held - b_held[:rows]
        u = u_held * scale
    if not (np.isfinite(label).all() and np.isfinite(u).all()):
        return False
    if alpha < 1.0 and p[P_HAVE_FILTER] != 0.0:
        out_label += alpha * (label - out_label)
        out_u += alpha * (u - out_u)
    else:
        out_label[:] = label
        out_u[:] = u
    p[P_HAVE_FILTER] = 1.0
    return True


def _np_correct_model(a_bar, b_bar, weight, bias, scale, p, u_held, out_a, out_b, keep_a,
                      keep_b, _work) -> bool:
    rows = int(p[P_ROWS])
    if p[P_GATE_NOMINAL] and p[P_GATED_NOW]:
        rows = 0
    keep_a[:] = a_bar
    keep_b[:] = b_bar
    out_a[:] = a_bar
    out_b[:] = b_bar
    out_a[:rows] += np.asarray(weight)[:rows] * scale
    out_b[:rows] += np.asarray(bias)[:rows]
    if not _np_gain_passes(int(p[P_CHECK]), keep_a, out_a, p[P_RATIO]):
        _np_fall_back(out_a, keep_a, u_held, rows, out_b)
        return True
    return False


def _np_fall_back(a, a_bar, u_held, rows, out_b) -> None:
    out_b[:rows] += (a[:rows] - a_bar[:rows]) @ u_held
    a[:] = a_bar


def _np_gain_passes(kind, a_bar, a, ratio) -> bool:
    if kind == CHECK_SYMMETRIC:
        return _np_symmetric_gain_passes(a_bar, a, ratio)
    if kind == CHECK_HURWITZ:
        return _np_hurwitz_gain_passes(a_bar, a, ratio)
    return True


def _np_hurwitz_gain_passes(a_bar, a, ratio) -> bool:
    if ratio == -np.inf:
        return True
    if not (np.isfinite(a_bar).all() and np.isfinite(a).all()):
        return False
    try:
        g = np.linalg.solve(a_bar, a)
    except np.linalg.LinAlgError:
        return False
    return bool(np.all(np.linalg.eigvals(g).real > ratio))


def _np_symmetric_gain_passes(a_bar, a, ratio) -> bool:
    if ratio == -np.inf:
        return True
    with np.errstate(invalid="ignore", over="ignore"):
        s = a - ratio * a_bar
        s = 0.5 * (s + s.T)
    if not np.isfinite(s).all():
        return False
    try:
        np.linalg.cholesky(s)
    except np.linalg.LinAlgError:
        return False
    return True
