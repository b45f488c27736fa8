"""The Kalman estimator on known motions: rolling-foot odometry, the IMU's acceleration (with a
lever arm), the feet's sinking, and the residual's IMU labels."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.robots.quadruped import SPEC
from resadapt.sim.loop import run_loop


def _robot(controller="nominal", overrides=None, seed=0):
    config = apply_overrides(SPEC.default_config(),
                             {"estimator": "kalman", "estimator_window": "1",
                              **(overrides or {})})
    return SPEC.build(config, controller, seed)


def _trot(robot, steps):
    """Run ``steps`` control steps; per step the estimate, the truth and the IMU reading, and
    the true world twist after every physics step (``sub``, substeps + 1 per control step:
    the first is the state the control step saw)."""
    out = {k: [] for k in ("v_est", "v", "accel", "h_est", "h", "sub")}

    def twist(d):
        rot = d.xmat[robot.trunk_id].reshape(3, 3)
        return np.concatenate([d.qvel[:3], rot @ d.qvel[3:6]])

    for _ in range(steps):
        robot.control()
        st, d = robot.estimator.state, robot.data
        out["v_est"].append(st.v_world.copy())
        out["v"].append(d.qvel[:3].copy())
        out["accel"].append(st.accel_world.copy())
        out["h_est"].append(st.height_m)
        out["h"].append(d.qpos[2])
        sub = [twist(d)]
        for _ in range(robot.substeps):  # robot.advance() with a fixed payload, no push
            mujoco.mj_step(robot.model, d)
            sub.append(twist(d))
        out["sub"].append(sub)
        assert robot.fall_reason() is None
    return {k: np.array(v) for k, v in out.items()}


def test_rolling_feet_odometry_reads_the_true_speed():
    """Noise-free, the estimate has no bias: the feet's rolling (r w_calf, ~4 cm/s at
    0.5 m/s) is in the odometry."""
    rec = _trot(_robot(overrides={"sensor_noise": "0"}), 1000)
    err = (rec["v_est"] - rec["v"])[500:]
    assert np.all(np.abs(err.mean(axis=0)) < 0.01), err.mean(axis=0)
    assert np.sqrt(np.mean(err[:, 0] ** 2)) < 0.01


@pytest.mark.parametrize("substeps", [2, 1])
def test_imu_acceleration_is_the_trunk_origins(substeps):
    """Noise-free, the accelerometer (specific force to world, plus gravity, lever arm
    corrected) and the differenced gyro give the trunk origin's acceleration over the physics
    steps they span, to a small fraction of its spread; also with the IMU away from the origin.

    MuJoCo reads the sensors at the start of the last physics step h of a control step dt:
    the gyro's difference spans [t - dt - h, t - h], the accelerometer's reading is the last
    physics step's acceleration, and the two last ones are weighted (1 - h/dt, h/dt)."""
    for offset in ((0.0, 0.0, 0.0), (0.08, -0.04, 0.03)):
        robot = _robot(overrides={"sensor_noise": "0", "substeps": str(substeps)})
        site = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_SITE, "imu")
        robot.model.site_pos[site] = offset
        robot.model.site_sameframe[site] = 0  # compiled at the trunk's frame: now away from it
        est = robot.estimator
        robot.estimator = type(est)(robot.model, robot.data, robot.body, robot.control_period_s,
                                    robot.rng, 0.0, 1, foot_compliance=est.foot_compliance,
                                    sensor_lag=est.sensor_lag)
        np.testing.assert_array_equal(robot.estimator.imu_offset, offset)
        rec = _trot(robot, 600)
        dt, h = robot.control_period_s, robot.model.opt.timestep
        lag = h / dt
        assert robot.estimator.sensor_lag == pytest.approx(lag)
        sub = rec["sub"]  # (steps, substeps + 1, 6)
        last = (sub[:, -1, :3] - sub[:, -2, :3]) / h  # the last physics step's, per step
        # reading k (taken at the start of control step k) spans steps k-2 and k-1
        linear = (1 - lag) * last[1:-1] + lag * last[:-2]
        gyro = sub[:, -2, 3:]  # the angular rate h before each control step's end
        angular = (gyro[1:-1] - gyro[:-2]) / dt
        truth = np.hstack([linear, angular])
        measured = rec["accel"][2:]
        assert np.isnan(rec["accel"][0]).all()  # no previous reading yet
        late = slice(100, None)
        err = measured[late] - truth[late]
        spread = truth[late].std(axis=0)
        rms = np.sqrt(np.mean(err ** 2, axis=0))
        assert np.all(rms < 0.03 * spread), (offset, rms / spread)


