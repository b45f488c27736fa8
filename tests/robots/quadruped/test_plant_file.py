"""The plant loader on MuJoCo Menagerie's A1 and Go2: names, order, actuators, meshes, payload,
and the errors a bad file gives."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.robots.plant_file import load_file_plant, load_spec
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped import constants as c
from resadapt.robots.quadruped.plant import A1_NAMES, menagerie_file
from resadapt.sim.loop import run_loop

A1 = menagerie_file()
GO2 = menagerie_file("unitree_go2", "go2.xml")


def _load(path=A1, names=A1_NAMES, torque_cap=c.TORQUE_LIMIT_NM, **kw):
    return load_file_plant(path, names, friction=kw.pop("friction", 0.8), torque_cap=torque_cap,
                           timestep=0.001, **kw)


def _file_joint_names(path):
    """The file's own qpos order of the hinge joints (the unedited model)."""
    spec = load_spec(path)
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    for texture in list(spec.textures):
        spec.delete(texture)
    for key in list(spec.keys):
        spec.delete(key)
    model = spec.compile()
    joints = [model.joint(i).name for i in range(1, model.njnt)]
    actuated = [model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)]
    return joints, actuated, model


@pytest.mark.parametrize("path", [A1, GO2], ids=["a1", "go2"])
def test_joints_and_motors_follow_the_table_order(path):
    plant = _load(path)
    m = plant.model
    qpos_order = [m.joint(i).name for i in range(1, m.njnt)]
    assert qpos_order == list(c.JOINT_NAMES)
    assert list(m.jnt_qposadr[plant.joint_ids]) == list(range(7, 19))
    assert list(m.jnt_dofadr[plant.joint_ids]) == list(range(6, 18))
    assert [m.joint(m.actuator_trnid[i, 0]).name for i in range(m.nu)] == list(c.JOINT_NAMES)
    assert [m.geom(g).name for g in plant.foot_geoms] == (
        ["FR_foot", "FL_foot", "RR_foot", "RL_foot"] if path == A1 else ["FR", "FL", "RR", "RL"])
    for leg, g in enumerate(plant.foot_geoms):  # each foot on its own leg's calf
        assert m.body(m.geom_bodyid[g]).name == f"{c.LEG_NAMES[leg]}_calf"


def test_go2_file_orders_differ_and_the_loader_maps_them():
    """Menagerie's Go2: joints FL FR RL RR, actuators FR FL RR RL; the loaded plant has both in
    the table's FR FL RR RL, with each joint keeping its own damping, range and child bodies."""
    joints, actuated, raw = _file_joint_names(GO2)
    assert [j[:2] for j in joints[::3]] == ["FL", "FR", "RL", "RR"]
    assert [j[:2] for j in actuated[::3]] == ["FR", "FL", "RR", "RL"]
    plant = _load(GO2)
    m = plant.model
    for name in c.JOINT_NAMES:
        a, b = m.joint(name), raw.joint(name)
        np.testing.assert_array_equal(a.range, b.range)
        assert (a.damping, a.armature, a.frictionloss) == (b.damping, b.armature, b.frictionloss)
        np.testing.assert_array_equal(m.body(m.jnt_bodyid[a.id]).pos,
                                      raw.body(raw.jnt_bodyid[b.id]).pos)
    assert m.body_mass[:-1].sum() == pytest.approx(raw.body_mass.sum() - 0.0, abs=1e-9)
    # the same joint angles put the feet where the unedited model puts them
    q = np.tile([0.1, 0.8, -1.6], 4) + np.arange(12) * 0.01
    d, draw = mujoco.MjData(m), mujoco.MjData(raw)
    d.qpos[3], draw.qpos[3] = 1.0, 1.0
    for name, value in zip(c.JOINT_NAMES, q, strict=True):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
        draw.qpos[raw.jnt_qposadr[raw.joint(name).id]] = value
    mujoco.mj_forward(m, d)
    mujoco.mj_forward(raw, draw)
    for leg in c.LEG_NAMES:
        np.testing.assert_allclose(d.geom(leg).xpos, draw.geom(leg).xpos, atol=1e-12)


