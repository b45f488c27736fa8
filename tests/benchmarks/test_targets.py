"""The bench's targets read the figures of the same report; the memory bound counts bytes."""

from __future__ import annotations

import pytest

from resadapt.experiments.bench import targets
from resadapt.experiments.bench.learner import batched_traffic


def _report(step_us=20.0, learner_us=3.0, qp_us=4.0):
    robot = {"control_step_us_median": step_us, "realtime_factor": 30.0,
             "breakdown_us": {"learner": learner_us, "qp_solve": qp_us},
             "learner_kernel": {"update_us": 1.2}}
    return {"learner": {"speedup": 8.0, "speedup_k1000": 25.0, "batched_speedup": 9.0,
                        "update_us": 1.5},
            "biped": robot, "qp": {"biped": {"solvers": {"daqp_direct": {"median_us": 3.0}}}}}


def test_each_target_has_its_value_and_verdict():
    out = targets.evaluate(_report(), ["biped"])
    assert out["biped.control_step_us_median <= 25"] == {"value": 20.0, "met": True}
    # the robot's own learner kernel, not learner.update_us (d = m = 6), is the denominator
    learner = out["biped.breakdown_us.learner / biped.learner_kernel.update_us <= 3"]
    assert {k: learner[k] for k in ("value", "met", "numerator", "denominator")} == {
        "value": 2.5, "met": True, "numerator": 3.0, "denominator": 1.2}
    assert "window" in learner["denominator_is"]
    assert not any("learner.update_us" in key for key in out)
    qp = out["biped.breakdown_us.qp_solve / qp.biped.solvers.daqp_direct.median_us <= 1.5"]
    assert qp["value"] == pytest.approx(4.0 / 3.0, abs=1e-3) and qp["met"] is True
    assert out["learner.batched_speedup >= 20"]["met"] is False


def test_missed_and_missing_figures():
    out = targets.evaluate(_report(step_us=30.0, qp_us=6.0), ["biped"])
    assert out["biped.control_step_us_median <= 25"]["met"] is False
    assert out["biped.breakdown_us.qp_solve / qp.biped.solvers.daqp_direct.median_us"
               " <= 1.5"]["met"] is False
    report = _report()
    del report["qp"]
    out = targets.evaluate(report, ["biped"])
    key = "biped.breakdown_us.qp_solve / qp.biped.solvers.daqp_direct.median_us <= 1.5"
    assert out[key]["value"] is None and out[key]["met"] is None


def test_batched_traffic_counts_state_once_read_once_written():
    small, big = batched_traffic(1, 1, 100), batched_traffic(6, 6, 100)
    assert 0 < small["state_bytes"] < big["state_bytes"] < big["with_work_bytes"]
    # the window length only enters through the amortized rebuild read, not per step
    longer = batched_traffic(6, 6, 1000)
    assert longer["state_bytes"] == pytest.approx(big["state_bytes"])
