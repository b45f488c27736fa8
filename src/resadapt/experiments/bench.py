"""``resadapt bench``: the performance figures of SPEC 6, as ratios measured in one run.

Sections of the report (``--json``: the last line of standard output is one JSON object;
``benchmarks/README.md`` explains every figure):

- ``machine``: CPU, cores, load average before and after, library versions.
- ``learner``: per-step update+solve of the sliding-window ridge vs a from-scratch numpy refit
  of the same window, k = 100 and k = 1000 (d = m = 6), the biped's d = m = 4 learner, and the
  batched learner over N = 1000 robots (:mod:`resadapt.experiments.bench_learner`).
- ``biped`` / ``quadruped``: control step median and p99 [us] and realtime factor of short
  closed-loop runs with the residual controller (median over ``repeats`` runs, after a
  warm-up run that loads the compiled kernels), and ``breakdown_us``: the median of each phase
  of the step, from a separate profiled run (profiling adds ~0.2 us per timed call, so the
  headline figures come from unprofiled runs).
- ``qp``: every QP solver we can call, on the same few hundred QPs recorded from the biped's
  and the quadruped's closed loop: median and p99 solve time [us], failures, and agreement
  with DAQP (largest solution difference and constraint violation).
- ``targets``: each SPEC 6 target with its measured value and whether it is met.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable

import numpy as np

from resadapt.experiments.artifacts import dumps

BENCH_SCENARIOS = {"biped": "nominal", "quadruped": "no-payload"}

# SPEC 6: (section, key, comparison, bound)
TARGETS = (
    ("learner", "speedup", ">=", 5.0),
    ("learner", "speedup_k1000", ">=", 20.0),
    ("learner", "batched_speedup", ">=", 20.0),
    ("biped", "control_step_us_median", "<=", 100.0),
    ("quadruped", "control_step_us_median", "<=", 200.0),
    ("biped", "realtime_factor", ">=", 5.0),
    ("quadruped", "realtime_factor", ">=", 5.0),
)


# --------------------------------------------------------------------------------- machine

def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for name in ("numpy", "numba", "mujoco", "daqp", "quadprog", "proxsuite", "qpsolvers"):
        try:
            from importlib.metadata import version

            out[name] = version(name)
        except Exception:  # noqa: BLE001  (not installed)
            out[name] = None
    return out


def machine() -> dict:
    return {
        "cpu": _cpu_model(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_start": _load(),
        "versions": _versions(),
    }


# ------------------------------------------------------------------------------ QP solvers

def record_qps(robot: str, duration_s: float, limit: int, every: int = 1) -> list:
    """QPs (:class:`~resadapt.control.qp.QuadraticProgram`, copies) that ``robot``'s residual
    controller built in a closed-loop run of ``duration_s``: every ``every``-th, at most
    ``limit``. The hook wraps the robot's QP object only, for this run."""
    from resadapt.experiments.run import RunRequest, execute

    recorded: list = []
    count = [0]

    def keep(qp) -> None:
        count[0] += 1
        if len(recorded) < limit and count[0] % every == 0:
            recorded.append(qp.copy())

    def hook(built) -> None:
        qp_obj = built.controller.qp
        solve = qp_obj.solve

        def recording_solve(*args, **kwargs):
            result = solve(*args, **kwargs)
            keep(result.problem)
            return result

        qp_obj.solve = recording_solve

    execute(RunRequest(robot=robot, controller="residual", scenario=BENCH_SCENARIOS[robot],
                       duration_s=duration_s), on_build=hook)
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


PROXQP_EPS = 1e-7  # absolute tolerance given to ProxQP (its default 1e-3 is not comparable)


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
    reference = solutions["daqp_direct"]
    out = {
        "n_problems": len(problems),
        "n_variables": int(problems[0].n_variables) if problems else 0,
        "n_constraint_rows": int(problems[0].n_constraints) if problems else 0,
        "solvers": {},
    }
    for name in table:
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


