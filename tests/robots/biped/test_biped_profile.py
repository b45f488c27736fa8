"""RABBIT's opt-in timing breakdown: absent unless asked for, the same run when it is."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import without_timing

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots.biped import SPEC
from resadapt.robots.biped.controller import STAMPED_PHASES
from resadapt.robots.biped.robot import BipedRobot
from resadapt.sim.profile import StampProfiler, breakdown_source

# "profiler": the timers' own bookkeeping (resadapt.sim.profile), a phase of every breakdown
PHASES = {"outputs", "nominal_model", "learner", "qp_build", "qp_solve", "other", "profiler",
          "control"}
# the whole-step call's own stamps (profile=true): the same phases and the solution's take-up
STAMPED = PHASES | {"take_input"}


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


def _same_run(plain, other):
    assert plain.summary["metrics"] == other.summary["metrics"]
    assert without_timing(plain.summary, "overrides") == without_timing(other.summary,
                                                                        "overrides")
    for key in plain.series:
        np.testing.assert_array_equal(plain.series[key], other.series[key], err_msg=key)


@pytest.mark.parametrize("controller", ["nominal", "residual"])
def test_profiled_run_stamps_the_whole_step_and_leaves_the_run_unchanged(controller):
    plain = execute(RunRequest("biped", controller, "mass2x", {}, 0.3))
    profiled = execute(RunRequest("biped", controller, "mass2x", {"profile": "true"}, 0.3))
    breakdown = profiled.summary["timing"]["breakdown_us"]
    assert set(breakdown) == STAMPED
    assert all(np.isfinite(v) and v >= 0 for v in breakdown.values())
    c, p = profiled.robot.controller, profiled.robot.profiler
    # the step that runs unprofiled: the whole-step call, its own stamps
    assert isinstance(p, StampProfiler) and breakdown_source(p) == "stamps"
    assert not c.by_phase and c._whole is not None and plain.robot.controller._whole is not None
    assert p.n_steps == 300
    # stamped: every step but the first (the reading arrays are bound once seen twice) and,
    # with the residual, the second (it holds its first sample after it): the parts' path
    assert p.n_stamped == (298 if controller == "residual" else 299)
    samples = p.samples_us()
    stamped = sum(samples[k] for k in STAMPED_PHASES)
    assert (stamped <= samples["control"]).all()
    assert (samples["qp_solve"] > 0).all() and (samples["nominal_model"] > 0).all()
    if controller == "nominal":
        assert breakdown["learner"] == 0.0  # stamped as an empty interval
    else:
        assert (samples["learner"] > 0).all()
    _same_run(plain, profiled)


def test_profile_phases_times_the_parts_and_leaves_the_run_unchanged():
    plain = execute(RunRequest("biped", "residual", "mass2x", {}, 0.3))
    profiled = execute(RunRequest("biped", "residual", "mass2x", {"profile": "phases"}, 0.3))
    breakdown = profiled.summary["timing"]["breakdown_us"]
    assert set(breakdown) == PHASES
    assert all(np.isfinite(v) and v >= 0 for v in breakdown.values())
    assert breakdown["control"] >= max(v for k, v in breakdown.items() if k != "control")
    c = profiled.robot.controller
    assert c.by_phase and c._whole is None
    assert breakdown_source(profiled.robot.profiler) == "phases"
    assert profiled.robot.profiler.n_steps == 300
    _same_run(plain, profiled)


def test_profile_is_validated():
    with pytest.raises(ConfigError, match="valid: false, true, phases"):
        apply_overrides(SPEC.default_config(), {"profile": "yes please"})


def test_an_unfused_step_is_profiled_by_phase():
    """Sensor noise needs the observer and the span acceleration, which only the parts'
    path makes: profile=true then times the parts."""
    config = apply_overrides(SPEC.default_config(), {"sensor_noise": "1", "profile": "true"})
    robot = BipedRobot(config, "residual", 0)
    for _ in range(5):
        robot.control()
        robot.advance()
    assert robot.controller.by_phase and breakdown_source(robot.profiler) == "phases"
    assert set(robot.timing_breakdown_us()) == PHASES | {"estimation"}  # the noise


def test_sensor_guard_is_timed_as_estimation_and_profiling_can_start_late():
    config = apply_overrides(SPEC.default_config(), {"faults.dropout_rate": "0.01"})
    robot = BipedRobot(config, "residual", 0)
    robot.enable_profiling()
    robot.enable_profiling()  # idempotent: one set of wrappers
    for _ in range(20):
        robot.control()
        robot.advance()
    breakdown = robot.timing_breakdown_us()
    assert set(breakdown) == STAMPED | {"estimation"}
    assert robot.profiler.n_steps == 20 and robot.profiler.n_stamped == 18
    robot = BipedRobot(config, "residual", 0)
    robot.enable_profiling(by_phase=True)
    for _ in range(20):
        robot.control()
        robot.advance()
    assert set(robot.timing_breakdown_us()) == PHASES | {"estimation"}
