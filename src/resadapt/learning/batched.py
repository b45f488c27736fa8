"""N independent sliding-window ridge learners stepped together (sweeps, many robots)."""

from __future__ import annotations

import numpy as np

from resadapt.errors import ShapeError
from resadapt.learning._common import as_array, load_kernels, positive_int, read_only
from resadapt.learning._protocol import constructor_repr
from resadapt.learning.window import CHURN_RATIO, PIVOT_RTOL, SlidingWindowRidge, window_settings


class BatchedSlidingWindowRidge:
    """``n_robots`` independent ``SlidingWindowRidge`` learners with a leading robot axis.

    ``learn(u, label)`` takes u (N, m) and label (N, d) and updates every robot whose row is
    finite (and, if given, whose ``mask`` entry is True); rows with a non-finite entry are
    refused for that robot alone and counted in its ``n_rejected``. Each robot's parameters
    equal those of a single ``SlidingWindowRidge`` fed the same rows (bitwise with the numba
    backend; the numpy backend literally holds N single learners).

    The compiled kernel stores the state in chunks of ``_kernels_batched.CHUNK`` robots, robot
    last, and runs the same instruction on several robots at once; chunks are spread over
    numba's threads when ``parallel`` (numba.set_num_threads sets how many). On a machine
    whose cores are already busy (e.g. one sweep worker per core) pass ``parallel=False``:
    oversubscribed threads wait on each other.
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
        """One float64 buffer for every array of the kernel (see ``_bind``), and the kernel's
        integer and real settings."""
        from numba import config

        from resadapt.learning import _kernels_batched as kb

        n, m, d, k = self._n, self._m, self._d, self._k
        self._chunk = kb.CHUNK
        chunks = -(-n // self._chunk)
        workers = max(1, int(config.NUMBA_NUM_THREADS))
        work = kb.work_length(m, d, k, self._chunk)
        sizes = [chunks * kb.state_rows(m, d)["LEN"] * self._chunk,  # state
                 chunks * k * (m + d) * self._chunk,                  # ring buffers
                 (d * m + d) * n,                                     # weight, bias
                 workers * work]                                      # per-thread scratch
        offsets = np.cumsum([0, *sizes])
        self._buf = np.zeros(int(offsets[-1]))
        ints = np.zeros(kb.I_LEN, dtype=np.int64)
        ints[[kb.I_STATE, kb.I_RING, kb.I_PUBLISHED, kb.I_WORK]] = offsets[:4]
        ints[[kb.I_K, kb.I_MIN_SAMPLES, kb.I_REBUILD_EVERY, kb.I_WORKERS, kb.I_WORK_LEN]] = (
            k, self._min_samples, self._every, workers, work)
        reals = np.zeros(kb.F_LEN)
        reals[[kb.F_RIDGE, kb.F_RIDGE_BIAS, kb.F_CHURN, kb.F_RTOL]] = (
            self._lam, self._lb, CHURN_RATIO, PIVOT_RTOL)
        self._ints, self._reals = ints, reals
        self._accepted = np.zeros(n, dtype=np.bool_)

    def _bind(self) -> None:
        """The compiled kernel and the views of the buffer (rebuilt after unpickling)."""
        from resadapt.learning import _kernels_batched as kb

        n, m, d, k, ch = self._n, self._m, self._d, self._k, self._chunk
        chunks = -(-n // ch)
        rows = kb.state_rows(m, d)
        ints, buf = self._ints, self._buf

        def part(index, size):
            return buf[ints[index]:ints[index] + size]

        # robot r is lane r % ch of chunk r // ch; a row holds one scalar of every lane
        self._rows = rows
        self._state = part(kb.I_STATE, chunks * rows["LEN"] * ch).reshape(chunks, rows["LEN"], ch)
        self._ring = part(kb.I_RING, k * chunks * (m + d) * ch).reshape(k, chunks, m + d, ch)
        published = part(kb.I_PUBLISHED, (d * m + d) * n)
        self._weight = published[:d * m * n].reshape(d, m, n)
        self._bias = published[d * m * n:].reshape(d, n)
        self._views = (read_only(self._weight), read_only(self._bias))
        module = kb.batched_kernels(m, d, self._lb > 0.0, ch)
        self._kernel = module.step_parallel if self.parallel else module.step_serial

    _TRANSIENT = ("_rows", "_state", "_ring", "_weight", "_bias", "_views", "_kernel")

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in self._TRANSIENT:
            state.pop(key, None)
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
        if not u.flags.c_contiguous:
            u = np.ascontiguousarray(u)
        if not label.flags.c_contiguous:
            label = np.ascontiguousarray(label)
        self._kernel(u, label, active, self._accepted, self._buf, self._ints, self._reals)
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
        return np.ascontiguousarray(self._weight.transpose(2, 0, 1))

    @property
    def bias(self) -> np.ndarray:
        """Residual biases (N, d), a copy."""
        if self.resolved_backend == "numpy":
            return np.stack([s.bias for s in self._singles])
        return np.ascontiguousarray(self._bias.T)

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
        return self._counter("N", "n_samples")

    @property
    def n_rejected(self) -> np.ndarray:
        """Refused (non-finite) samples per robot (N,)."""
        return self._counter("REJECTED", "n_rejected")

    @property
    def n_rebuilds(self) -> np.ndarray:
        """Exact recomputations of the statistics per robot (N,), diagnostic."""
        return self._counter("REBUILDS", "n_rebuilds")

    @property
    def ready(self) -> np.ndarray:
        """(N,) bool: robots whose residual is in use (``min_samples`` reached)."""
        return self.n_samples >= self._min_samples

    def _counter(self, key: str, attribute: str) -> np.ndarray:
        if self.resolved_backend == "numpy":
            return np.array([getattr(s, attribute) for s in self._singles], dtype=np.int64)
        row = self._state[:, self._rows[key], :].reshape(-1)[:self._n]
        return row.astype(np.int64)

    def reset(self, robots=None) -> None:
        """Forget everything, for all robots or only those selected (indices or bool mask)."""
        if self.resolved_backend == "numpy":
            picked = range(self._n) if robots is None else np.arange(self._n)[robots]
            for i in picked:
                self._singles[int(i)].reset()
            return
        picked = np.arange(self._n) if robots is None else np.arange(self._n)[robots]
        chunk, lane = np.divmod(picked, self._chunk)
        self._state[chunk, :, lane] = 0.0
        self._ring[:, chunk, :, lane] = 0.0
        self._weight[..., picked] = 0.0
        self._bias[..., picked] = 0.0

    def __repr__(self) -> str:
        return constructor_repr(self, ("n_robots", "n_inputs", "n_outputs", "window", "ridge",
                                       "regularize_bias", "min_samples", "backend"))


def as_array_bool(mask, n: int) -> np.ndarray:
    out = np.ascontiguousarray(mask, dtype=np.bool_)
    if out.shape != (n,):
        raise ShapeError(f"mask must have shape ({n},), got {out.shape}")
    return out
