"""``resadapt bench --json --quick`` runs and reports every figure (no timed assertions)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

REQUIRED = [
    "learner.update_us", "learner.refit_us", "learner.speedup",
    "learner.update_us_k1000", "learner.refit_us_k1000", "learner.speedup_k1000",
    "learner.biped_update_us", "learner.biped_speedup",
    "learner.batched_per_robot_us", "learner.batched_speedup",
    "learner.batched_memory.state_bytes", "learner.batched_memory.copy_bandwidth_gb_s",
    "learner.batched_memory.min_per_robot_us", "learner.batched_memory.measured_over_min",
    "machine.copy_bandwidth_gb_s_256mb",
    "biped.control_step_us_median", "biped.control_step_us_p99", "biped.realtime_factor",
    "quadruped.control_step_us_median", "quadruped.control_step_us_p99",
    "quadruped.realtime_factor",
    "biped.breakdown_us.nominal_model", "biped.breakdown_us.learner",
    "biped.breakdown_us.qp_build", "biped.breakdown_us.qp_solve", "biped.breakdown_us.control",
    "biped.breakdown_us.take_input", "biped.stamp_cost_ns", "biped.breakdown_steps",
    "quadruped.breakdown_us.estimation", "quadruped.breakdown_us.nominal_model",
    "quadruped.breakdown_us.learner", "quadruped.breakdown_us.qp_build",
    "quadruped.breakdown_us.qp_solve", "quadruped.breakdown_us.control",
]
SOLVERS = ["daqp_direct", "solve_qp_daqp", "quadprog_direct", "solve_qp_quadprog", "daqp_compiled"]


def _get(report: dict, dotted: str):
    node = report
    for part in dotted.split("."):
        assert isinstance(node, dict) and part in node, f"missing {dotted}"
        node = node[part]
    return node


def _positive(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value) and value > 0


@pytest.fixture(scope="module")
def report():
    # a hang guard, not a speed bound: from a fresh clone the bench compiles every kernel
    # (measured 192 s on the loaded 2-core VM), beside the other test worker's compiles
    proc = subprocess.run([sys.executable, "-m", "resadapt", "bench", "--json", "--quick"],
                          capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, proc.stderr[-2000:]
    last = proc.stdout.strip().splitlines()[-1]
    return json.loads(last)


@pytest.mark.parametrize("key", REQUIRED)
def test_figure_is_a_positive_number(report, key):
    assert _positive(_get(report, key)), (key, _get(report, key))


@pytest.mark.parametrize("robot", ["biped", "quadruped"])
def test_qp_solvers_side_by_side_on_recorded_problems(report, robot):
    qp = report["qp"][robot]
    assert qp["n_problems"] >= 50 and _positive(qp["in_loop_solve_us_median"])
    for name in SOLVERS:
        row = qp["solvers"][name]
        assert _positive(row["median_us"]) and _positive(row["p99_us"]), (name, row)
        assert row["failures"] >= 0
    assert qp["solvers"]["solve_qp_daqp"]["failures"] == 0  # our path solves every one


def test_targets_and_machine_are_reported(report):
    assert report["quick"] is True and report["machine"]["cpus"] >= 1
    # the biped's step stamps its own phases; the A1's breakdown says which path it timed
    assert report["biped"]["breakdown_source"] == "stamps"
    assert report["quadruped"]["breakdown_source"] in ("stamps", "phases")
    for name, target in report["targets"].items():
        assert target["met"] in (True, False), name
        assert _positive(target["value"]), name
    for robot in ("biped", "quadruped"):  # the in-loop costs against their kernels
        ratio = report["targets"][f"{robot}.breakdown_us.qp_solve / qp.{robot}.solvers."
                                  "daqp_direct.median_us <= 1.5"]
        assert ratio["value"] == pytest.approx(ratio["numerator"] / ratio["denominator"],
                                               abs=1e-3)
        ratio = report["targets"][f"{robot}.breakdown_us.learner / {robot}.learner_kernel."
                                  "update_us <= 3"]
        assert ratio["denominator"] == report[robot]["learner_kernel"]["update_us"] > 0
        windows = report[robot]["learner_kernel"]["windows"]
        assert windows and all(_positive(w["update_us"]) for w in windows)
        assert sum(w["update_us"] for w in windows) == pytest.approx(ratio["denominator"],
                                                                      abs=2e-3)


def test_sweep_scaling_script_reports_a_ratio_and_equal_tables():
    """benchmarks/sweep_scaling.py --quick: 1 vs 2 workers on the same sweep (no timing bound)."""
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "sweep_scaling.py"
    proc = subprocess.run([sys.executable, str(script), "--quick", "--workers", "2"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["tables_agree"] is True and result["cells"] == 4
    assert _positive(result["speedup"]) and _positive(result["wall_s_1_worker"])
    assert result["efficiency"] == pytest.approx(result["speedup"] / 2, abs=1e-3)
