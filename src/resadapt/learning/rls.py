"""Recursive least squares with exponential forgetting: the classic alternative to the window."""

from __future__ import annotations

import numpy as np

from resadapt.errors import ConfigError
from resadapt.learning import _reference
from resadapt.learning._common import min_samples_or_default, positive_float, positive_int
from resadapt.learning._layout import (
    R_CAPPED,
    R_MIN,
    R_N,
    R_REJECTED,
    RF_FORGETTING,
    RF_HEAD_LEN,
    RF_RIDGE,
    RF_TRACE_CAP,
    RO_B,
    RO_P,
    RO_W,
    rls_layout,
)
from resadapt.learning._protocol import FlatStateLearner

# Default cap on trace(P), relative to its initial value (m + 1) / ridge; see the class docstring.
TRACE_CAP_FACTOR = 1e6


class RecursiveLeastSquares(FlatStateLearner):
    """Exponentially weighted ridge regression, updated in O((m+1)^2 + (m+1) d) per sample.

    With z = [u; 1], theta = [W'; b'] ((m+1) x d) and forgetting factor beta, after t samples

        theta_t = argmin  sum_s beta^(t-s) ||label_s - theta' z_s||^2 + beta^t ridge ||theta||^2

    (the prior shrinks weight and bias alike and fades like the data). The textbook recursion
    keeps P = (beta^t ridge I + sum_s beta^(t-s) z_s z_s')^-1:

        g = P z / (beta + z' P z),  theta += g (label - theta' z)',  P = (P - g z' P) / beta.

    Without excitation P grows like beta^-t ("covariance windup") and would overflow after
    some 10^5 steps at beta = 0.99; the division by beta is therefore skipped whenever it would
    take trace(P) above ``max_trace`` (default 1e6 times its initial value), counted in
    ``n_capped``. Until then the closed form above holds exactly.

    Weight and bias are zero until ``min_samples`` samples (default m + 1, the number of
    parameters per output) were accepted. Non-finite samples are refused (``learn_one``
    returns False, ``n_rejected`` counts them), wrong shapes raise ``ShapeError``.
    """

    _N, _REJECTED, _O_W, _O_B = R_N, R_REJECTED, RO_W, RO_B
    _REPR_ARGS = ("n_inputs", "n_outputs", "forgetting", "ridge", "min_samples", "backend")
    _TRANSIENT = (*FlatStateLearner._TRANSIENT, "_p")

    def __init__(
        self,
        n_inputs: int,
        n_outputs: int,
        forgetting: float = 0.99,
        ridge: float = 1e-3,
        min_samples: int | None = None,
        backend: str = "auto",
        max_trace: float | None = None,
    ):
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.forgetting = forgetting
        self.ridge = ridge
        self.min_samples = min_samples
        self.backend = backend
        self.max_trace = max_trace

        m = positive_int("n_inputs", n_inputs)
        d = positive_int("n_outputs", n_outputs)
        beta = positive_float("forgetting", forgetting)
        if beta > 1.0:
            raise ConfigError(f"forgetting must be in (0, 1], got {forgetting!r}")
        self._lam = positive_float("ridge", ridge)
        self._min_samples = min_samples_or_default(min_samples, m + 1)
        cap = (TRACE_CAP_FACTOR * (m + 1) / self._lam if max_trace is None
               else positive_float("max_trace", max_trace))

        s, size = rls_layout(m, d)
        s[R_MIN] = self._min_samples
        f = np.zeros(size)
        f[RF_RIDGE], f[RF_FORGETTING], f[RF_TRACE_CAP] = self._lam, beta, cap
        self._f, self._s = f, s
        self._m, self._d = m, d
        self._bind()
        self.reset()

    def _select_step(self, kernels):
        return _reference.rls_learn if kernels is None else kernels.rls_learn

    def _bind(self) -> None:
        super()._bind()
        m = self._m
        self._p = self._f[self._s[RO_P]:self._s[RO_P] + (m + 1) ** 2].reshape(m + 1, m + 1)

    @property
    def n_samples(self) -> int:
        """Samples accepted since construction or ``reset`` (memory fades; not bounded)."""
        return int(self._s[R_N])

    @property
    def n_capped(self) -> int:
        """Steps at which forgetting was paused to bound trace(P)."""
        return int(self._s[R_CAPPED])

    def reset(self) -> None:
        """Back to the prior: theta = 0, P = I / ridge, counters zero."""
        self._f[RF_HEAD_LEN:] = 0.0
        self._s[R_N:RO_P] = 0
        self._p[...] = np.eye(self._m + 1) / self._lam
