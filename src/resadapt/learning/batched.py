"""N independent sliding-window ridge learners stepped together (sweeps, many robots)."""

from __future__ import annotations

import numpy as np

from resadapt.errors import ShapeError
from resadapt.learning._common import as_array, load_kernels, positive_int, read_only
from resadapt.learning._protocol import constructor_repr
from resadapt.learning.window import CHURN_RATIO, PIVOT_RTOL, SlidingWindowRidge, window_settings

# robots per cache-resident chunk of the compiled kernel (chunks run in parallel threads)
CHUNK = 128


class BatchedSlidingWindowRidge:
    """``n_robots`` independent ``SlidingWindowRidge`` learners with a leading robot axis.

    ``learn(u, label)`` takes u (N, m) and label (N, d) and updates every robot whose row is
    finite (and, if given, whose ``mask`` entry is True); rows with a non-finite entry are
    refused for that robot alone and counted in its ``n_rejected``. Each robot's parameters
    equal those of a single ``SlidingWindowRidge`` fed the same rows (bitwise with the numba
    backend; the numpy backend literally holds N single learners).

    The compiled kernel stores the state robot-last and vectorizes across robots, in chunks
    of ``CHUNK`` robots spread over numba's threads when ``parallel`` (numba.set_num_threads
    sets how many). On a machine whose cores are already busy (e.g. one sweep worker per core)
    pass ``parallel=False``: oversubscribed threads wait on each other.
    """

    def __init__(
        self,
        n_robots: int,
        n_inputs: int,
        n_outputs: int,
        window: int = 100,
        ridge: float = 1e-3,
        regularize_bias: bool = False,
        min_samples: int | None = None,
        backend: str = "auto",
        rebuild_every: int | None = None,
        parallel: bool = True,
    ):
        self.n_robots = n_robots
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.window = window
        self.ridge = ridge
        self.regularize_bias = regularize_bias
        self.min_samples = min_samples
        self.backend = backend
        self.rebuild_every = rebuild_every
        self.parallel = parallel

        self._n = positive_int("n_robots", n_robots)
        self._m = m = positive_int("n_inputs", n_inputs)
        self._d = d = positive_int("n_outputs", n_outputs)
        self._k, self._lam, self._min_samples, self._every = window_settings(
            window, ridge, min_samples, rebuild_every)
        self._lb = self._lam if regularize_bias else 0.0
        self.resolved_backend = "numpy" if load_kernels(backend) is None else "numba"
        if self.resolved_backend == "numpy":
            self._singles = [
                SlidingWindowRidge(m, d, window, ridge, regularize_bias, min_samples,
                                   backend="numpy", rebuild_every=rebuild_every)
                for _ in range(self._n)
            ]
        else:
            self._allocate()
            self._bind()
        self._all = np.ones(self._n, dtype=np.bool_)

    # ---- state -----------------------------------------------------------------------------
    def _allocate(self) -> None:
        from resadapt.learning._kernels_batched import STATE_FIELDS, WORK_FIELDS, allocate

        n, m, d, k = self._n, self._m, self._d, self._k
        self._state = allocate(n, m, d, k, STATE_FIELDS)
        self._work = allocate(n, m, d, k, WORK_FIELDS)
        self._st = dict(zip(STATE_FIELDS, self._state, strict=True))
        self._accepted = np.zeros(n, dtype=np.bool_)

    def _bind(self) -> None:
        """The compiled kernel and read-only views (rebuilt after unpickling)."""
        from resadapt.learning._kernels_batched import rows_kernel

        self._kernel = rows_kernel(self._m, self._d, bool(self.parallel))
        self._views = (read_only(self._st["weight"]), read_only(self._st["bias"]))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_kernel", None)
        state.pop("_views", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.resolved_backend == "numba":
            self._bind()

    # ---- protocol --------------------------------------------------------------------------
    def learn(self, u, label, mask=None) -> np.ndarray:
        """One sample per robot; returns the (N,) bool mask of robots that accepted theirs.

        ``mask`` (N,) bool, optional: robots to update this step (others are left alone and
        not counted as refused).
        """
        n, m, d = self._n, self._m, self._d
        u = as_array(u, (n, m), "u")
        label = as_array(label, (n, d), "label")
        active = self._all if mask is None else as_array_bool(mask, n)
        if self.resolved_backend == "numpy":
            return np.array([bool(a) and s.learn_one(ui, li)
                             for s, ui, li, a in zip(self._singles, u, label, active, strict=True)])
        u = np.ascontiguousarray(u)
        label = np.ascontiguousarray(label)
        self._kernel(u, label, active, self._accepted, self._state, self._work, self._k,
                     self._min_samples, self._every, self._lam, self._lb, CHURN_RATIO,
                     PIVOT_RTOL, CHUNK)
        return self._accepted.copy()

    def predict(self, u) -> np.ndarray:
        """Predicted residual labels (N, d) for inputs u (N, m)."""
        u = as_array(u, (self._n, self._m), "u")
        return np.einsum("rdm,rm->rd", self.weight, u) + self.bias

    @property
    def weight(self) -> np.ndarray:
        """Residual weights (N, d, m), a copy; zero for robots not ``ready``."""
        if self.resolved_backend == "numpy":
            return np.stack([s.weight for s in self._singles])
        return np.ascontiguousarray(self._st["weight"].transpose(2, 0, 1))

    @property
    def bias(self) -> np.ndarray:
        """Residual biases (N, d), a copy."""
        if self.resolved_backend == "numpy":
            return np.stack([s.bias for s in self._singles])
        return np.ascontiguousarray(self._st["bias"].T)

    def parameter_views(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-only live views of weight (d, m, N) and bias (d, N), robots last (no copy).

        numba backend only; the layout is the kernel's own (``weight``/``bias`` give N first).
        """
        if self.resolved_backend == "numpy":
            raise NotImplementedError("parameter_views needs the numba backend")
        return self._views

    @property
    def n_samples(self) -> np.ndarray:
        """Samples in each robot's window (N,)."""
        return self._counter("n", "n_samples")

    @property
    def n_rejected(self) -> np.ndarray:
        """Refused (non-finite) samples per robot (N,)."""
        return self._counter("rejected", "n_rejected")

    @property
    def n_rebuilds(self) -> np.ndarray:
        """Exact recomputations of the statistics per robot (N,), diagnostic."""
        return self._counter("rebuilds", "n_rebuilds")

    @property
    def ready(self) -> np.ndarray:
        """(N,) bool: robots whose residual is in use (``min_samples`` reached)."""
        return self.n_samples >= self._min_samples

    def _counter(self, key: str, attribute: str) -> np.ndarray:
        if self.resolved_backend == "numpy":
            return np.array([getattr(s, attribute) for s in self._singles], dtype=np.int64)
        return self._st[key].copy()

    def reset(self, robots=None) -> None:
        """Forget everything, for all robots or only those selected (indices or bool mask)."""
        if self.resolved_backend == "numpy":
            picked = range(self._n) if robots is None else np.arange(self._n)[robots]
            for i in picked:
                self._singles[int(i)].reset()
            return
        if robots is None:
            for a in self._state:
                a[...] = 0
            return
        sel = np.arange(self._n)[robots]
        for a in self._state:
            a[..., sel] = 0

    def __repr__(self) -> str:
        return constructor_repr(self, ("n_robots", "n_inputs", "n_outputs", "window", "ridge",
                                       "regularize_bias", "min_samples", "backend"))


def as_array_bool(mask, n: int) -> np.ndarray:
    out = np.ascontiguousarray(mask, dtype=np.bool_)
    if out.shape != (n,):
        raise ShapeError(f"mask must have shape ({n},), got {out.shape}")
    return out
