"""RABBIT's opt-in timing breakdown: absent unless asked for, the same run when it is."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots.biped import SPEC
from resadapt.robots.biped.robot import BipedRobot

# "profiler": the timers' own bookkeeping (resadapt.sim.profile), a phase of every breakdown
PHASES = {"outputs", "nominal_model", "learner", "qp_build", "qp_solve", "other", "profiler",
          "control"}


def test_not_profiled_by_default_and_nothing_wrapped():
    robot = SPEC.build(SPEC.default_config(), "residual", 0)
    assert robot.profiler is None and robot.timing_breakdown_us() is None
    # the plain methods: no instance attribute (a timing wrapper) shadows a method of the
    # robot or of any part of its controller
    c = robot.controller
    for owner in (robot, c, c.outputs, c.nominal, c.residual, c.qp):
        assert not [k for k in vars(owner) if callable(getattr(type(owner), k, None))], owner
    assert "breakdown_us" not in execute(RunRequest("biped", "nominal", "nominal", {},
                                                    0.05)).summary["timing"]


@pytest.mark.parametrize("controller", ["nominal", "residual"])
def test_breakdown_has_every_phase_and_leaves_the_run_unchanged(controller):
    plain = execute(RunRequest("biped", controller, "mass2x", {}, 0.3))
    profiled = execute(RunRequest("biped", controller, "mass2x", {"profile": "true"}, 0.3))
    breakdown = profiled.summary["timing"]["breakdown_us"]
    expected = PHASES if controller == "residual" else PHASES - {"learner"}
    assert set(breakdown) == expected
    assert all(np.isfinite(v) and v >= 0 for v in breakdown.values())
    assert breakdown["control"] >= max(v for k, v in breakdown.items() if k != "control")
    assert profiled.robot.profiler.n_steps == 300
    # the profiled run times the parts one call each; the plain one makes the whole-step call
    assert profiled.robot.controller.by_phase and profiled.robot.controller._whole is None
    assert plain.robot.controller._whole is not None
    assert plain.summary["metrics"] == profiled.summary["metrics"]
    for key in plain.series:
        np.testing.assert_array_equal(plain.series[key], profiled.series[key], err_msg=key)


def test_sensor_guard_is_timed_as_estimation_and_profiling_can_start_late():
    config = apply_overrides(SPEC.default_config(), {"faults.dropout_rate": "0.01"})
    robot = BipedRobot(config, "residual", 0)
    robot.enable_profiling()
    robot.enable_profiling()  # idempotent: one set of wrappers
    for _ in range(20):
        robot.control()
        robot.advance()
    breakdown = robot.timing_breakdown_us()
    assert set(breakdown) == PHASES | {"estimation"}
    assert robot.profiler.n_steps == 20
