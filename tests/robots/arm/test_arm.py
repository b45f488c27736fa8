"""The arm end to end: the residual beats the payload-blind computed-torque controller."""

import numpy as np
import pytest
from helpers import without_timing

from resadapt.control.mujoco_nominal import MujocoJointSpaceModel
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots.arm.model import build_model


def test_nominal_terms_match_simulated_acceleration():
    import mujoco

    model = build_model(0.0)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    nominal = MujocoJointSpaceModel(build_model(0.0))
    for _ in range(5):
        data.qpos[:] = rng.uniform(-2, 2, 2)
        data.qvel[:] = rng.uniform(-3, 3, 2)
        data.ctrl[:] = rng.uniform(-10, 10, 2)
        mujoco.mj_forward(model, data)
        a, b = nominal.terms(data.qpos, data.qvel)
        np.testing.assert_allclose(a @ data.ctrl + b, data.qacc, rtol=1e-9, atol=1e-9)


@pytest.fixture(scope="module")
def payload_runs():
    return {
        c: execute(RunRequest("arm", c, "payload", duration_s=4.0)).summary
        for c in ("nominal", "residual")
    }


def test_residual_cuts_tracking_error_at_least_5x(payload_runs):
    nominal = payload_runs["nominal"]["metrics"]["rms_tracking_error"]
    residual = payload_runs["residual"]["metrics"]["rms_tracking_error"]
    assert residual * 5 <= nominal, (nominal, residual)


def test_nominal_plant_is_tracked_by_both():
    for controller in ("nominal", "residual"):
        s = execute(RunRequest("arm", controller, "nominal", duration_s=2.0)).summary
        assert s["metrics"]["rms_tracking_error"] < 1e-2, s


def test_same_seed_same_summary():
    req = RunRequest("arm", "residual", "payload", {"sensor_noise": "0.01"}, 1.0, seed=3)
    assert without_timing(execute(req).summary) == without_timing(execute(req).summary)


@pytest.mark.parametrize("value", ["1", "2.5", "nan"])
def test_gain_ratio_at_or_above_the_nominal_gains_own_is_refused(value):
    from resadapt.config import apply_overrides
    from resadapt.errors import ConfigError
    from resadapt.robots.arm.scenarios import default_config

    with pytest.raises(ConfigError, match="min_gain_ratio"):
        apply_overrides(default_config(), {"min_gain_ratio": value})
    apply_overrides(default_config(), {"min_gain_ratio": "-inf"})  # off
