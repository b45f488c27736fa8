"""Short closed-loop runs of the A1: the contract every controller/estimator must meet."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.experiments.config import apply_overrides
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.robot import payload_mass_at
from resadapt.sim.loop import run_loop


def _has_learning() -> bool:
    try:
        from resadapt.learning import FiniteDifferenceAccel, ResidualModel, make_learner  # noqa
    except ImportError:
        return False
    return True


needs_learning = pytest.mark.skipif(not _has_learning(), reason="resadapt.learning API missing")


def _run(controller, overrides=None, duration=1.5, seed=0):
    config = apply_overrides(SPEC.default_config(), overrides or {})
    robot = SPEC.build(config, controller, seed)
    return robot, run_loop(robot, duration)


REQUIRED = ("t", "vx", "vx_cmd", "height", "height_cmd", "roll", "pitch", "torque",
            "payload_mass", "foot_force", "contact", "residual_weight_norm",
            "residual_bias_norm", "qp_found", "vx_est")


@pytest.mark.parametrize("controller", [
    "nominal", pytest.param("residual", marks=needs_learning)])
def test_short_trot_walks(controller):
    robot, res = _run(controller)
    assert not res.fell, res.fall_reason
    for key in REQUIRED:
        assert key in res.series and np.all(np.isfinite(res.series[key])), key
    assert res.series["torque"].shape == (res.n_steps, 12)
    assert np.max(np.abs(res.series["torque"])) <= 33.5 + 1e-9
    assert robot.qp_failures == 0
    m = robot.metrics(res.series)
    assert set(m) == set(SPEC.metric_names)
    assert m["mean_forward_speed"] > 0.3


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
                                       ("payload.mass", "-1")])
def test_bad_keys_raise_project_errors(key, value):
    with pytest.raises((ConfigError, UnknownChoiceError)):
        apply_overrides(SPEC.default_config(), {key: value})