def test_lever_arm_changes_the_reading_only_through_the_offset():
    """Moving the IMU changes the raw accelerometer reading, not the corrected acceleration:
    the two runs' corrected readings agree far better than their raw ones."""
    readings = []
    for offset in ((0.0, 0.0, 0.0), (0.1, 0.05, 0.0)):
        robot = _robot(overrides={"sensor_noise": "0"})
        site = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_SITE, "imu")
        robot.model.site_pos[site] = offset
        robot.model.site_sameframe[site] = 0  # compiled at the trunk's frame: now away from it
        robot.estimator = type(robot.estimator)(robot.model, robot.data, robot.body,
                                                robot.control_period_s, robot.rng, 0.0, 1)
        acc = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_SENSOR, "imu_acc")
        adr = robot.model.sensor_adr[acc]
        raw, corrected = [], []
        for _ in range(400):
            robot.control()
            raw.append(robot.data.sensordata[adr:adr + 3].copy())
            corrected.append(robot.estimator.state.accel_world[:3].copy())
            robot.advance()
        readings.append((np.array(raw)[50:], np.array(corrected)[50:]))
    (raw0, cor0), (raw1, cor1) = readings
    assert np.sqrt(np.mean((cor1 - cor0) ** 2)) < 0.2 * np.sqrt(np.mean((raw1 - raw0) ** 2))


@pytest.mark.parametrize("mass", ["0", "6"])
def test_height_estimate_includes_the_feet_sinking(mass):
    """Noise-free, the stance-feet height is unbiased once the feet's sinking under their
    normal force (the contact's compliance) is subtracted; without it, it reads high."""
    for compliance, low, high in (("3.05e-5", -0.0006, 0.0006), ("0", 0.0008, 0.004)):
        rec = _trot(_robot(overrides={"sensor_noise": "0", "payload.mass": mass,
                                      "estimator_foot_compliance": compliance}), 1000)
        bias = float(np.mean((rec["h_est"] - rec["h"])[300:]))
        assert low < bias < high, (compliance, bias)


@pytest.mark.parametrize("substeps", [2, 1])
def test_residual_labels_pair_the_imu_reading_with_the_inputs_it_spans(substeps):
    """IMU labels: the reading at step t is paired with the inputs of steps t-1 and t-2
    weighted (1 - lag, lag) as the reading spans them, lag = 1 / substeps (with one physics
    step per control step, step t-2's input alone), and step t-1's nominal model."""
    robot = _robot("residual", {"substeps": str(substeps), "learner.gate": "0"})  # all learned
    ctrl, split = robot.controller, robot.residual
    assert ctrl.accel_measured
    lag = 1.0 / substeps
    # every group of rows (the five rows and the roll row, each in its own units)
    assert [step.input_lag for step in split.steps] == pytest.approx([lag, lag])
    readings, u, a_bar, b_bar = [], [], [], []
    checked = 0
    for _ in range(40):
        robot.control()
        readings.append(robot.estimator.state.accel_world.copy())
        if split.learned_now:
            checked += 1
            want_u = (1 - lag) * u[-1] + lag * u[-2]
            want_label = readings[-1] - (a_bar[-1] @ want_u + b_bar[-1])
            np.testing.assert_allclose(split.label, want_label, rtol=1e-10, atol=1e-9)
            for step, rows in zip(split.steps, split.groups, strict=True):
                assert step.learned_now
                np.testing.assert_allclose(step.label, want_label[list(rows)], rtol=1e-10,
                                           atol=1e-9)
                np.testing.assert_allclose(step.covariate, want_u * step.input_scale,
                                           rtol=1e-12, atol=1e-12)
        u.append(ctrl.wrench.copy())
        a_bar.append(ctrl.a_bar.copy())
        b_bar.append(ctrl.b_bar.copy())
        robot.advance()
    assert checked > 30


def test_label_source_rules():
    base = SPEC.default_config()
    with pytest.raises(ConfigError, match="label_source"):
        apply_overrides(base, {"label_source": "imu"})  # ground truth reads no sensors
    for key, value in (("estimator_accel_noise", "0"),
                       ("estimator_odometry_noise", "-1"),
                       ("estimator_foot_compliance", "-1e-5")):
        with pytest.raises(ConfigError):
            apply_overrides(base, {key: value})
    gt = SPEC.build(base, "residual", 0)
    assert not gt.controller.accel_measured  # the exact twist is differenced, as before
    old = SPEC.build(apply_overrides(base, {"estimator": "kalman",
                                            "label_source": "difference"}), "residual", 0)
    assert not old.controller.accel_measured
    # every group of rows (the five rows and the roll row) averages its labels the same way
    assert [step.label_average for step in old.residual.steps] == [old.config.estimator_window] * 2


def test_rms_tilt_metrics():
    robot = _robot()
    res = run_loop(robot, 1.3)
    m = robot.metrics(res.series)
    late = res.series["t"] >= 1.0
    assert m["rms_roll"] == pytest.approx(np.sqrt(np.mean(res.series["roll"][late] ** 2)))
    assert m["rms_pitch"] == pytest.approx(np.sqrt(np.mean(res.series["pitch"][late] ** 2)))
    assert 0 < m["rms_roll"] < 0.1 and 0 < m["rms_pitch"] < 0.1
