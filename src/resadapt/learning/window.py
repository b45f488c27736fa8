"""Exact sliding-window ridge regression, the learner of the paper (Sun et al. 2021, II-B)."""

from __future__ import annotations

import numpy as np

from resadapt.learning import _reference
from resadapt.learning._common import min_samples_or_default, positive_float, positive_int
from resadapt.learning._layout import (
    F_CHURN_RATIO,
    F_HEAD_LEN,
    F_PIVOT_RTOL,
    F_RIDGE,
    F_RIDGE_BIAS,
    O_B,
    O_L,
    O_U,
    O_W,
    S_HEAD,
    S_K,
    S_MIN,
    S_N,
    S_REBUILD_EVERY,
    S_REBUILDS,
    S_REJECTED,
    window_layout,
)
from resadapt.learning._protocol import FlatStateLearner

# Rebuild the statistics from the ring buffer once the mass added and removed since the last
# rebuild exceeds this many times what is left (cancellation would cost about log10 of it in
# digits): bounds the relative round-off of the scatters near CHURN_RATIO * eps.
CHURN_RATIO = 100.0
# Default period of the exact recomputation, in windows (see the class docstring).
REBUILD_WINDOWS = 16
# Cholesky pivots below this times the largest diagonal entry are floored (numerically singular
# windows only: the ridge already makes the exact matrix positive definite).
PIVOT_RTOL = 1e-14
# Default warm-up: the residual is used once the window holds min(k, WARMUP_CAP) samples. For
# k <= 100 that is the full window (the paper's rule: zero residual until k samples exist); a
# longer window is used as a growing window from 100 samples on, the sample count of the paper's own
# k = 100 fits. Waiting for a full k = 1000 window (1 s at 1 kHz) outlasts the nominal RABBIT
# controller under mass2x (falls at 1.09 s), yet the paper reports k = 1000 walking. docs/biped.md.
WARMUP_CAP = 100


def window_settings(window, ridge, min_samples, rebuild_every) -> tuple[int, float, int, int]:
    """Validated (window k, ridge, min_samples, rebuild period) with their defaults filled in.

    Shared with ``BatchedSlidingWindowRidge``, whose robots must match single learners.
    """
    k = positive_int("window", window, minimum=2)
    lam = positive_float("ridge", ridge)
    n_min = min_samples_or_default(min_samples, min(k, WARMUP_CAP), maximum=k)
    every = (REBUILD_WINDOWS * k if rebuild_every is None
             else positive_int("rebuild_every", rebuild_every))
    return k, lam, n_min, every


class SlidingWindowRidge(FlatStateLearner):
    """Ridge regression on the last ``window`` samples, updated in O((m+1)^2 d) per sample.

    After every accepted ``learn_one`` the parameters solve, on the samples s in the window,

        min_{W, b}  sum_s ||label_s - W u_s - b||^2 + ridge ||W||_F^2  (+ ridge ||b||^2)

    the last term only if ``regularize_bias``. Weight W is d x m (``n_outputs`` x ``n_inputs``),
    bias b has d entries. Until ``min_samples`` samples (default: ``min(window, 100)``, see
    ``WARMUP_CAP``) have been seen, both are zero. For window <= 100 that is the full window
    (the paper's rule: the residual is zero until k samples exist); a longer window departs from
    it on purpose and fits the samples it holds from sample 100 on (a growing window until full).

    How: the window's means mu (of u), nu (of labels) and centered scatters C_uu, C_ul are kept
    by Welford-style rank-one updates (add the new sample, remove the oldest from the ring
    buffer). Centering keeps the statistics accurate when inputs carry large offsets. With
    n samples and lambda_b = ridge if ``regularize_bias`` else 0, c = n lambda_b / (n + lambda_b),

        (C_uu + ridge I + c mu mu') W' = C_ul + c mu nu',    b = n / (n + lambda_b) (nu - W mu),

    solved by an m x m Cholesky shared by the d outputs. Round-off of the add/remove updates is
    wiped by recomputing the statistics exactly from the ring buffer every ``rebuild_every``
    samples (default: 16 windows, so amortized O(m (m + d)) per sample), and also early when
    the mass that went through the window since the last rebuild exceeds ``CHURN_RATIO`` times
    what is left (a large transient leaving the window): the parameters then stay within
    round-off of a batch fit for any number of steps.

    Samples with a non-finite entry (or one above 1e150 in magnitude) are refused: ``learn_one``
    returns False, counts them in ``n_rejected`` and leaves everything else untouched. Wrong
    shapes raise ``ShapeError``.

    ``weight`` and ``bias`` return copies (safe to keep); ``parameter_views()`` returns
    read-only views that follow the learner, for hot paths that read them every step.

    ``backend``: ``"numba"`` (one fused compiled call per sample, about 0.5 us at m = d = 6),
    ``"numpy"`` (the readable reference) or ``"auto"`` (numba if importable). The numba kernel
    is compiled for the sizes (m, d) at the first construction and cached on disk, so a new
    size costs a few seconds once per machine.
    """

    _N, _REJECTED, _O_W, _O_B = S_N, S_REJECTED, O_W, O_B
    _REPR_ARGS = ("n_inputs", "n_outputs", "window", "ridge", "regularize_bias", "min_samples",
                  "backend")

    def __init__(
        self,
        n_inputs: int,
        n_outputs: int,
        window: int = 100,
        ridge: float = 1e-3,
        regularize_bias: bool = False,
        min_samples: int | None = None,
        backend: str = "auto",
        rebuild_every: int | None = None,
    ):
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.window = window
        self.ridge = ridge
        self.regularize_bias = regularize_bias
        self.min_samples = min_samples
        self.backend = backend
        self.rebuild_every = rebuild_every

        m = positive_int("n_inputs", n_inputs)
        d = positive_int("n_outputs", n_outputs)
        k, lam, self._min_samples, every = window_settings(window, ridge, min_samples,
                                                           rebuild_every)

        s, size = window_layout(m, d, k)
        s[S_MIN], s[S_REBUILD_EVERY] = self._min_samples, every
        f = np.zeros(size)
        f[F_RIDGE] = lam
        f[F_RIDGE_BIAS] = lam if regularize_bias else 0.0
        f[F_CHURN_RATIO] = CHURN_RATIO
        f[F_PIVOT_RTOL] = PIVOT_RTOL
        self._f, self._s = f, s
        self._m, self._d = m, d
        self._bind()

    def _select_step(self, kernels):
        if kernels is None:
            return _reference.window_learn
        return kernels.window_kernel(self._m, self._d)

    @property
    def n_samples(self) -> int:
        """Samples in the window now (at most ``window``)."""
        return int(self._s[S_N])

    @property
    def n_rebuilds(self) -> int:
        """Exact recomputations of the window statistics so far (diagnostic)."""
        return int(self._s[S_REBUILDS])

    def window_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the (u, label) samples in the window, oldest first: (n, m), (n, d)."""
        m, d, k, n = self._m, self._d, int(self._s[S_K]), self.n_samples
        ou, ol = int(self._s[O_U]), int(self._s[O_L])
        u = self._f[ou:ou + k * m].reshape(k, m)
        y = self._f[ol:ol + k * d].reshape(k, d)
        order = np.arange(n) if n < k else (np.arange(k) + int(self._s[S_HEAD])) % k
        return u[order].copy(), y[order].copy()

    def reset(self) -> None:
        """Forget every sample and counter; parameters back to zero."""
        self._f[F_HEAD_LEN:] = 0.0
        self._s[S_N:O_U] = 0
