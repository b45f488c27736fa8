"""QP solvers side by side on QPs recorded from the closed loop of every benched robot.

A robot that solves a QP exposes its QP object as ``controller.qp``; its solve returns a
:class:`~resadapt.control.qp.QPResult` whose ``problem`` is the QP just solved, so recording
needs nothing robot-specific: :func:`record_qps` wraps the ``solve`` of that object's
``in_place`` QP (every solve goes through it, whichever of the object's methods the controller
calls; an object without one: its own ``solve``) for one run and copies every n-th
``result.problem``. Each solver then solves the same problems (:func:`bench_qp_family`); only
the solve call is timed. The row ``daqp_compiled`` (:func:`daqp_compiled`) is DAQP's C call
made and timed inside compiled code, as the fused control steps make it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from resadapt._compiled import clock_ns, keyed_njit
from resadapt.control import qp as _qp
from resadapt.control.qp import daqp_call_table
from resadapt.experiments.bench.control_step import benched_robots

# the files this module's kernel compiles in (its disk cache key: resadapt._compiled)
SOURCES = ("experiments/bench/qp.py", *_qp.SOURCES, "_compiled.py")

PROXQP_EPS = 1e-7  # absolute tolerance given to ProxQP (its default 1e-3 is not comparable)


def qp_object(robot):
    """The robot's QP object (``controller.qp``), or None for a robot without a QP."""
    return getattr(getattr(robot, "controller", None), "qp", None)


