"""Small dense QPs: build into an inspectable object, then solve (STYLE habit 1).

    minimize    1/2 x' H x + g' x
    subject to  lower <= A x <= upper      (rows with lower == upper are equalities)
                lb <= x <= ub

Solved with DAQP (dual active set, the fastest for our 4-20 variable problems; see
``resadapt bench``) or quadprog. A failed or infeasible solve returns ``found=False``;
it never raises inside a control loop.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import daqp
import numpy as np
from numba import njit

from resadapt.errors import ShapeError, UnknownChoiceError

SOLVERS = ("daqp", "quadprog")


@dataclass
class QuadraticProgram:
    """A dense QP. Any constraint block may be None."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.g.shape[0]
        if self.H.shape != (n, n):
            raise ShapeError(f"H must be ({n}, {n}), got {self.H.shape}")
        if self.A is not None and self.A.shape[1] != n:
            raise ShapeError(f"A must have {n} columns, got {self.A.shape}")

    @property
    def n_variables(self) -> int:
        return self.g.shape[0]

    @property
    def n_constraints(self) -> int:
        return 0 if self.A is None else self.A.shape[0]

    def violation(self, x: np.ndarray) -> float:
        """Largest constraint violation of ``x`` (0 when feasible)."""
        worst = 0.0
        if self.A is not None:
            ax = self.A @ x
            if self.upper is not None:
                worst = max(worst, float(np.max(ax - self.upper, initial=0.0)))
            if self.lower is not None:
                worst = max(worst, float(np.max(self.lower - ax, initial=0.0)))
        if self.ub is not None:
            worst = max(worst, float(np.max(x - self.ub, initial=0.0)))
        if self.lb is not None:
            worst = max(worst, float(np.max(self.lb - x, initial=0.0)))
        return worst


@dataclass
class QPResult:
    found: bool
    x: np.ndarray | None
    solve_time_s: float
    status: str = ""
    iterations: int = 0
    extras: dict = field(default_factory=dict)


_EMPTY_ROWS: dict[int, np.ndarray] = {}
_WORK = threading.local()  # per-thread DAQP bound/sense buffers (by size) and inf vectors
_F64 = np.dtype(np.float64)


def _vector(x) -> np.ndarray:
    """``x`` as a float64 array (no copy when it already is one)."""
    if x.__class__ is np.ndarray and x.dtype is _F64:
        return x
    return np.ascontiguousarray(x, dtype=float).reshape(-1)


@njit(cache=True)
def _pack_daqp(lb, ub, lower, upper, bu, bl, sense):
    """DAQP's stacked bounds [simple; rows] and senses (5 = equality row), in one call."""
    n = lb.shape[0]
    for i in range(n):
        bu[i] = ub[i]
        bl[i] = lb[i]
        sense[i] = 0
    for i in range(lower.shape[0]):
        bu[n + i] = upper[i]
        bl[n + i] = lower[i]
        sense[n + i] = 5 if lower[i] == upper[i] else 0


def _thread_cache() -> dict:
    try:
        return _WORK.cache
    except AttributeError:
        _WORK.cache = {}
        return _WORK.cache


def _inf(n: int, sign: float) -> np.ndarray:
    """A read-only vector of n times ``sign * inf`` (absent bounds), cached per thread."""
    cache = _thread_cache()
    arr = cache.get((n, sign))
    if arr is None:
        arr = cache[(n, sign)] = np.full(n, sign * np.inf)
        arr.flags.writeable = False
    return arr


_REUSE = object()


def _new_bounds(size: int):
    return np.empty(size), np.empty(size), np.empty(size, dtype=np.int32)