def bench_qp(quick: bool = False) -> dict:
    """QP solvers on QPs recorded from the biped's and the quadruped's closed loop."""
    limit = 100 if quick else 400
    duration = 0.5 if quick else 2.0
    families = {
        # 1 kHz: one QP per step; spread the sample over the run's steps
        "biped_clf_qp": record_qps("biped", duration, limit, every=max(1, int(duration * 1000)
                                                                       // limit)),
        "quadruped_force_qp": record_qps("quadruped", duration, limit,
                                         every=max(1, int(duration * 500) // limit)),
    }
    repeats = 2 if quick else 5
    return {name: bench_qp_family(problems, repeats) for name, problems in families.items()}


# ------------------------------------------------------------------------------ closed loop

def _profile_biped(robot) -> Callable[[], dict]:
    """Phase timers around the biped's parts, from outside (its package is not ours to
    instrument): nominal_model, learner, qp_build, qp_solve; ``other`` is the rest of the step
    (outputs y, dy, J_y, finite-difference ydd, impact detection, bookkeeping)."""
    from resadapt.sim.profile import StepProfiler

    p = StepProfiler()
    for owner, attr, phase in (
        (getattr(robot, "nominal", None), "terms", "nominal_model"),
        (getattr(robot, "residual", None), "learn", "learner"),
        (getattr(robot, "residual", None), "correct", "learner"),
        (getattr(robot, "qp", None), "build", "qp_build"),
        (getattr(robot, "qp", None), "solve", "qp_solve"),
    ):
        if owner is not None and callable(getattr(owner, attr, None)):
            p.wrap(owner, attr, phase)
    p.attach(robot)
    return p.medians_us


def _enable_profiling(robot) -> Callable[[], dict]:
    if callable(getattr(robot, "enable_profiling", None)):
        robot.enable_profiling()
        return robot.timing_breakdown_us
    return _profile_biped(robot)


def bench_robot(robot: str, duration_s: float, repeats: int = 3,
                scenario: str | None = None, overrides: dict | None = None) -> dict:
    """Closed-loop timing of ``robot`` with the residual controller (see module docstring)."""
    from resadapt.experiments.run import RunRequest, execute

    scenario = scenario or BENCH_SCENARIOS[robot]
    request = RunRequest(robot=robot, controller="residual", scenario=scenario,
                         overrides=dict(overrides or {}), duration_s=duration_s)
    warm_s = min(1.0, duration_s)  # long enough for the biped's first impacts
    warm = RunRequest(robot=robot, controller="residual", scenario=scenario,
                      overrides=dict(overrides or {}), duration_s=warm_s)
    cold = execute(warm).loop  # loads every compiled kernel (numba cache) before timing
    runs = [execute(request).summary for _ in range(repeats)]
    medians = [s["timing"]["control_step_us_median"] for s in runs]
    p99s = [s["timing"]["control_step_us_p99"] for s in runs]
    rtfs = [s["timing"]["realtime_factor"] for s in runs]
    rtf = float(np.median(rtfs))
    result = {
        "scenario": scenario,
        "simulated_s": runs[-1]["survived_s"],
        "fell": any(s["fell"] for s in runs),
        "repeats": repeats,
        "control_step_us_median": round(float(np.median(medians)), 2),
        "control_step_us_p99": round(float(np.median(p99s)), 2),
        "realtime_factor": round(rtf, 3),
        "realtime_factor_runs": rtfs,
        "qp_failures": int(sum(s["qp_failures"] for s in runs)),
        # what the first run in a fresh process pays once to load the compiled kernels
        "cold_start_extra_ms": round(max(0.0, cold.wall_s - cold.survived_s / rtf) * 1e3, 1),
    }
    timers: list = []
    profiled = execute(request, on_build=lambda r: timers.append(_enable_profiling(r)))
    breakdown = timers[0]() if timers else None
    result["breakdown_us"] = breakdown
    result["profiled_control_step_us_median"] = profiled.summary["timing"][
        "control_step_us_median"]
    return result


# ------------------------------------------------------------------------------------ soak

def _window_ridge_reference(u: np.ndarray, y: np.ndarray, ridge: float):
    """Exact ridge fit of one window (bias free: the centered fit), by SVD least squares."""
    u_mean, y_mean = u.mean(axis=0), y.mean(axis=0)
    m = u.shape[1]
    a = np.vstack([u - u_mean, math.sqrt(ridge) * np.eye(m)])
    rhs = np.vstack([y - y_mean, np.zeros((m, y.shape[1]))])
    w = np.linalg.lstsq(a, rhs, rcond=None)[0].T
    return w, y_mean - w @ u_mean


def soak_learner(steps: int = 10_000_000, checkpoints: int = 200, m: int = 6, d: int = 6,
                 window: int = 100, ridge: float = 1e-3, seed: int = 0) -> dict:
    """``steps`` updates of one ``SlidingWindowRidge`` on a hostile stream, checked at
    ``checkpoints`` evenly spaced moments against (a) an exact SVD refit of its window and
    (b) a fresh learner fed only the window's samples.

    Every ``steps / checkpoints`` samples the stream changes: input offset (up to ~1e3),
    input scale (1e-2 to 1e2), true weight and bias; one sample in 10^4 is a transient 1e4
    times the scale, which must leave the window without a trace. All errors are the largest
    parameter difference relative to the parameters' size. (a) is the learner's error; part of
    it is what the window's conditioning allows the algorithm at all, which the fresh learner
    shows (``fresh_vs_refit``); (b) is what the soak's history adds (drift).
    """
    from resadapt.learning import SlidingWindowRidge

    rng = np.random.default_rng(seed)
    learner = SlidingWindowRidge(m, d, window=window, ridge=ridge)
    chunk = steps // checkpoints
    vs_refit, vs_fresh, fresh_refit, t0 = [], [], [], time.perf_counter()
    learn = learner.learn_one
    timed = 0.0
    for _ in range(checkpoints):
        offset = rng.normal(0.0, 300.0, m)
        scale = 10.0 ** rng.uniform(-2, 2)
        w_true = rng.normal(0.0, 1.0, (d, m))
        b_true = rng.normal(0.0, 10.0, d)
        u = offset + scale * rng.normal(0.0, 1.0, (chunk, m))
        spikes = rng.random(chunk) < 1e-4
        u[spikes] += 1e4 * scale * rng.normal(0.0, 1.0, (int(spikes.sum()), m))
        y = u @ w_true.T + b_true + 0.01 * rng.normal(0.0, 1.0, (chunk, d))
        t1 = time.perf_counter()
        for i in range(chunk):
            learn(u[i], y[i])
        timed += time.perf_counter() - t1
        uw, yw = learner.window_samples()
        w, b = learner.weight, learner.bias
        w_ref, b_ref = _window_ridge_reference(uw, yw, ridge)
        fresh = SlidingWindowRidge(m, d, window=window, ridge=ridge)
        for ui, yi in zip(uw, yw, strict=True):
            fresh.learn_one(ui, yi)
        size = max(float(np.abs(w_ref).max()), float(np.abs(b_ref).max()), 1e-300)
        vs_refit.append(max(float(np.abs(w - w_ref).max()),
                            float(np.abs(b - b_ref).max())) / size)
        vs_fresh.append(max(float(np.abs(w - fresh.weight).max()),
                            float(np.abs(b - fresh.bias).max())) / size)
        fresh_refit.append(max(float(np.abs(fresh.weight - w_ref).max()),
                               float(np.abs(fresh.bias - b_ref).max())) / size)
    refit, drift = np.array(vs_refit), np.array(vs_fresh)
    tenth = max(1, checkpoints // 10)

    def g(x: float) -> float:
        return float(f"{x:.3g}")

    return {
        "steps": chunk * checkpoints,
        "checkpoints": checkpoints,
        "max_relative_error_vs_refit": g(refit.max()),
        "median_relative_error_vs_refit": g(np.median(refit)),
        "max_relative_drift_vs_fresh": g(drift.max()),
        "max_relative_error_fresh_vs_refit": g(max(fresh_refit)),
        "median_relative_drift_vs_fresh": g(np.median(drift)),
        "first_tenth_max_vs_refit": g(refit[:tenth].max()),
        "last_tenth_max_vs_refit": g(refit[-tenth:].max()),
        # median error in each tenth of the run: a drift would show as a trend
        "median_vs_refit_by_tenth": [g(np.median(part)) for part in
                                     np.array_split(refit, min(10, checkpoints))],
        "rebuilds": learner.n_rebuilds,
        "wall_s": round(time.perf_counter() - t0, 2),
        "us_per_update": round(timed / (chunk * checkpoints) * 1e6, 3),
        "backend": learner.resolved_backend,
    }


# ---------------------------------------------------------------------------------- report

def _targets(report: dict) -> dict:
    out = {}
    for section, key, op, bound in TARGETS:
        value = (report.get(section) or {}).get(key)
        ok = None
        if isinstance(value, (int, float)) and math.isfinite(value):
            ok = value >= bound if op == ">=" else value <= bound
        out[f"{section}.{key} {op} {bound:g}"] = {"value": value, "met": ok}
    return out


def run_bench(quick: bool = False) -> dict:
    from resadapt.experiments.bench_learner import bench_learner

    start = time.perf_counter()
    report: dict = {"machine": machine(), "quick": quick}
    report["learner"] = bench_learner(quick=quick)
    learner = report["learner"]
    if learner.get("update_us") and learner.get("update_us_k1000"):
        learner["update_growth_k1000"] = round(learner["update_us_k1000"]
                                               / learner["update_us"], 3)
    duration = 1.0 if quick else 4.0
    repeats = 1 if quick else 3
    for robot in ("biped", "quadruped"):
        try:
            report[robot] = bench_robot(robot, duration, repeats)
        except ImportError as exc:
            report[robot] = {"error": f"{type(exc).__name__}: {exc}"}
    if not quick:
        report["quadruped_kalman"] = bench_robot(
            "quadruped", duration, 1, scenario="no-payload",
            overrides={"estimator": "kalman", "learn": "linear"})
    report["qp"] = bench_qp(quick=quick)
    report["targets"] = _targets(report)
    report["machine"]["load_average_end"] = _load()
    report["bench_wall_s"] = round(time.perf_counter() - start, 2)
    return report


def _print_text(report: dict, indent: str = "") -> None:
    for key, value in report.items():
        if isinstance(value, dict):
            print(f"{indent}{key}:")
            _print_text(value, indent + "  ")
        else:
            print(f"{indent}{key}: {value}")


def bench_command(json_output: bool = False, quick: bool = False) -> int:
    report = run_bench(quick=quick)
    if json_output:
        print(dumps(report))
    else:
        _print_text(report)
    sys.stdout.flush()
    return 0
