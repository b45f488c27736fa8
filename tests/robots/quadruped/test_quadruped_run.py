"""Short closed-loop runs of the A1: the contract every controller/estimator must meet."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.robot import payload_mass_at
from resadapt.sim.loop import run_loop


def _run(controller, overrides=None, duration=1.5, seed=0):
    config = apply_overrides(SPEC.default_config(), overrides or {})
    robot = SPEC.build(config, controller, seed)
    return robot, run_loop(robot, duration)


REQUIRED = ("t", "vx", "vx_cmd", "height", "height_cmd", "roll", "pitch", "torque",
            "torque_cmd", "payload_mass", "foot_force", "contact", "residual_weight_norm",
            "residual_bias_norm", "qp_found", "vx_est", "model_fallback")


@pytest.mark.parametrize("controller", ["nominal", "residual"])
def test_short_trot_walks(controller):
    robot, res = _run(controller)
    assert not res.fell, res.fall_reason
    for key in REQUIRED:
        assert key in res.series and np.all(np.isfinite(res.series[key])), key
    assert res.series["torque"].shape == (res.n_steps, 12)
    assert np.max(np.abs(res.series["torque"])) <= 33.5 + 1e-9
    # Stance torques are QP constraints: even the request stays inside the limit here.
    assert np.max(np.abs(res.series["torque_cmd"])) <= 33.5 + 1e-6
    assert robot.qp_failures == 0
    m = robot.metrics(res.series)
    assert set(m) == set(SPEC.metric_names)
    assert m["mean_forward_speed"] > 0.3
    if controller == "residual":
        assert robot.residual.ready
        assert np.any(res.series["residual_weight_norm"] > 0)  # D_res is learned and used
        assert m["model_fallback_fraction"] < 0.05


def test_residual_learns_last_step_sample():
    """Label timing: the sample learned at step t is u_{t-1} = G f_{t-1} (scaled) with label
    (v_t - v_{t-1}) / dt - (a_bar_{t-1} u_{t-1} + b_bar_{t-1}), v the (linear, angular)
    world velocity the controller was given, in each group of rows of the residual (the five
    rows and the roll row, each in its own units). (Innovation test off: every sample
    learned.)"""
    config = apply_overrides(SPEC.default_config(), {"learner.gate": "0"})
    robot = SPEC.build(config, "residual", 0)
    ctrl = robot.controller
    dt = robot.control_period_s
    u, a_bar, b_bar, vel = [], [], [], []
    for _ in range(60):
        robot.control()
        state = robot.estimator.state
        vel.append(np.concatenate([state.v_world, state.omega_world]))
        u.append(ctrl.wrench.copy())
        a_bar.append(ctrl.a_bar.copy())
        b_bar.append(ctrl.b_bar.copy())
        robot.advance()
    robot.control()  # learns the sample of the last step above
    vel.append(np.concatenate([robot.estimator.state.v_world,
                               robot.estimator.state.omega_world]))
    split = robot.residual
    assert len(split.steps) == 2 and split.learned == 60
    for step, rows in zip(split.steps, split.groups, strict=True):
        u_win, y_win = step.learner.window_samples()
        assert u_win.shape[0] == 60  # one sample per finished step: steps 0..59
        for s in (0, 30, 59):
            acc = (vel[s + 1] - vel[s]) / dt
            np.testing.assert_allclose(u_win[s], u[s] * step.input_scale, rtol=1e-12,
                                       atol=1e-12)
            label = acc - (a_bar[s] @ u[s] + b_bar[s])
            np.testing.assert_allclose(y_win[s], label[list(rows)], rtol=1e-9, atol=1e-9)


class _FixedResidual:
    """A learner stub whose (weight, bias) are given and never change."""

    n_inputs, ready = 6, True

    def __init__(self, weight, bias):
        self.weight, self.bias = weight, bias
        self.n_outputs = weight.shape[0]

    def learn_one(self, u, label):
        return True

    def reset(self):
        pass


def test_failed_gain_check_falls_back_to_nominal_gain():
    """A learned D_res that makes D_bar + D_res indefinite is not used as a gain: the QP gets
    the nominal gain, with the corrected model's value at the last input as offset. The check
    acts on the model assembled from both groups of rows (z reversed in the five rows' group,
    an offset in the roll row's)."""
    robot = SPEC.build(SPEC.default_config(), "residual", 0)
    ctrl, residual = robot.controller, robot.residual
    main, roll = residual.steps
    bad = np.zeros((5, 6))
    bad[2, 2] = -3.0 / main.input_scale[2] / 11.02  # z gain reversed
    main.set_learner(_FixedResidual(bad, np.ones(5)))
    roll.set_learner(_FixedResidual(np.zeros((1, 6)), np.ones(1)))
    state = robot.estimator.update(ctrl.gait.in_stance)
    ctrl.compute(0.0, state)
    u_prev = ctrl.wrench.copy()
    state = robot.estimator.update(ctrl.gait.in_stance)
    ctrl.compute(0.002, state)
    assert ctrl.model_fallback and residual.fallbacks == 2
    np.testing.assert_array_equal(ctrl.a, ctrl.a_bar)
    expected = ctrl.b_bar + 1.0
    expected[2] += bad[2, 2] * main.input_scale[2] * u_prev[2]
    np.testing.assert_allclose(ctrl.b, expected, rtol=1e-12)


def test_unknown_controller_raises_naming_the_valid_ones():
    with pytest.raises(UnknownChoiceError, match="l1, nominal, oracle, residual, rff"):
        SPEC.build(SPEC.default_config(), "residul", 0)


def test_same_seed_same_run():
    _, a = _run("nominal", {"estimator": "kalman"}, duration=0.4, seed=3)
    _, b = _run("nominal", {"estimator": "kalman"}, duration=0.4, seed=3)
    np.testing.assert_array_equal(a.series["torque"], b.series["torque"])


def test_kalman_velocity_tracks_truth():
    """On a known motion (the trot at 0.5 m/s), the estimate follows the true speed."""
    _, res = _run("nominal", {"estimator": "kalman"}, duration=3.0)
    assert not res.fell
    s = res.series
    late = s["t"] > 1.5
    err = s["vx_est"][late] - s["vx"][late]
    assert abs(np.mean(err)) < 0.06  # leg odometry reads ~4 cm/s low at 0.5 m/s (see docs)
    assert np.sqrt(np.mean(err**2)) < 0.1
    assert np.mean(np.abs(s["height_est"][late] - s["height"][late])) < 0.01


def test_payload_schedule_and_ramp():
    c = apply_overrides(SPEC.default_config(), {"payload.schedule": "0.9:5,5.4:10"})
    assert payload_mass_at(c, 0.0) == 0.9
    assert payload_mass_at(c, 7.0) == 5.4
    assert payload_mass_at(c, 99.0) == 5.4
    r = apply_overrides(SPEC.default_config(), {"payload.rate": "5"})
    assert payload_mass_at(r, 2.0) == pytest.approx(10.0)


def test_payload_is_applied_to_the_plant():
    robot, res = _run("nominal", {"payload.rate": "5"}, duration=0.5)
    pid = robot.model.body("payload").id
    assert robot.model.body_mass[pid] == pytest.approx(5.0 * (0.5 - 0.002), abs=1e-6)
    assert res.series["payload_mass"][-1] == pytest.approx(robot.model.body_mass[pid], abs=0.011)


def test_every_scenario_resolves():
    for scenario in SPEC.scenarios.values():
        apply_overrides(SPEC.default_config(), scenario.overrides)
    assert SPEC.default_scenario in SPEC.scenarios


@pytest.mark.parametrize("key,value", [("payload.offset", "1,2"), ("estimator", "magic"),
                                       ("gains.kp", "1,2,3"), ("nope", "1"),
                                       ("payload.mass", "-1"), ("min_gain_ratio", "nan"),
                                       ("min_gain_ratio", "1")])
def test_bad_keys_raise_project_errors(key, value):
    with pytest.raises((ConfigError, UnknownChoiceError)):
        apply_overrides(SPEC.default_config(), {key: value})


def test_payload_at_rated_torque_is_the_payload_when_the_command_first_reaches_33_5():
    import math

    import numpy as np

    from resadapt.robots.quadruped.robot import _payload_at_rated_torque

    t = np.arange(0.0, 3.0, 0.5)
    torque = np.zeros((t.size, 12))
    torque[1, 3] = 40.0  # before the first second: a start-up transient, ignored
    torque[4, 7] = -33.5
    series = {"t": t, "torque_cmd": torque, "payload_mass": 5.0 * t}
    rated = np.full(12, 33.5)
    assert _payload_at_rated_torque(series, rated) == 10.0
    torque[4, 7] = -20.0
    assert math.isnan(_payload_at_rated_torque(series, rated))
    # per-joint ratings (a Go2's knees are rated 45.43 N m, its hips 23.7): joint 7 is a
    # thigh, so 20 N m stays below it, and a hip at 23.7 reaches its own
    rated = np.tile([23.7, 23.7, 45.43], 4)
    assert math.isnan(_payload_at_rated_torque(series, rated))
    torque[5, 0] = 23.7
    assert _payload_at_rated_torque(series, rated) == 12.5
