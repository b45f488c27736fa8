"""The Go2: its model file read through the loader, its body read from the file, its runs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from resadapt.errors import ConfigError
from resadapt.robots import get_robot
from resadapt.robots.go2.names import GO2_MODEL
from resadapt.robots.go2.robot import default_config, go2_body
from resadapt.robots.plant_file import load_spec
from resadapt.robots.quadruped.constants import JOINT_NAMES
from resadapt.robots.quadruped.kinematics import foot_jacobians, foot_positions

SPEC = get_robot("go2")


def _robot(controller="nominal", **overrides):
    from resadapt.config import apply_overrides

    return SPEC.build(apply_overrides(default_config(), overrides), controller, 0)


def test_the_file_lists_legs_and_actuators_in_different_orders():
    """Why the table matters: go2.xml's bodies (hence qpos) go FL FR RL RR, its actuators
    FR FL RR RL."""
    spec = load_spec(GO2_MODEL.path)
    hinge_order = [j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
    assert [n[:2] for n in hinge_order[::3]] == ["FL", "FR", "RL", "RR"]
    assert [a.target[:2] for a in spec.actuators][::3] == ["FR", "FL", "RR", "RL"]


def test_joints_and_motors_are_in_the_controllers_order():
    robot = _robot()
    m = robot.model
    for i, name in enumerate(JOINT_NAMES):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert m.jnt_qposadr[j] == 7 + i and m.jnt_dofadr[j] == 6 + i
        assert m.actuator_trnid[i, 0] == j  # ctrl[i] drives joint i
    np.testing.assert_array_equal(robot.torque_limits, np.tile([23.7, 23.7, 45.43], 4))


@pytest.mark.parametrize("joint", [2, 3, 7])  # FR knee, FL hip, RR thigh
def test_a_torque_on_one_joint_moves_that_joint(joint):
    """The robot's motor command for controller joint i accelerates the model's joint of that
    name, and no other joint as much (gravity off, the robot at rest in the air)."""
    from resadapt.robots.quadruped.robot import actuate

    robot = _robot()
    m, d = robot.model, robot.data
    m.opt.gravity[:] = 0.0
    d.qpos[2] = 1.0  # feet off the ground
    mujoco.mj_forward(m, d)
    tau = np.zeros(12)
    tau[joint] = 5.0
    actuate(tau, robot.torque_limits, robot.tau_cmd, robot.tau, d.ctrl)
    mujoco.mj_forward(m, d)
    named = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, JOINT_NAMES[joint])
    qacc = np.abs(d.qacc[6:])
    assert int(np.argmax(qacc)) == m.jnt_dofadr[named] - 6 == joint


def test_the_body_is_read_from_the_model_file():
    body = go2_body()
    assert body.nominal_mass == pytest.approx(15.206, abs=1e-3)  # menagerie's inertials
    np.testing.assert_allclose(body.torque_limits, [23.7, 23.7, 45.43])
    np.testing.assert_allclose(np.abs(body.hip_offsets[:, :2]), [[0.1934, 0.0465]] * 4)
    np.testing.assert_allclose(body.thigh_offsets, [-0.0955, 0.0955, -0.0955, 0.0955])
    assert body.thigh_length == pytest.approx(0.213)
    # the foot sits 2 mm behind the calf's axis: 0.2130094 m at 9.39 mrad
    assert body.calf_length == pytest.approx(np.hypot(0.213, 0.002))
    assert body.knee_angle_offset == pytest.approx(np.arctan2(0.002, 0.213))
    assert body.foot_radius == pytest.approx(0.022)
    inertia = body.nominal_inertia
    np.testing.assert_allclose(inertia, inertia.T)
    assert np.all(np.linalg.eigvalsh(inertia) > 0)
    # the composite inertia exceeds the trunk's own (0.0245, 0.0981, 0.107 principal)
    assert np.all(np.diag(inertia) > [0.0245, 0.0981, 0.107])


def test_the_controllers_kinematics_match_the_model():
    robot = _robot()
    m, d = robot.model, robot.data
    body = go2_body()
    rng = np.random.default_rng(0)
    foot_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, leg)
                  for leg in ("FR", "FL", "RR", "RL")]
    for _ in range(5):
        q = np.tile([0.0, 0.9, -1.8], 4) + rng.uniform(-0.4, 0.4, 12)
        d.qpos[:3] = 0.0
        d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        d.qpos[7:] = q
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(foot_positions(q, body), d.geom_xpos[foot_geoms], atol=1e-9)
        jp = np.zeros((3, m.nv))
        jac = foot_jacobians(q, body)
        for leg, g in enumerate(foot_geoms):
            mujoco.mj_jacGeom(m, d, jp, None, g)
            np.testing.assert_allclose(jac[leg], jp[:, 6 + 3 * leg:9 + 3 * leg], atol=1e-9)


def test_the_go2_refuses_the_a1s_plant():
    with pytest.raises(ConfigError, match="is the A1's"):
        _robot(**{"plant": "menagerie"})


def test_a_short_run_walks():
    from resadapt.experiments.run import RunRequest, execute

    out = execute(RunRequest("go2", "residual", "no-payload", {}, 2.0))
    assert not out.summary["fell"]
    assert out.summary["metrics"]["mean_forward_speed"] > 0.3
    assert out.summary["metrics"]["peak_torque_applied"] <= 45.43


def test_the_paper_figure_is_written(tmp_path):
    t = np.arange(0.0, 1.0, 0.002)
    tau = np.zeros((t.size, 12))
    tau[:, 2] = 30.0  # a knee
    run = {"t": t, "vx": 0.5 + 0 * t, "vx_cmd": 0.5 + 0 * t, "height": 0.27 + 0 * t,
           "height_cmd": 0.27 + 0 * t, "torque_cmd": tau, "payload_mass": 8.0 + 0 * t}
    path = SPEC.paper_figure({"nominal": run, "residual": run}, tmp_path / "fig.png")
    assert path.stat().st_size > 10_000
