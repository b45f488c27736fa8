"""``resadapt bench``: performance figures of SPEC 6, as ratios measured in one run.

Figures:
- ``learner``: per-step update+solve of the sliding-window ridge vs a from-scratch numpy refit
  of the same window (k = 100 and 1000), the biped's d = m = 4 learner, and the batched learner.
- ``qp``: the QP solvers we tried, on the same biped- and quadruped-shaped problems.
- ``biped`` / ``quadruped``: control step median and p99 [us] and realtime factor of a short
  closed-loop run with the residual controller.
The last line of ``--json`` output is one JSON object with all of them.
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np

from resadapt.experiments.artifacts import dumps


def _machine() -> dict:
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }


def _qp_problems(rng: np.random.Generator, n_problems: int):
    """Biped-like (5 vars, CLF row + box) and quadruped-like (12 forces, pyramid) QPs."""
    from resadapt.control.qp import QuadraticProgram

    biped, quad = [], []
    for _ in range(n_problems):
        H = np.diag(np.r_[np.full(4, 2.0), 2e4])
        g = rng.normal(0, 1, 5)
        A = np.r_[rng.normal(0, 10, 4), -1.0][None, :]
        biped.append(QuadraticProgram(H, g, A, np.array([-np.inf]), rng.normal(0, 50, 1),
                                      lb=np.r_[np.full(4, -150.0), 0.0],
                                      ub=np.r_[np.full(4, 150.0), np.inf]))
        G = rng.normal(0, 1, (6, 12))
        Hq = G.T @ np.diag([1, 1, 1, 10, 10, 1.0]) @ G + 1e-4 * np.eye(12)
        gq = -G.T @ rng.normal(0, 20, 6)
        mu = 0.45
        rows = []
        for leg in range(4):
            for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                r = np.zeros(12)
                r[3 * leg + 0], r[3 * leg + 1], r[3 * leg + 2] = sx, sy, -mu
                rows.append(r)
        Aq = np.array(rows)
        lb = np.tile([-np.inf, -np.inf, 10.0], 4)
        ub = np.tile([np.inf, np.inf, 1000.0], 4)
        quad.append(QuadraticProgram(Hq, gq, Aq, np.full(16, -np.inf), np.zeros(16), lb, ub))
    return {"biped_clf_qp": biped, "quadruped_force_qp": quad}


def bench_qp(n_problems: int = 200) -> dict:
    """Median solve time [us] per solver and problem family (same problems for all)."""
    from resadapt.control.qp import solve_qp

    rng = np.random.default_rng(0)
    families = _qp_problems(rng, n_problems)
    out: dict = {}
    for family, problems in families.items():
        row = {}
        for solver in ("daqp", "quadprog"):
            times = []
            for qp in problems:
                t0 = time.perf_counter()
                solve_qp(qp, solver)
                times.append(time.perf_counter() - t0)
            row[f"{solver}_us"] = round(float(np.median(times)) * 1e6, 2)
        try:
            import qpsolvers

            times = []
            for qp in problems:
                t0 = time.perf_counter()
                if qp.A is not None:
                    qpsolvers.solve_qp(qp.H, qp.g, qp.A, qp.upper, lb=qp.lb, ub=qp.ub,
                                       solver="proxqp")
                times.append(time.perf_counter() - t0)
            row["qpsolvers_proxqp_us"] = round(float(np.median(times)) * 1e6, 2)
        except Exception as exc:  # optional extra
            row["qpsolvers_proxqp_us"] = None
            row["qpsolvers_note"] = f"{type(exc).__name__}: {exc}"[:120]
        out[family] = row
    return out


def bench_robot(robot: str, scenario: str | None, duration_s: float) -> dict:
    from resadapt.experiments.run import RunRequest, execute

    outcome = execute(RunRequest(robot=robot, controller="residual", scenario=scenario,
                                 duration_s=duration_s))
    timing = outcome.summary["timing"]
    result = {
        "scenario": outcome.summary["scenario"],
        "simulated_s": outcome.summary["survived_s"],
        "fell": outcome.summary["fell"],
        "control_step_us_median": timing["control_step_us_median"],
        "control_step_us_p99": timing["control_step_us_p99"],
        "realtime_factor": timing["realtime_factor"],
    }
    breakdown = getattr(outcome.robot, "timing_breakdown_us", None)
    if callable(breakdown):
        result["breakdown_us_median"] = breakdown()
    return result


def run_bench(quick: bool = False) -> dict:
    from resadapt.experiments.bench_learner import bench_learner

    report: dict = {"machine": _machine()}
    report["learner"] = bench_learner(quick=quick)
    report["qp"] = bench_qp(50 if quick else 300)
    duration = 1.0 if quick else 5.0
    for robot, scenario in (("biped", "nominal"), ("quadruped", "no-payload")):
        try:
            report[robot] = bench_robot(robot, scenario, duration)
        except ImportError as exc:
            report[robot] = {"error": f"{type(exc).__name__}: {exc}"}
    return report


def bench_command(json_output: bool = False, quick: bool = False) -> int:
    report = run_bench(quick=quick)
    if not json_output:
        for section, values in report.items():
            print(f"{section}:")
            if isinstance(values, dict):
                for k, v in values.items():
                    print(f"  {k}: {v}")
        sys.stdout.flush()
    else:
        print(dumps(report))
    return 0
