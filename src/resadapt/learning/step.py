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

from collections.abc import Callable

import numpy as np

from resadapt.errors import ConfigError, ShapeError
from resadapt.learning._common import as_array, as_vector, load_kernels, positive_int
from resadapt.learning.window import SlidingWindowRidge

# layout of the kernels' settings array (mirrors _step_kernels.P_*, which needs numba)
_P_ROWS, _P_ALPHA, _P_HAVE_FILTER, _P_RATIO, _P_CHECK, _P_SIZE = 0, 1, 2, 3, 4, 5

__all__ = ["GainCheck", "MovingAverage", "ResidualStep", "SymmetricGainCheck"]

GainCheck = Callable[[np.ndarray, np.ndarray], bool]


class SymmetricGainCheck:
    """Passes when ``x' a x > min_ratio x' a_bar x`` for every x != 0 (a_bar the nominal gain).

    The right test when the nominal gain is symmetric positive definite (an inverse mass
    matrix, a rigid body's blockdiag(I/m, R I^-1 R')): a corrected gain whose symmetric part is
    not definite would push some input the wrong way, and one near singular blows up the input.
    Equivalent to the symmetric part of ``a_bar^(-1/2) a a_bar^(-1/2)`` exceeding ``min_ratio``,
    so the test does not depend on the rows' units. ``min_ratio = -inf`` turns it off.
    """

    def __init__(self, min_ratio: float = 0.0, backend: str = "auto"):
        self.min_ratio = float(min_ratio)
        self.backend = backend
        kernels = _load_step_kernels(backend)
        self._passes = (_np_symmetric_gain_passes if kernels is None
                        else kernels.symmetric_gain_passes)

    def __call__(self, a_bar: np.ndarray, a: np.ndarray) -> bool:
        return bool(self._passes(a_bar, a, self.min_ratio))

    def __repr__(self) -> str:
        return f"SymmetricGainCheck(min_ratio={self.min_ratio!r}, backend={self.backend!r})"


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

    Counters (one name each): ``learned`` (samples the learner accepted), ``refused`` (the
    learner or the finite check refused them: NaN/inf), ``skipped`` (no label could be formed:
    the difference would span a held sensor reading), ``fallbacks`` (steps whose corrected
    gain failed the check). ``rejected_samples = refused + skipped``.
    """

    def __init__(self, learner, n_inputs: int, n_outputs: int, *, learned_rows: int | None = None,
                 input_scale=None, gain_check: GainCheck | None = None,
                 filter_alpha: float = 1.0, label_average: int = 1, backend: str = "auto"):
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.learned_rows = learned_rows
        self.gain_check = gain_check
        self.filter_alpha = filter_alpha
        self.label_average = label_average
        self.backend = backend
        m = self._m = positive_int("n_inputs", n_inputs)
        d = self._d = positive_int("n_outputs", n_outputs)
        r = self._r = d if learned_rows is None else positive_int("learned_rows", learned_rows)
        if r > d:
            raise ConfigError(f"learned_rows must be <= n_outputs ({d}), got {learned_rows!r}")
        if not (0.0 < float(filter_alpha) <= 1.0):
            raise ConfigError(f"filter_alpha must be in (0, 1], got {filter_alpha!r}")
        self._alpha = float(filter_alpha)
        self._scale = (np.ones(m) if input_scale is None
                       else as_vector(np.array(input_scale, dtype=float), m, "input_scale").copy())
        self.input_scale = self._scale.copy()
        if not np.all(np.isfinite(self._scale)) or np.any(self._scale == 0.0):
            raise ConfigError(f"input_scale must be finite and non-zero, got {input_scale!r}")
        self._kernels = _load_step_kernels(backend)
        k = self._kernels
        if k is None:
            self._k_label, self._k_correct = _np_label_sample, _np_correct_model
        else:
            self._k_label, self._k_correct = k.label_sample, k.correct_model
        # the small settings the kernels read, in one array (see _step_kernels.P_*)
        self._p = np.zeros(_P_SIZE)
        self._p[_P_ROWS] = r
        self._p[_P_ALPHA] = self._alpha
        self._p[_P_RATIO] = -np.inf
        if isinstance(gain_check, SymmetricGainCheck):  # fused into the correct kernel
            self._p[_P_CHECK] = 1.0
            self._p[_P_RATIO] = gain_check.min_ratio
            self._external_check = None
        else:
            self._external_check = gain_check
        n_avg = positive_int("label_average", label_average)
        self._avg_u = MovingAverage(m, n_avg) if n_avg > 1 else None
        self._avg_pred = MovingAverage(d, n_avg) if n_avg > 1 else None
        self._pred = np.zeros(d)
        # the model this step (returned by correct) and the sample being formed / held
        self.a = np.zeros((d, m))
        self.b = np.zeros(d)
        self._forming = (np.zeros((d, m)), np.zeros(d))
        self._held = (np.zeros((d, m)), np.zeros(d))
        self.u_held = np.zeros(m)  # the input applied at the last step (physical units)
        self._have_held = False
        self._prev_fresh = True
        self.covariate = np.zeros(m)  # the last sample given to the learner (learner units)
        self.label = np.zeros(r)
        self.fallback = False  # this step's corrected gain failed the gain check
        self.set_learner(learner)
        self._zero_counters()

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
        # a compiled sliding window is labelled and advanced in one kernel call
        self._fused_learn = None
        if (self._kernels is not None and isinstance(learner, SlidingWindowRidge)
                and learner.resolved_backend == "numba"):
            self._fused_learn = self._kernels.window_learn_kernel(self._m, self._r)
            self._f, self._s = learner._f, learner._s

    def _parameters(self) -> tuple[np.ndarray, np.ndarray]:
        if self._views is not None:
            return self._views
        return self.learner.weight, self.learner.bias

    # -- the four calls of a control step --------------------------------------------------------
    def learn(self, ydd, fresh: bool = True, usable: bool = True) -> bool:
        """Label the held sample with the measured ``ydd`` (d,) and learn it; True if learned.

        ``fresh``: this step's sensor reading is new (not a held one after a fault); a label
        whose difference spans a held reading is skipped (``skipped``). ``usable`` False: the
        sample is dropped without counting (e.g. the hold-off after a biped's impact).
        ``ydd`` None: no acceleration estimate exists yet (dropped, not counted).
        """
        spans_held = not (fresh and self._prev_fresh)
        self._prev_fresh = fresh
        if not self._have_held:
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
            self.skipped += 1
            return False
        if ydd is None:
            return False
        if ydd.__class__ is not np.ndarray or ydd.ndim != 1 or ydd.shape[0] < self._r:
            ydd = as_vector(ydd, self._d, "ydd")
        if self._avg_u is not None:
            # label = ydd - mean prediction: the mean input u, and b_bar chosen so that
            # a_bar u + b_bar is the mean prediction
            np.dot(a_held, u_mean, out=self._pred)
            b_held = pred_mean - self._pred
            u_held = u_mean
        if self._fused_learn is not None:
            r = self._fused_learn(ydd, a_held, b_held, u_held, self._scale, self._p,
                                  self.covariate, self.label, self._f, self._s)
            if r > 0:
                self.learned += 1
                return True
            if r < 0:  # sizes the compiled learner was not built for
                raise ShapeError(f"ydd must have at least {self._r} entries, got {ydd.shape}")
            self.refused += 1
            return False
        if not self._k_label(ydd, a_held, b_held, u_held, self._scale, self._p,
                             self.covariate, self.label):
            self.refused += 1
            return False
        if self.learner.learn_one(self.covariate, self.label):
            self.learned += 1
            return True
        self.refused += 1
        return False

    def correct(self, a_bar: np.ndarray, b_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The corrected model (a, b) for this step, gain-checked (arrays owned by the step,
        valid until the next call); also keeps a_bar, b_bar as this step's sample."""
        if a_bar.__class__ is not np.ndarray or a_bar.shape != (self._d, self._m):
            a_bar = as_array(a_bar, (self._d, self._m), "a_bar")
        if b_bar.__class__ is not np.ndarray or b_bar.shape != (self._d,):
            b_bar = as_vector(b_bar, self._d, "b_bar")
        weight, bias = self._parameters()
        keep_a, keep_b = self._forming
        self.fallback = self._k_correct(a_bar, b_bar, weight, bias, self._scale, self._p,
                                        self.u_held, self.a, self.b, keep_a, keep_b)
        check = self._external_check
        if check is not None and not check(keep_a, self.a):
            self.fallback = True
            _np_fall_back(self.a, keep_a, self.u_held, self._r, self.b)
        if self.fallback:
            self.fallbacks += 1
        return self.a, self.b

    def hold(self, u) -> None:
        """The input u (m,) this step applied: with this step's a_bar, b_bar (from
        :meth:`correct`), the sample the next :meth:`learn` labels."""
        self.u_held[:] = u
        self._held, self._forming = self._forming, self._held
        self._have_held = True

    # -- events --------------------------------------------------------------------------------
    def permute_held_input(self, order) -> None:
        """Re-order the held input (``u_held = u_held[order]``): the inputs were relabelled,
        e.g. stance and swing legs swapped at a touchdown."""
        self.u_held[:] = self.u_held[np.asarray(order)]

    def restart_filter(self) -> None:
        """Start the sample low-pass afresh at the next learned sample."""
        self._p[_P_HAVE_FILTER] = 0.0

    def reset(self) -> None:
        """Forget everything: learner, held sample, filters, counters."""
        self.learner.reset()
        self._have_held = False
        self._prev_fresh = True
        self._p[_P_HAVE_FILTER] = 0.0
        self.u_held[:] = 0.0
        if self._avg_u is not None:
            self._avg_u.reset()
            self._avg_pred.reset()
        self._zero_counters()

    def _zero_counters(self) -> None:
        self.learned = 0
        self.refused = 0
        self.skipped = 0
        self.fallbacks = 0

    # -- inspection ----------------------------------------------------------------------------
    @property
    def rejected_samples(self) -> int:
        """Samples not learned: refused (non-finite) plus skipped (spanning a held reading)."""
        return self.refused + self.skipped

    @property
    def ready(self) -> bool:
        """True once the learner uses its fit (before that the correction is zero)."""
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
                f"label_average={self.label_average!r})")


