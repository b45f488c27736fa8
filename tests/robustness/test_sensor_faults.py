"""Sensor NaN/inf and dropouts: held, counted, never a crash, the learner never corrupted."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots.quadruped import SPEC as QUADRUPED
from resadapt.sim.faults import FaultConfig, SensorGuard

from .helpers import assert_learner_consistent


class FakeData:
    def __init__(self):
        self.time = 0.0
        self.qpos = np.arange(4.0)
        self.qvel = np.arange(3.0) + 10


def test_guard_holds_the_last_good_reading_and_counts():
    data = FakeData()
    guard = SensorGuard(data, ("qpos", "qvel"))
    assert guard.read(data) and guard.n_faults == 0
    good = guard.snapshot.qpos.copy()
    data.qpos[1] = np.nan
    assert not guard.read(data)
    np.testing.assert_array_equal(guard.snapshot.qpos, good)
    data.qpos[1] = 1.0
    data.qvel[2] = -np.inf
    assert not guard.read(data) and guard.n_faults == 2 and guard.n_nonfinite == 2
    data.qvel[2] = 5.0
    data.qpos[:] = 1e200  # huge but finite: a real reading
    assert guard.read(data) and guard.snapshot.qvel[2] == 5.0


def test_injected_faults_follow_their_own_seeded_stream():
    data = FakeData()
    faults = FaultConfig(sensor_nan_rate=0.1, dropout_rate=0.1)
    runs = []
    for seed in (3, 3, 4):
        guard = SensorGuard(data, ("qpos", "qvel"), faults, seed)
        runs.append([guard.read(data) for _ in range(500)])
    assert runs[0] == runs[1] and runs[0] != runs[2]
    n_bad = 500 - sum(runs[0])
    assert 60 < n_bad < 140  # about 19 % of the steps
    assert np.isfinite(guard.snapshot.qpos).all() and np.isfinite(guard.snapshot.qvel).all()


@pytest.mark.parametrize("key", ["faults.sensor_nan_rate", "faults.dropout_rate"])
@pytest.mark.parametrize("value", ["-0.1", "1.5", "nan"])
def test_bad_rates_are_config_errors(key, value):
    with pytest.raises(ConfigError):
        apply_overrides(QUADRUPED.default_config(), {key: value})


FAULTS = {"faults.sensor_nan_rate": "0.02", "faults.dropout_rate": "0.02"}


@pytest.mark.parametrize("estimator", ["ground_truth", "kalman"])
def test_quadruped_walks_through_faults_with_a_clean_learner(estimator):
    overrides = {**FAULTS, "estimator": estimator}
    if estimator == "kalman":
        overrides["learn"] = "linear"
    out = execute(RunRequest("quadruped", "residual", "no-payload", overrides, 2.5, seed=1))
    s = out.summary
    assert not s["fell"], s["fall_reason"]
    assert s["metrics"]["mean_forward_speed"] > 0.35
    # ~4 % of 1250 steps held; each held step skips the two samples that span it
    assert 20 < s["sensor_faults"] < 100
    assert s["sensor_faults"] <= s["rejected_samples"] <= 2 * s["sensor_faults"]
    assert s["qp_failures"] == 0
    # every learner of the residual: with learn=full the five rows' and the roll row's own
    residual = out.robot.residual
    learners = ([step.learner for step in residual.steps] if estimator == "ground_truth"
                else [residual.learner])
    assert len(learners) == (2 if estimator == "ground_truth" else 1)
    ridge = out.config.learner.ridge
    for learner in learners:
        assert learner.ready and learner.n_rejected == 0  # nothing non-finite reached it
        assert_learner_consistent(learner, ridge)
    for key in ("torque", "foot_force", "vx_est", "height_est"):
        assert np.isfinite(out.series[key]).all(), key


def test_quadruped_without_faults_builds_no_guard():
    config = QUADRUPED.default_config()
    robot = QUADRUPED.build(config, "residual", 0)
    assert robot.sensors is None and robot.estimator.data is robot.data
    assert robot.sensor_faults == 0


def test_arm_tracks_through_faults_with_a_clean_learner():
    clean = execute(RunRequest("arm", "residual", "payload", {}, 2.0)).summary
    out = execute(RunRequest("arm", "residual", "payload",
                             {"faults.sensor_nan_rate": "0.05", "faults.dropout_rate": "0.05"},
                             2.0))
    s = out.summary
    assert not s["fell"] and s["sensor_faults"] > 100
    assert s["sensor_faults"] <= s["rejected_samples"] <= 2 * s["sensor_faults"]
    # the residual still does its job: within 2x of the fault-free tracking error
    assert s["metrics"]["rms_tracking_error"] < 2 * clean["metrics"]["rms_tracking_error"]
    assert_learner_consistent(out.robot.residual.learner, out.config.learner.ridge)