def record_qps(robot: str, duration_s: float, limit: int,
               solve_times_s: list | None = None) -> list:
    """QPs (:class:`~resadapt.control.qp.QuadraticProgram`, copies) that ``robot``'s residual
    controller solved in a closed-loop run of its bench scenario lasting ``duration_s``: at
    most ``limit``, spread evenly over the run. The solver time of every solve of the run
    (``result.solve_time_s``) is appended to ``solve_times_s`` if given. Empty for a robot
    without a QP."""
    from resadapt.experiments.run import RunRequest, execute
    from resadapt.robots import get_robot

    recorded: list = []

    def hook(built) -> None:
        qp = qp_object(built)
        if qp is None:
            return
        qp = getattr(qp, "in_place", qp)
        solve = qp.solve
        every = max(1, round(duration_s / built.control_period_s) // limit)
        count = [0]

        def recording_solve(*args, **kwargs):
            result = solve(*args, **kwargs)
            count[0] += 1
            if len(recorded) < limit and count[0] % every == 0:
                recorded.append(result.problem.copy())
            if solve_times_s is not None:
                solve_times_s.append(result.solve_time_s)
            return result

        qp.solve = recording_solve

    execute(RunRequest(robot=robot, controller="residual",
                       scenario=get_robot(robot).bench_scenario, duration_s=duration_s),
            on_build=hook)
    return recorded


def _qpsolvers_form(qp):
    """(P, q, G, h, A, b, lb, ub) of qpsolvers: G x <= h, A x = b."""
    G, h, A, b = [], [], [], []
    if qp.A is not None:
        for i in range(qp.A.shape[0]):
            lo = -np.inf if qp.lower is None else qp.lower[i]
            up = np.inf if qp.upper is None else qp.upper[i]
            if math.isfinite(lo) and lo == up:
                A.append(qp.A[i])
                b.append(lo)
                continue
            if math.isfinite(up):
                G.append(qp.A[i])
                h.append(up)
            if math.isfinite(lo):
                G.append(-qp.A[i])
                h.append(-lo)
    n = qp.n_variables
    return (qp.H, qp.g, np.array(G).reshape(-1, n) if G else None, np.array(h) if h else None,
            np.array(A).reshape(-1, n) if A else None, np.array(b) if b else None, qp.lb, qp.ub)


def _proxsuite_form(qp):
    """(H, g, A_eq, b_eq, C, l, u, l_box, u_box) of proxsuite's dense ProxQP."""
    n = qp.n_variables
    if qp.A is None:
        C, lo, up = np.zeros((0, n)), np.zeros(0), np.zeros(0)
    else:
        m = qp.A.shape[0]
        C = qp.A
        lo = qp.lower if qp.lower is not None else np.full(m, -np.inf)
        up = qp.upper if qp.upper is not None else np.full(m, np.inf)
    lb = qp.lb if qp.lb is not None else np.full(n, -np.inf)
    ub = qp.ub if qp.ub is not None else np.full(n, np.inf)
    return qp.H, qp.g, None, None, C, lo, up, lb, ub


class _ProxWarm:
    """One dense ProxQP object reused across the sequence of QPs, warm-started each solve
    (how a controller would run it)."""

    def __init__(self):
        self.qp = None

    def solve(self, args):
        import proxsuite

        H, g, _, _, C, lo, up, lb, ub = args
        if self.qp is None or self.qp.model.dim != g.shape[0] or self.qp.model.n_in != C.shape[0]:
            self.qp = proxsuite.proxqp.dense.QP(g.shape[0], 0, C.shape[0], True)
            self.qp.settings.eps_abs = PROXQP_EPS
            self.qp.settings.initial_guess = (
                proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT)
            self.qp.init(H, g, None, None, C, lo, up, lb, ub)
        else:
            self.qp.update(H, g, None, None, C, lo, up, lb, ub)
        self.qp.solve()
        ok = self.qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        return self.qp.results.x if ok else None


def solvers() -> dict[str, tuple[Callable, Callable]]:
    """name -> (prepare(qp) -> args, solve(args) -> x or None). Only ``solve`` is timed, so
    a "direct" figure is the solver alone and a wrapper figure includes its conversions."""
    from resadapt.control.qp import daqp_arrays, quadprog_arrays, solve_qp

    def same(qp):
        return qp

    def daqp_direct(args):
        import daqp

        x, _, flag, _ = daqp.solve(*args)
        return x if flag in (1, 2) else None

    def quadprog_direct(args):
        import quadprog

        try:
            return quadprog.solve_qp(*args)[0]
        except ValueError:
            return None

    table: dict[str, tuple[Callable, Callable]] = {
        "daqp_direct": (daqp_arrays, daqp_direct),
        "solve_qp_daqp": (same, lambda qp: solve_qp(qp, "daqp").x),
        "quadprog_direct": (quadprog_arrays, quadprog_direct),
        "solve_qp_quadprog": (same, lambda qp: solve_qp(qp, "quadprog").x),
    }
    try:
        import proxsuite

        def prox_direct(args):
            H, g, A, b, C, lo, up, lb, ub = args
            res = proxsuite.proxqp.dense.solve(H, g, A, b, C, lo, up, l_box=lb, u_box=ub,
                                               eps_abs=PROXQP_EPS)
            ok = res.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
            return res.x if ok else None

        table["proxsuite_direct"] = (_proxsuite_form, prox_direct)
        table["proxsuite_warm"] = (_proxsuite_form, _ProxWarm().solve)
    except ImportError:
        pass
    try:
        import qpsolvers

        for name in ("daqp", "quadprog", "proxqp"):
            if name in qpsolvers.available_solvers:
                extra = {"eps_abs": PROXQP_EPS} if name == "proxqp" else {}

                def via_qpsolvers(args, name=name, extra=extra):
                    P, q, G, h, A, b, lb, ub = args
                    return qpsolvers.solve_qp(P, q, G, h, A, b, lb, ub, solver=name, **extra)

                table[f"qpsolvers_{name}"] = (_qpsolvers_form, via_qpsolvers)
    except ImportError:
        pass
    return table


def bench_qp_family(problems: list, repeats: int = 3) -> dict:
    """Every solver on the same ``problems``: per-problem best of ``repeats`` (solvers
    interleaved within a repeat), then median and p99 over problems [us]."""
    table = solvers()
    prepared = {name: [prep(qp) for qp in problems] for name, (prep, _) in table.items()}
    times = {name: np.full((repeats, len(problems)), np.nan) for name in table}
    solutions: dict[str, list] = {name: [None] * len(problems) for name in table}
    clock = time.perf_counter
    for r in range(repeats):
        for name, (_, solve) in table.items():
            row = times[name][r]
            for i, args in enumerate(prepared[name]):
                t0 = clock()
                try:
                    x = solve(args)
                except Exception:  # noqa: BLE001  (a solver's failure is a figure too)
                    x = None
                row[i] = clock() - t0
                if r == 0:  # a copy: some solvers return views of state they reuse
                    solutions[name][i] = None if x is None else np.array(x, dtype=float)
    names = list(table)
    compiled = daqp_compiled(problems, repeats)
    if compiled is not None:  # timed inside compiled code: best per problem already
        times["daqp_compiled"], solutions["daqp_compiled"] = compiled[0][None, :], compiled[1]
        names.append("daqp_compiled")
    reference = solutions["daqp_direct"]
    out = {
        "n_problems": len(problems),
        "n_variables": int(problems[0].n_variables) if problems else 0,
        "n_constraint_rows": int(problems[0].n_constraints) if problems else 0,
        "solvers": {},
    }
    for name in names:
        best = np.min(times[name], axis=0) * 1e6
        failures, max_dx, max_viol = 0, 0.0, 0.0
        for qp, x, ref in zip(problems, solutions[name], reference, strict=True):
            x = None if x is None else np.asarray(x, dtype=float)
            if x is None or x.shape != (qp.n_variables,) or not np.isfinite(x).all():
                failures += 1
                continue
            max_viol = max(max_viol, qp.violation(x))
            if ref is not None:
                max_dx = max(max_dx, float(np.max(np.abs(x - ref))))
        out["solvers"][name] = {
            "median_us": round(float(np.median(best)), 3),
            "p99_us": round(float(np.percentile(best, 99)), 3),
            "failures": failures,
            "max_abs_diff_vs_daqp": float(f"{max_dx:.3g}"),
            "max_violation": float(f"{max_viol:.3g}"),
        }
    daqp_us = out["solvers"]["daqp_direct"]["median_us"]
    for row in out["solvers"].values():
        row["vs_daqp_direct"] = round(row["median_us"] / daqp_us, 2) if daqp_us > 0 else None
    return out


def daqp_compiled(problems: list, repeats: int = 3) -> tuple[np.ndarray, list] | None:
    """DAQP's C call made from compiled code on each problem: per problem the best time [s] of
    ``repeats`` and the solution (None where it failed); None when DAQP's direct call is
    unavailable. The call is :func:`~resadapt.control.qp.daqp_call_table` on an
    :class:`~resadapt.control.qp.InPlaceQP` holding the problem, the call the fused control
    steps make, timed inside the compiled code with :func:`~resadapt._compiled.clock_ns`
    around the call alone: what a stamped ``qp_solve`` phase times, without the Python call
    (argument checks, output arrays) that ``daqp_direct``'s ``daqp.solve`` adds."""
    from resadapt.control.qp import InPlaceQP, daqp_arrays

    held: dict = {}  # one InPlaceQP per (variables, rows), refilled per problem (not timed)
    best = np.full(len(problems), np.inf)
    solutions: list = [None] * len(problems)
    for r in range(repeats):
        for i, qp in enumerate(problems):
            H, g, A, bu, bl, sense = daqp_arrays(qp)
            key = (g.shape[0], A.shape[0])
            if key not in held:
                held[key] = InPlaceQP(*key)
            target = held[key]
            target.H[:], target.g[:], target.A[:] = H, g, A
            target.bupper[:], target.blower[:], target.sense[:] = bu, bl, sense
            table = target.direct_table()
            if table is None:
                return None
            ns, exitflag, finite = _timed_daqp_call(table)
            best[i] = min(best[i], ns * 1e-9)
            if r == 0 and finite and exitflag in (1, 2):
                solutions[i] = _x_of(table).copy()
    return best, solutions


@keyed_njit(*SOURCES)
def _timed_daqp_call(table):
    """(ns, exit flag, x finite) of one :func:`~resadapt.control.qp.daqp_call_table`."""
    t0 = clock_ns()
    exitflag, _iterations, finite = daqp_call_table(table)
    return clock_ns() - t0, exitflag, finite


def _x_of(table: np.ndarray) -> np.ndarray:
    from resadapt.control.qp import D_N, D_X
    from resadapt.sim.mujoco_c import f64_array

    return f64_array(table[D_X], table[D_N])


def bench_qp(quick: bool = False) -> dict:
    """Every solver on QPs recorded from each benched robot that solves a QP (by robot name).

    Besides the solver table, ``in_loop_solve_us_median`` is the median solver call
    (``result.solve_time_s``, DAQP alone) inside the recording run itself: the same call as
    ``daqp_direct``, but made from the control loop, sharing the caches with the rest of the
    step.
    """
    limit = 100 if quick else 400
    duration = 0.5 if quick else 2.0
    repeats = 2 if quick else 5
    out = {}
    for name, _scenario in benched_robots():
        times: list = []
        problems = record_qps(name, duration, limit, solve_times_s=times)
        if problems:
            family = bench_qp_family(problems, repeats)
            family["in_loop_solve_us_median"] = round(float(np.median(times)) * 1e6, 3)
            out[name] = family
    return out
