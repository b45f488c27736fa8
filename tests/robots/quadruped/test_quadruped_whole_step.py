"""The A1's whole control step in one compiled call against the two-call step, step by step.

Two robots of one configuration are stepped in lockstep, as the run loop steps them: one makes
the whole step (``whole_step_at``) whenever the controller binds it, the other the two-call
step (plan, the residual's Python update, QP and legs), forced by a pass-through spy on its QP's
``record_step`` (a hooked part keeps today's path). After every step the torques, the model the
QP used, the residual's counters and its held input must be equal bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.robots.quadruped import SPEC

COUNTERS = ("learned", "refused", "skipped", "fallbacks", "gated", "shrunk", "fallback",
            "learned_now")


def _robot(overrides, controller="residual", config=None):
    if config is None:
        config = apply_overrides(SPEC.default_config(), overrides)
    return SPEC.build(config, controller, 3)


def _spy(owner, name, calls):
    """Replace ``owner.name`` by a pass-through that counts its calls (a tool's hook)."""
    method = getattr(owner, name)

    def spy(*args, **kwargs):
        calls.append(name)
        return method(*args, **kwargs)

    setattr(owner, name, spy)


def _step(robot):
    robot.control()
    robot.record()
    robot.advance()


def _same(whole, two, k):
    cw, ct = whole.controller, two.controller
    np.testing.assert_array_equal(cw.tau, ct.tau, err_msg=f"tau, step {k}")
    np.testing.assert_array_equal(whole.tau_cmd, two.tau_cmd, err_msg=f"tau_cmd, step {k}")
    np.testing.assert_array_equal(cw.a, ct.a, err_msg=f"a, step {k}")
    np.testing.assert_array_equal(cw.b, ct.b, err_msg=f"b, step {k}")
    np.testing.assert_array_equal(cw.qp.forces, ct.qp.forces, err_msg=f"forces, step {k}")
    rw, rt = whole.residual, two.residual
    if rw is not None:
        for name in COUNTERS:
            assert getattr(rw, name) == getattr(rt, name), f"{name}, step {k}"
        np.testing.assert_array_equal(rw.u_held, rt.u_held, err_msg=f"u_held, step {k}")
        np.testing.assert_array_equal(rw.b_res(), rt.b_res(), err_msg=f"b_res, step {k}")
    assert cw.qp.result.found == ct.qp.result.found, f"found, step {k}"
    assert cw.qp_failures == ct.qp_failures


def _lockstep(whole, two, steps, on_step=None):
    calls: list = []
    _spy(two.controller.qp, "record_step", calls)
    for k in range(steps):
        if on_step is not None:
            on_step(k, whole)
        _step(whole)
        _step(two)
        _same(whole, two, k)
    assert calls, "the two-call robot made the two-call step"
    return calls


@pytest.mark.parametrize("controller, overrides, whole_path", [
    ("residual", {"payload.mass": "12"}, True),  # the roll split (the default)
    ("residual", {"payload.mass": "12", "roll_unit": "0"}, True),  # one window, six rows
    ("residual", {"payload.mass": "12", "learn": "linear"}, True),  # three rows
    ("nominal", {"payload.mass": "6"}, True),
    ("residual", {"faults.dropout_rate": "0.05", "faults.sensor_nan_rate": "0.02",
                  "payload.mass": "8"}, True),
    # the Kalman estimate differenced (window 1): estimated in Python, the rest in one call
    ("residual", {"estimator": "kalman", "label_source": "difference", "payload.mass": "6"},
     True),
    # a delay, each label with the last input (the default): the delay line in Python, the rest
    ("residual", {"delay.sensor": "0.002", "delay.actuation": "0.002"}, True),
    # the IMU's label, a delay matched to its input: a lagged held input, the two-call step
    ("residual", {"estimator": "kalman", "payload.mass": "6"}, False),
    ("residual", {"delay.sensor": "0.002", "delay.actuation": "0.002",
                  "delay.match_input": "true"}, False),
    ("l1", {"payload.mass": "6"}, False),
    # the roll row's own floor and innovation test: in the split's workspace, the same call
    ("residual", {"payload.mass": "12", "roll_min_gain": "0.3", "roll_gate": "3"}, True),
    # learners whose update is not one compiled call: the two-call step
    ("residual", {"payload.mass": "6", "learner.backend": "numpy"}, False),
    ("residual", {"payload.mass": "6", "learner.method": "rls"}, False),
])
def test_whole_step_equals_the_two_call_step(controller, overrides, whole_path):
    whole, two = _robot(overrides, controller), _robot(overrides, controller)
    latches: list = []
    _spy(whole.controller, "_latch", latches)
    _lockstep(whole, two, 400)
    assert (whole.controller._whole is not None) == whole_path
    assert two.controller._whole is None
    # the run did something: legs lifted off (the latch between the two calls), the residual
    # learned, and faults were met where asked for
    assert len(latches) >= 2
    if controller == "residual":
        assert whole.residual.learned > 100
    if "faults.dropout_rate" in overrides:
        assert whole.sensor_faults > 0 and whole.residual.skipped > 0


def test_a_hook_attached_mid_run_takes_the_two_call_step():
    """A spy on the residual's ``update`` attached at step 150 is called from then on (the
    whole step is left for the two-call one) and the run goes on as the two-call robot's; a
    swapped-in learner is bound anew."""
    overrides = {"payload.mass": "12"}
    whole, two = _robot(overrides), _robot(overrides)
    calls: list = []

    def on_step(k, robot):
        if k == 150:
            assert robot.controller._whole is not None
            _spy(robot.residual, "update", calls)

    _lockstep(whole, two, 300, on_step)
    assert len(calls) == 150 and whole.controller._whole is None


def test_a_split_group_hooked_mid_run_is_honoured():
    overrides = {"payload.mass": "12"}
    whole, two = _robot(overrides), _robot(overrides)
    calls: list = []

    def on_step(k, robot):
        if k == 100:
            _spy(robot.residual.roll, "begin_update", calls)

    _lockstep(whole, two, 200, on_step)
    assert len(calls) == 100 and whole.controller._whole is None


def test_a_qp_solve_hooked_mid_run_is_honoured():
    overrides = {"payload.mass": "6"}
    whole, two = _robot(overrides), _robot(overrides)
    calls: list = []

    def on_step(k, robot):
        if k == 100:
            _spy(robot.controller.qp.in_place, "solve", calls)

    _lockstep(whole, two, 200, on_step)
    assert len(calls) == 100


def test_phase_by_phase_set_mid_run_takes_effect():
    overrides = {"payload.mass": "12"}
    whole, two = _robot(overrides), _robot(overrides)
    calls: list = []

    def on_step(k, robot):
        if k == 100:
            _spy(robot.controller, "_nominal", calls)  # a phase only the by-phase step calls
            robot.controller.phase_by_phase = True

    _lockstep(whole, two, 200, on_step)
    assert len(calls) == 100


def test_failed_solves_fall_back_alike():
    """A least normal force per stance foot of 1.5 m g: on some steps the stance QP's torque
    rows and force bounds contradict (8 of the first 300 steps). The whole step's failed solves
    take the fallback forces, their legs and their wrench as the held input, as the two-call
    step does."""
    overrides = {"gains.fz_min_ratio": "1.5", "gains.fz_max_ratio": "20"}
    whole, two = _robot(overrides), _robot(overrides)
    found = []

    def on_step(k, robot):
        if k:
            found.append(robot.controller.qp.result.found)

    _lockstep(whole, two, 300, on_step)
    assert whole.controller._whole is not None
    assert 0 < found.count(False) < len(found)


def test_always_infeasible_qp_falls_back_every_step():
    config = SPEC.default_config()
    config = dataclasses.replace(
        config, gains=dataclasses.replace(config.gains, fz_min_ratio=5.0, fz_max_ratio=1.0))
    whole, two = _robot(None, config=config), _robot(None, config=config)
    _lockstep(whole, two, 60)
    assert whole.controller.qp_failures == 60 and not whole.controller.qp.result.found


def test_the_result_of_a_whole_step_solve_is_recorded_when_read():
    robot = _robot({"payload.mass": "6"})
    for _ in range(20):
        _step(robot)
    qp = robot.controller.qp
    result = qp.result
    assert result.found and result.iterations > 0 and result.status == "daqp exitflag 1"
    assert result.x is qp.forces and result.problem is qp.problem


@pytest.mark.parametrize("overrides", [{"payload.mass": "12"}, {"learn": "linear"}])
def test_profile_true_stamps_the_whole_step_and_changes_nothing(overrides):
    """``profile=true``: the whole step's call stamps its phases (the stamped profiler sees
    every step after the residual's first two, lift-offs included: two stamped calls then);
    the run is the unprofiled one. ``profile=phases`` times the parts one call each."""
    from resadapt.robots.quadruped.controller import STAMPED_PHASES
    from resadapt.sim.loop import run_loop
    from resadapt.sim.profile import StampProfiler

    plain = run_loop(_robot(overrides), 0.6).series
    robot = _robot({**overrides, "profile": "true"})
    stamped = run_loop(robot, 0.6).series
    for key in plain:
        np.testing.assert_array_equal(plain[key], stamped[key], err_msg=key)
    profiler = robot.profiler
    assert isinstance(profiler, StampProfiler) and profiler.stamp_phases == STAMPED_PHASES
    assert robot.controller._whole is not None and not robot.controller.phase_by_phase
    assert profiler.n_stamped == profiler.n_steps - 2 == 298
    samples = profiler.samples_us()
    for name in STAMPED_PHASES:
        assert (samples[name] >= 0).all(), name
    assert np.median(samples["learner"]) > 0 and np.median(samples["qp_solve"]) > 0
    # the phases, the Python around the call and the timers' own cost: within the step (the
    # attached wrapper's own call stays outside its clock readings)
    parts = sum(samples[name] for name in (*STAMPED_PHASES, "other", "profiler"))
    assert (parts <= samples["control"] + 1e-6).all()

    by_phase = _robot({**overrides, "profile": "phases"})
    phased = run_loop(by_phase, 0.6).series
    np.testing.assert_array_equal(plain["torque"], phased["torque"])
    assert by_phase.controller.phase_by_phase and by_phase.controller._whole is None
    assert not isinstance(by_phase.profiler, StampProfiler)
    assert {"gait", "learner", "qp_solve"} <= set(by_phase.timing_breakdown_us())
