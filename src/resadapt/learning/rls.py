"""Recursive least squares with exponential forgetting: the classic alternative to the window."""

from __future__ import annotations

import numpy as np

from resadapt.errors import ConfigError, ShapeError
from resadapt.learning import _reference
from resadapt.learning._common import (
    as_vector,
    coerce_vector,
    load_kernels,
    min_samples_or_default,
    positive_float,
    positive_int,
    read_only,
)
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

# Default cap on trace(P), relative to its initial value (m + 1) / ridge; see the class docstring.
TRACE_CAP_FACTOR = 1e6


class RecursiveLeastSquares:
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

    def _bind(self) -> None:
        """Kernel and views of the state (rebuilt after unpickling)."""
        m, d, f, s = self._m, self._d, self._f, self._s
        kernels = load_kernels(self.backend)
        self.resolved_backend = "numpy" if kernels is None else "numba"
        self._step = _reference.rls_learn if kernels is None else kernels.rls_learn
        self._w = f[s[RO_W]:s[RO_W] + d * m].reshape(d, m)
        self._b = f[s[RO_B]:s[RO_B] + d]
        self._p = f[s[RO_P]:s[RO_P] + (m + 1) ** 2].reshape(m + 1, m + 1)
        self._views = (read_only(self._w), read_only(self._b))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_step", "_w", "_b", "_p", "_views"):
            del state[key]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def learn_one(self, u, label) -> bool:
        """Add one sample (u: (m,), label: (d,)). False if refused as non-finite."""
        try:
            r = self._step(u, label, self._f, self._s)
        except TypeError:  # not 1-D float64 arrays: lists, other dtypes, read-only, 2-D
            r = self._step(coerce_vector(u, "u"), coerce_vector(label, "label"),
                           self._f, self._s)
        if r > 0:
            return True
        if r == 0:
            return False
        raise ShapeError(
            f"learn_one expects u of shape ({self._m},) and label of shape ({self._d},), "
            f"got {np.shape(u)} and {np.shape(label)}"
        )

    def predict_one(self, u) -> np.ndarray:
        """Residual label predicted for input u: ``weight @ u + bias``, shape (d,)."""
        return self._w @ as_vector(u, self._m, "u") + self._b

    @property
    def weight(self) -> np.ndarray:
        """Residual weight (d x m), a copy; zero until ``ready``."""
        return self._w.copy()

    @property
    def bias(self) -> np.ndarray:
        """Residual bias (d,), a copy; zero until ``ready``."""
        return self._b.copy()

    def parameter_views(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-only (weight, bias) views that follow the learner, for copy-free hot paths."""
        return self._views

    @property
    def n_samples(self) -> int:
        """Samples accepted since construction or ``reset`` (memory fades; not bounded)."""
        return int(self._s[R_N])

    @property
    def n_rejected(self) -> int:
        """Samples refused as non-finite."""
        return int(self._s[R_REJECTED])

    @property
    def n_capped(self) -> int:
        """Steps at which forgetting was paused to bound trace(P)."""
        return int(self._s[R_CAPPED])

    @property
    def ready(self) -> bool:
        """True once ``min_samples`` samples were accepted."""
        return bool(self._s[R_N] >= self._min_samples)

    def reset(self) -> None:
        """Back to the prior: theta = 0, P = I / ridge, counters zero."""
        self._f[RF_HEAD_LEN:] = 0.0
        self._s[R_N:RO_P] = 0
        self._p[...] = np.eye(self._m + 1) / self._lam

    def __repr__(self) -> str:
        return (
            f"RecursiveLeastSquares(n_inputs={self.n_inputs!r}, n_outputs={self.n_outputs!r}, "
            f"forgetting={self.forgetting!r}, ridge={self.ridge!r}, "
            f"min_samples={self.min_samples!r}, backend={self.backend!r})"
        )
