"""Small dense QPs: build into an inspectable object, then solve (STYLE habit 1).

    minimize    1/2 x' H x + g' x
    subject to  lower <= A x <= upper      (rows with lower == upper are equalities)
                lb <= x <= ub

Solved with DAQP (dual active set, the fastest for our 4-20 variable problems; see
``resadapt bench``) or quadprog. A failed or infeasible solve returns ``found=False``;
it never raises inside a control loop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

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


def _solve_daqp(qp: QuadraticProgram) -> QPResult:
    """DAQP with as little Python around it as possible (it costs ~4 us on our QPs).

    DAQP treats +-inf bounds as absent, and takes simple bounds as the first n entries of its
    bound vectors; rows with lower == upper are passed as equalities (sense 5).
    """
    import daqp

    n = qp.g.shape[0]
    lb = qp.lb if qp.lb is not None else np.full(n, -np.inf)
    ub = qp.ub if qp.ub is not None else np.full(n, np.inf)
    if qp.A is None:
        A = _EMPTY_ROWS.get(n)
        if A is None:
            A = _EMPTY_ROWS[n] = np.zeros((0, n))
        bu, bl = ub, lb
        sense = np.zeros(n, dtype=np.int32)
    else:
        A = qp.A
        m = A.shape[0]
        lower = qp.lower if qp.lower is not None else np.full(m, -np.inf)
        upper = qp.upper if qp.upper is not None else np.full(m, np.inf)
        bu = np.concatenate((ub, upper))
        bl = np.concatenate((lb, lower))
        sense = np.zeros(n + m, dtype=np.int32)
        if qp.lower is not None and qp.upper is not None:
            sense[n:][lower == upper] = 5
    t0 = time.perf_counter()
    x, _fval, exitflag, info = daqp.solve(qp.H, qp.g, A, bu, bl, sense)
    dt = time.perf_counter() - t0
    found = exitflag == 1 or exitflag == 2
    if found and not np.all(np.isfinite(x)):
        found = False
    return QPResult(found, x if found else None, dt, f"daqp exitflag {exitflag}",
                    int(info.get("iterations", 0)) if isinstance(info, dict) else 0)


def _solve_quadprog(qp: QuadraticProgram) -> QPResult:
    import quadprog

    n = qp.n_variables
    rows, rhs, n_eq_rows = [], [], []
    if qp.A is not None:
        for i in range(qp.A.shape[0]):
            lo = -np.inf if qp.lower is None else qp.lower[i]
            up = np.inf if qp.upper is None else qp.upper[i]
            if np.isfinite(lo) and np.isfinite(up) and abs(up - lo) <= 1e-12:
                n_eq_rows.append((qp.A[i], lo))
                continue
            if np.isfinite(lo):
                rows.append(qp.A[i])
                rhs.append(lo)
            if np.isfinite(up):
                rows.append(-qp.A[i])
                rhs.append(-up)
    eye = np.eye(n)
    for i in range(n):
        if qp.lb is not None and np.isfinite(qp.lb[i]):
            rows.append(eye[i])
            rhs.append(qp.lb[i])
        if qp.ub is not None and np.isfinite(qp.ub[i]):
            rows.append(-eye[i])
            rhs.append(-qp.ub[i])
    eq_rows = [r for r, _ in n_eq_rows]
    eq_rhs = [b for _, b in n_eq_rows]
    C = np.array(eq_rows + rows, dtype=float).reshape(-1, n).T
    b = np.array(eq_rhs + rhs, dtype=float)
    t0 = time.perf_counter()
    try:
        x = quadprog.solve_qp(qp.H, -qp.g, C, b, len(eq_rows))[0]
        found = bool(np.all(np.isfinite(x)))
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