# --------------------------------------------------------------------------- kernel selection

def _load_step_kernels(backend: str):
    """The compiled step kernels, or None for the numpy twins below (same rule as learners)."""
    if load_kernels(backend) is None:
        return None
    from resadapt.learning import _step_kernels

    return _step_kernels


# ------------------------------------------------------------------ numpy twins of the kernels

def _np_label_sample(ydd, a_held, b_held, u_held, scale, p, out_u, out_label) -> bool:
    rows, alpha = int(p[_P_ROWS]), p[_P_ALPHA]
    with np.errstate(invalid="ignore", over="ignore"):
        label = ydd[:rows] - a_held[:rows] @ u_held - b_held[:rows]
        u = u_held * scale
    if not (np.isfinite(label).all() and np.isfinite(u).all()):
        return False
    if alpha < 1.0 and p[_P_HAVE_FILTER] != 0.0:
        out_label += alpha * (label - out_label)
        out_u += alpha * (u - out_u)
    else:
        out_label[:] = label
        out_u[:] = u
    p[_P_HAVE_FILTER] = 1.0
    return True


def _np_correct_model(a_bar, b_bar, weight, bias, scale, p, u_held, out_a, out_b, keep_a,
                      keep_b) -> bool:
    rows = int(p[_P_ROWS])
    keep_a[:] = a_bar
    keep_b[:] = b_bar
    out_a[:] = a_bar
    out_b[:] = b_bar
    out_a[:rows] += np.asarray(weight) * scale
    out_b[:rows] += bias
    if p[_P_CHECK] != 0.0 and not _np_symmetric_gain_passes(keep_a, out_a, p[_P_RATIO]):
        _np_fall_back(out_a, keep_a, u_held, rows, out_b)
        return True
    return False


def _np_fall_back(a, a_bar, u_held, rows, out_b) -> None:
    out_b[:rows] += (a[:rows] - a_bar[:rows]) @ u_held
    a[:] = a_bar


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