@pytest.mark.parametrize("path,limits", [(A1, (33.5, 33.5, 33.5)), (GO2, (23.7, 23.7, 45.43))],
                         ids=["a1", "go2"])
def test_servos_become_torque_motors_at_the_files_force_limits(path, limits):
    plant = _load(path, torque_cap=math.inf)
    m = plant.model
    np.testing.assert_array_equal(plant.file_torque_limits, np.tile(limits, 4))
    assert (m.actuator_gaintype == mujoco.mjtGain.mjGAIN_FIXED).all()
    assert (m.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE).all()  # no position servo
    np.testing.assert_array_equal(m.actuator_gainprm[:, 0], 1.0)
    np.testing.assert_array_equal(m.actuator_biasprm, 0.0)
    np.testing.assert_array_equal(m.actuator_gear[:, 0], 1.0)
    assert not m.actuator_ctrllimited.any()  # torque_limit=inf: unlimited motors
    capped = _load(path, torque_cap=30.0)
    np.testing.assert_array_equal(capped.torque_limits, np.minimum(np.tile(limits, 4), 30.0))
    own = _load(path, torque_cap=100.0)  # a cap above the file's: the file's own limits
    np.testing.assert_array_equal(own.model.actuator_ctrlrange[:, 1], np.tile(limits, 4))
    np.testing.assert_array_equal(own.model.actuator_ctrlrange[:, 0], -np.tile(limits, 4))


def test_motor_applies_the_commanded_torque_on_its_own_joint():
    plant = _load(GO2)
    m, d = plant.model, plant.data
    d.qpos[2], d.qpos[3] = 1.0, 1.0
    mujoco.mj_forward(m, d)
    d.ctrl[:] = 0.0
    d.ctrl[4] = 7.0  # FL thigh in the table's order
    d.ctrl[2] = 99.0  # FR knee, beyond the 33.5 N m cap
    mujoco.mj_forward(m, d)
    force = d.qfrc_actuator[6:]
    assert force[4] == pytest.approx(7.0)
    assert force[2] == pytest.approx(33.5)
    assert np.count_nonzero(force) == 2