def daqp_arrays(qp: QuadraticProgram, out=None):
    """``(H, f, A, bupper, blower, sense)``: the arguments of ``daqp.solve`` for ``qp``.

    The stacked bounds go into ``out`` (preallocated ``bupper, blower, sense``) if given,
    else into fresh arrays.
    """
    n = qp.g.shape[0]
    A = qp.A
    if A is None:
        A = _EMPTY_ROWS.get(n)
        if A is None:
            A = _EMPTY_ROWS[n] = np.zeros((0, n))
    m = A.shape[0]
    lb, ub, lower, upper = qp.lb, qp.ub, qp.lower, qp.upper
    lb = _inf(n, -1.0) if lb is None else _vector(lb)
    ub = _inf(n, 1.0) if ub is None else _vector(ub)
    lower = _inf(m, -1.0) if lower is None else _vector(lower)
    upper = _inf(m, 1.0) if upper is None else _vector(upper)
    if out is None:
        out = _new_bounds(n + m)
    elif out is _REUSE:
        cache = _thread_cache()
        out = cache.get(n + m)
        if out is None:
            out = cache[n + m] = _new_bounds(n + m)
    bu, bl, sense = out
    _pack_daqp(lb, ub, lower, upper, bu, bl, sense)
    return qp.H, qp.g, A, bu, bl, sense


def _solve_daqp(qp: QuadraticProgram) -> QPResult:
    """DAQP with as little Python around it as possible (it costs ~4 us on our QPs).

    DAQP treats +-inf bounds as absent, and takes simple bounds as the first n entries of its
    bound vectors; rows with lower == upper are passed as equalities (sense 5). The stacked
    bounds live in per-thread buffers reused across calls (DAQP does not keep them).
    """
    clock = time.perf_counter
    args = daqp_arrays(qp, _REUSE)
    t0 = clock()
    try:
        x, _fval, exitflag, info = daqp.solve(*args)
    except Exception as exc:  # noqa: BLE001  (runtime failure is data, never raise in the loop)
        return QPResult(False, None, clock() - t0, f"daqp error: {exc}")
    dt = clock() - t0
    # x @ x is finite iff every entry is (or an entry is above ~1e154: refused alike)
    found = (exitflag == 1 or exitflag == 2) and math.isfinite(x @ x)
    return QPResult(found, x if found else None, dt, f"daqp exitflag {exitflag}",
                    info.get("iterations", 0) if info.__class__ is dict else 0)


def quadprog_arrays(qp: QuadraticProgram):
    """``(G, a, C, b, meq)``: the arguments of ``quadprog.solve_qp`` for ``qp``.

    quadprog solves min 1/2 x'Gx - a'x s.t. C'x >= b, the first ``meq`` columns as
    equalities. Rows (and simple bounds) with lower == upper become equalities, every other
    finite side one inequality column.
    """
    n = qp.n_variables
    eye = np.eye(n)
    blocks = [(eye, qp.lb, qp.ub)]
    if qp.A is not None:
        blocks.insert(0, (qp.A, qp.lower, qp.upper))
    eq_c, eq_b, in_c, in_b = [], [], [], []
    for rows, lo, up in blocks:
        m = rows.shape[0]
        lo = np.full(m, -np.inf) if lo is None else np.asarray(lo, dtype=float)
        up = np.full(m, np.inf) if up is None else np.asarray(up, dtype=float)
        has_lo, has_up = np.isfinite(lo), np.isfinite(up)
        eq = has_lo & has_up & (np.abs(up - lo) <= 1e-12)
        has_lo &= ~eq
        has_up &= ~eq
        eq_c.append(rows[eq])
        eq_b.append(lo[eq])
        in_c += [rows[has_lo], -rows[has_up]]
        in_b += [lo[has_lo], -up[has_up]]
    C = np.concatenate(eq_c + in_c).T
    b = np.concatenate(eq_b + in_b)
    meq = sum(c.shape[0] for c in eq_c)
    return qp.H, -qp.g, np.ascontiguousarray(C), b, meq


def _solve_quadprog(qp: QuadraticProgram) -> QPResult:
    import quadprog

    args = quadprog_arrays(qp)
    t0 = time.perf_counter()
    try:
        x = quadprog.solve_qp(*args)[0]
        found = math.isfinite(x @ x)
        status = "optimal" if found else "non-finite"
    except ValueError as exc:  # quadprog signals infeasibility / non-PD H this way
        x, found, status = None, False, str(exc)
    dt = time.perf_counter() - t0
    return QPResult(found, x if found else None, dt, status)


def solve_qp(qp: QuadraticProgram, solver: str = "daqp") -> QPResult:
    """Solve ``qp``; failures come back as ``found=False`` with the solver's status."""
    if solver == "daqp":
        return _solve_daqp(qp)
    if solver == "quadprog":
        return _solve_quadprog(qp)
    raise UnknownChoiceError("QP solver", solver, SOLVERS)