def test_absent_meshes_are_dropped_and_present_ones_kept(tmp_path):
    plant = _load(A1)
    assert plant.dropped_meshes == ("calf", "hip", "thigh", "thigh_mirror", "trunk")
    assert plant.dropped_mesh_geoms == 13
    assert plant.model.nmesh == 0
    assert not (plant.model.geom_type == mujoco.mjtGeom.mjGEOM_MESH).any()
    # without its visual meshes the robot is drawn as its collision shapes (groups 0-2)
    assert plant.model.geom_group.max() <= 2
    raw = load_spec(A1)
    assert max(g.group for g in raw.geoms if g.type != mujoco.mjtGeom.mjGEOM_MESH) == 3
    # a checkout with the meshes: a copy of the folder plus a small mesh for one of them
    folder = tmp_path / "unitree_a1"
    shutil.copytree(A1.rsplit("/", 1)[0], folder)
    (folder / "assets").mkdir()
    (folder / "assets" / "calf.obj").write_text(
        "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0 0 -0.2\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    kept = _load(str(folder / "a1.xml"))
    assert kept.dropped_meshes == ("hip", "thigh", "thigh_mirror", "trunk")
    assert kept.model.nmesh == 1
    assert (kept.model.geom_type == mujoco.mjtGeom.mjGEOM_MESH).sum() == 4  # one per calf
    # the visual mesh changes nothing of the dynamics: the bodies keep their own inertials
    np.testing.assert_array_equal(kept.model.body_mass, plant.model.body_mass)
    np.testing.assert_array_equal(kept.model.body_inertia, plant.model.body_inertia)


def test_go2_with_its_meshes_keeps_them_through_the_leg_reordering(tmp_path):
    """A full checkout of the Go2 (every mesh present; small stand-ins here): the legs are
    moved into the table's order and every visual mesh geom keeps its mesh and material."""
    folder = tmp_path / "unitree_go2"
    shutil.copytree(GO2.rsplit("/", 1)[0], folder)
    (folder / "assets").mkdir()
    for mesh in load_spec(GO2).meshes:
        (folder / "assets" / mesh.file).write_text(
            "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0 0 0.02\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    plant = _load(str(folder / "go2.xml"))
    m = plant.model
    assert plant.dropped_meshes == () and plant.dropped_mesh_geoms == 0
    assert m.nmesh == 16 and (m.geom_type == mujoco.mjtGeom.mjGEOM_MESH).sum() == 33
    assert [m.joint(i).name for i in range(1, m.njnt)] == list(c.JOINT_NAMES)
    raw = load_spec(str(folder / "go2.xml"))
    names = sorted(x.name or x.file.removesuffix(".obj") for x in raw.meshes)
    assert sorted(m.mesh(i).name for i in range(m.nmesh)) == names  # no duplicates left over
    assert m.nmat == len(raw.materials) + 1  # and the floor's grid
    assert (m.geom_matid[m.geom_type == mujoco.mjtGeom.mjGEOM_MESH] >= 0).all()
    assert m.geom_group.max() == 3  # the meshes are drawn: collision shapes stay hidden


def test_what_the_project_reads_is_added():
    plant = _load(GO2)
    m = plant.model
    assert m.body(plant.trunk_id).name == "trunk"  # the Go2's "base", renamed for the robot
    assert m.sensor("imu_acc").type == mujoco.mjtSensor.mjSENS_ACCELEROMETER
    assert m.sensor("imu_gyro").type == mujoco.mjtSensor.mjSENS_GYRO
    assert m.site(m.sensor("imu_acc").objid[0]).name == "imu"  # the Go2's own IMU site
    np.testing.assert_allclose(m.site("imu").pos, [-0.02557, 0, 0.04232])
    assert m.body("payload").parentid[0] == plant.trunk_id
    assert m.geom("floor").type == mujoco.mjtGeom.mjGEOM_PLANE
    assert m.opt.timestep == 0.001
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC  # the file's options are kept
    assert list(plant.trunk_geoms) == list(np.flatnonzero(m.geom_bodyid == plant.trunk_id))
    slippery = _load(GO2, friction=0.3)
    assert slippery.model.geom_friction[slippery.foot_geoms, 0].tolist() == [0.3] * 4
    assert slippery.model.geom("floor").friction[0] == 0.3


@pytest.mark.parametrize("offset", ["0,0,0.09", "0.05,-0.02,0.04"])
def test_payload_sits_where_the_builtin_plant_puts_it(offset):
    """Same trunk pose, same payload.offset: the payload's centre of mass and inertia are the
    built-in plant's (in the trunk frame)."""
    robots = []
    for plant in ("builtin", "menagerie"):
        config = apply_overrides(SPEC.default_config(), {"plant": plant, "payload.mass": "7",
                                                         "payload.offset": offset})
        robots.append(SPEC.build(config, "nominal", 0))
    (a, b) = robots
    for r in robots:
        mujoco.mj_forward(r.model, r.data)
    pa, pb = a.model.body("payload").id, b.model.body("payload").id
    rel = [r.data.xipos[p] - r.data.xpos[r.trunk_id] for r, p in ((a, pa), (b, pb))]
    np.testing.assert_allclose(rel[1], rel[0], atol=1e-12)
    np.testing.assert_allclose(rel[0], [float(v) for v in offset.split(",")], atol=1e-12)
    np.testing.assert_allclose(b.model.body_inertia[pb], a.model.body_inertia[pa], rtol=1e-12)
    assert b.model.body_mass[pb] == a.model.body_mass[pa] == 7.0


def test_payload_mass_changes_at_run_time_on_the_file_plant():
    config = apply_overrides(SPEC.default_config(),
                             {"plant": "menagerie", "payload.rate": "5"})
    robot = SPEC.build(config, "nominal", 0)
    total0 = robot.model.body_mass.sum()
    run_loop(robot, 0.2)
    pid = robot.model.body("payload").id
    assert robot.model.body_mass[pid] == pytest.approx(5.0 * (0.2 - 0.002), abs=1e-6)
    assert robot.model.body_mass.sum() == pytest.approx(total0 + 0.99, abs=1e-5)
    # the simulator feels it: at rest, gravity on the free joint is the whole weight
    d = mujoco.MjData(robot.model)
    d.qpos[:] = robot.data.qpos
    mujoco.mj_forward(robot.model, d)
    g = -robot.model.opt.gravity[2]
    assert d.qfrc_bias[2] == pytest.approx(robot.model.body_mass.sum() * g, rel=1e-12)


@pytest.mark.parametrize("overrides", [
    {"plant": "menagerie"},
    {"plant": "menagerie", "estimator": "kalman", "faults.dropout_rate": "0.05",
     "faults.sensor_nan_rate": "0.01"},
], ids=["ground-truth", "kalman-faults"])
def test_short_trot_on_the_menagerie_a1(overrides):
    config = apply_overrides(SPEC.default_config(), overrides)
    robot = SPEC.build(config, "residual", 0)
    res = run_loop(robot, 1.0)
    assert not res.fell, res.fall_reason
    assert robot.plant_file == A1
    if "faults.dropout_rate" in overrides:
        assert robot.sensor_faults > 0
    assert np.isfinite(res.series["torque"]).all()
    assert np.abs(res.series["torque"]).max() <= 33.5


def _bad_file(tmp_path, text):
    path = tmp_path / "robot.xml"
    path.write_text(text)
    return str(path)


def test_bad_files_raise_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        _load(str(tmp_path / "nope.xml"))
    with pytest.raises(ConfigError, match="cannot read plant file"):
        _load(_bad_file(tmp_path, "<mujoco><worldbody><body></mujoco>"))
    renamed = open(A1).read().replace("RL_calf_joint", "RL_knee")
    with pytest.raises(ConfigError, match="no joint 'RL_calf_joint'"):
        _load(_bad_file(tmp_path, renamed))
    nofoot = open(A1).read().replace('<body name="FL_calf"', '<body name="FL_shin"')
    with pytest.raises(ConfigError, match="no foot geom or body 'FL_calf'"):
        _load(_bad_file(tmp_path, nofoot))


def _copy(source, target):
    shutil.copyfile(source, target)
    return str(target)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "resadapt", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


@pytest.mark.parametrize("make,fragment", [
    (lambda tmp: str(tmp / "missing.xml"), "no such file"),
    (lambda tmp: _bad_file(tmp, "<mujoco><worldbody>"), "cannot read plant file"),
    (lambda tmp: _bad_file(tmp, open(A1).read().replace("FR_hip_joint", "FR_abad")),
     "has no joint 'FR_hip_joint'"),
    (lambda tmp: _copy(A1, tmp / "a1"), "is not a model file MuJoCo reads"),
], ids=["missing", "not-mjcf", "missing-joint", "no-ending"])
def test_cli_bad_plant_file_exits_2_with_one_line(tmp_path, make, fragment):
    proc = _cli("run", "quadruped", "--set", f"plant.file={make(tmp_path)}", "--duration",
                "0.1", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and fragment in lines[0], proc.stderr
    assert not (tmp_path / "runs").exists()


def test_plant_settings_are_validated():
    cfg = apply_overrides(SPEC.default_config(), {"plant": "menagerie"})
    assert (cfg.plant.name, cfg.plant.file) == ("menagerie", "")
    cfg = apply_overrides(SPEC.default_config(), {"plant.file": A1})
    assert (cfg.plant.name, cfg.plant.file) == ("builtin", A1)
    with pytest.raises(ConfigError, match="valid: builtin, menagerie"):
        apply_overrides(SPEC.default_config(), {"plant": "go1"})
    with pytest.raises(ConfigError, match="give one"):
        apply_overrides(SPEC.default_config(), {"plant.name": "menagerie", "plant.file": A1})


def test_default_plant_is_the_builtin_a1():
    robot = SPEC.build(SPEC.default_config(), "nominal", 0)
    assert robot.plant_file is None
    assert robot.model.body_mass.sum() == pytest.approx(c.PLANT_MASS_KG, abs=1e-9)
    assert robot.model.geom(int(np.flatnonzero(robot.is_trunk_geom)[0])).name == "trunk"
    assert robot.is_trunk_geom.sum() == 1
    np.testing.assert_array_equal(robot.torque_limits, np.full(12, c.TORQUE_LIMIT_NM))
