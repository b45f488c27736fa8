"""RABBIT: kinematics and dynamics vs finite differences, CLF decrease, gait, scenarios, walking."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.control.bezier import bezier_eval, bezier_reference
from resadapt.control.clf import RESCLF
from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.learning.step import HurwitzGainCheck
from resadapt.robots.biped import SPEC
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.controller import build as build_controller
from resadapt.robots.biped.dynamics import (
    rigid_impact,
    stance_dofs,
    stance_foot_kernel,
    swap_legs,
)
from resadapt.robots.biped.gait import load_gait, output_kernel
from resadapt.robots.biped.model import PlantParameters, build_model
from resadapt.sim.loop import run_loop


def make(scenario="nominal", controller="nominal", **sets):
    config = apply_overrides(SPEC.default_config(),
                             {**SPEC.scenario(scenario).overrides, **sets})
    return SPEC.build(config, controller, 0)


def outputs(q, qd, stance=0, gait=None):
    g = gait or load_gait()
    y, dy, jy, jdq = np.zeros(4), np.zeros(4), np.zeros((4, 7)), np.zeros(4)
    s, sdot = output_kernel(q, qd, stance, g.alpha, g.theta_start, g.theta_end, y, dy, jy, jdq,
                            np.zeros((3, 4)))
    return y, dy, jy, jdq, s


def mid_stance_state(robot, steps=150):
    for _ in range(steps):
        robot.control()
        robot.advance()
    return robot.data.qpos.copy(), robot.data.qvel.copy()


# -- maths ------------------------------------------------------------------------------------
def test_bezier_matches_reference_and_derivatives():
    rng = np.random.default_rng(0)
    alpha = rng.normal(size=(4, 6))
    v, d1, d2 = np.zeros(4), np.zeros(4), np.zeros(4)
    h = 1e-5
    for s in (0.1, 0.37, 0.9):
        bezier_eval(alpha, s, v, d1, d2)
        np.testing.assert_allclose(v, bezier_reference(alpha, s), atol=1e-12)
        fd1 = (bezier_reference(alpha, s + h) - bezier_reference(alpha, s - h)) / (2 * h)
        fd2 = (bezier_reference(alpha, s + h) - 2 * v + bezier_reference(alpha, s - h)) / h**2
        np.testing.assert_allclose(d1, fd1, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(d2, fd2, rtol=1e-3, atol=1e-3)
    bezier_eval(alpha, 1.5, v, d1, d2)  # held beyond the end
    np.testing.assert_allclose(v, alpha[:, -1], atol=1e-12)
    assert not d1.any() and not d2.any()


def test_reference_gait_conversion_matches_initial_state():
    g = load_gait()
    y, *_ , s = outputs(g.q0, g.qd0)
    assert abs(s) < 1e-3
    np.testing.assert_allclose(y, 0.0, atol=2e-3)  # x0 lies on the constraint surface


@pytest.mark.parametrize("stance", [0, 1])
def test_output_jacobians_vs_finite_differences(stance):
    g = load_gait()
    rng = np.random.default_rng(stance)
    q = g.q0.copy()
    if stance == 1:  # mirror the legs so the left leg stands
        q[[3, 4, 5, 6]] = q[[5, 6, 3, 4]]
    q[2:] += 0.1 * (g.theta_end - g.theta_start)  # move into the interior of the step
    qd = rng.normal(size=7)
    y, dy, jy, jdq, s = outputs(q, qd, stance, g)
    assert 0.05 < s < 0.95
    h = 1e-6
    yp = outputs(q + h * qd, qd, stance, g)[0]
    ym = outputs(q - h * qd, qd, stance, g)[0]
    np.testing.assert_allclose(dy, (yp - ym) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(jy @ qd, dy, atol=1e-12)
    h = 1e-4
    ydd_fd = (outputs(q + h * qd, qd, stance, g)[0] - 2 * y
              + outputs(q - h * qd, qd, stance, g)[0]) / h**2
    np.testing.assert_allclose(jdq, ydd_fd, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("stance", [0, 1])
def test_stance_foot_jacobian_vs_mujoco(stance):
    model = build_model()
    data = mujoco.MjData(model)
    g = load_gait()
    rng = np.random.default_rng(3)
    data.qpos[:] = g.q0 + 0.1 * rng.normal(size=7)
    data.qvel[:] = rng.normal(size=7)
    mujoco.mj_forward(model, data)
    jac, jdq = np.zeros((2, 7)), np.zeros(2)
    r = C.FOOT_RADIUS_M
    stance_foot_kernel(data.qpos, data.qvel, stance, C.FEMUR_LENGTH_M, C.TIBIA_LENGTH_M - r, r,
                       jac, jdq)
    site = model.site("right_toe" if stance == 0 else "left_toe").id
    jp = np.zeros((3, 7))
    mujoco.mj_jacSite(model, data, jp, None, site)
    rolling = np.zeros(7)
    hip, knee = stance_dofs(stance)[:2]
    rolling[[2, hip, knee]] = r  # x row: centre minus r times the tibia angle
    np.testing.assert_allclose(jac[0], jp[0] - rolling, atol=1e-10)
    np.testing.assert_allclose(jac[1], jp[2], atol=1e-10)
    # Jdot qd: second derivative of the site position along qd
    def site_xz(q):
        d = mujoco.MjData(model)
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        return d.site_xpos[site][[0, 2]].copy()
    h = 1e-4
    q, qd = data.qpos.copy(), data.qvel.copy()
    fd = (site_xz(q + h * qd) - 2 * site_xz(q) + site_xz(q - h * qd)) / h**2
    np.testing.assert_allclose(jdq, fd, rtol=1e-4, atol=1e-4)


def test_nominal_terms_solve_the_constrained_dynamics():
    """a_bar u + b_bar equals J_y qdd + Jdot_y qd with qdd from the KKT system of MuJoCo's M, h."""
    robot = make()
    q, qd = mid_stance_state(robot)
    stance = robot.stance
    y, dy, jy, jdq, _ = outputs(q, qd, stance, robot.gait)
    nominal = robot.controller.nominal
    a, b = (x.copy() for x in nominal.terms(q, qd, stance, jy, jdq))
    M = np.zeros((7, 7))
    mujoco.mj_fullM(nominal.model, nominal.data, M)
    h = nominal.data.qfrc_bias.copy()
    B = np.zeros((7, 4))
    for k, dof in enumerate(stance_dofs(stance)):
        B[dof, k] = 1.0
    jc, jcd = nominal.jac_c, nominal.jc_dqd
    kkt = np.block([[M, -jc.T], [jc, np.zeros((2, 2))]])
    for u in (np.zeros(4), np.array([10.0, -20.0, 5.0, 3.0])):
        sol = np.linalg.solve(kkt, np.concatenate([B @ u - h, -jcd]))
        np.testing.assert_allclose(a @ u + b, jy @ sol[:7] + jdq, rtol=1e-8, atol=1e-8)


def test_nominal_terms_predict_the_simulated_plant():
    """Mid-stance on the nominal plant, one control period: measured ydd ~ a_bar u + b_bar."""
    robot = make()
    c = robot.controller
    mid_stance_state(robot)
    errs, scale = [], []
    for _ in range(50):
        robot.control()
        pred = c.nominal.a @ c.u + c.nominal.b  # this step's a_bar, b_bar and input
        dy0 = c.outputs.dy.copy()
        robot.advance()
        y, dy, *_ = outputs(robot.data.qpos, robot.data.qvel, robot.stance, robot.gait)
        errs.append(np.abs((dy - dy0) / robot.control_period_s - pred).max())
        scale.append(np.abs(pred).max())
    assert np.median(errs) < 0.05 * np.median(scale) + 0.5


@pytest.mark.parametrize("cutoff_hz", [0.0, 50.0])
def test_outputs_ydd_is_the_finite_difference_accel_of_dy(cutoff_hz):
    """The outputs' fused ydd equals FiniteDifferenceAccel fed dy (NaN on held readings, a
    fresh estimator after each restart) bit for bit."""
    from resadapt.learning import FiniteDifferenceAccel
    from resadapt.robots.biped.gait import VirtualConstraints

    g = load_gait()
    dt = C.CONTROL_PERIOD_S
    out = VirtualConstraints(g, dt=dt, accel_cutoff_hz=cutoff_hz)
    new_reference = lambda: FiniteDifferenceAccel(4, dt, cutoff_hz=cutoff_hz or None)  # noqa: E731
    reference = new_reference()
    rng = np.random.default_rng(4)
    ready = 0
    for i in range(400):
        q = g.q0 + 0.01 * rng.normal(size=7)
        qd = g.qd0 + rng.normal(size=7)
        fresh = bool(rng.random() > 0.1)
        if i % 97 == 50:
            out.restart_difference()
            reference = new_reference()
        out.update(q, qd, C.RIGHT, fresh)
        want = reference.update(out.dy if fresh else np.full(4, np.nan))
        assert out.ydd_ready == (want is not None), i
        if want is not None:
            np.testing.assert_array_equal(out.ydd, want)
            ready += 1
    assert ready > 250


# -- CLF-QP -------------------------------------------------------------------------------------
def test_resclf_lie_derivatives_and_lqr_rate():
    clf = RESCLF.design(4, eps=0.1)
    rng = np.random.default_rng(1)
    for _ in range(5):
        eta = rng.normal(size=8)
        v, lfv, lgv = clf.lie_derivatives(eta)
        P = clf.P_eps
        assert v == pytest.approx(eta @ P @ eta)
        assert lfv == pytest.approx(eta @ (clf.F.T @ P + P @ clf.F) @ eta)
        np.testing.assert_allclose(lgv, 2 * eta @ P @ clf.G)
        assert lfv + lgv @ (-clf.K_eps @ eta) <= -clf.rate * v + 1e-9


def test_resclf_rejects_bad_eps():
    with pytest.raises(ConfigError, match="eps"):
        RESCLF.design(4, eps=0.0)


def test_vdot_below_minus_cv_whenever_qp_succeeds_without_slack():
    """Under the controller's model, V_dot <= -c V + slack on every solved step (1.5 steps)."""
    robot = make()
    c = robot.controller
    checked = 0
    for _ in range(600):
        robot.control()
        if c.found:
            eta = c.outputs.eta
            vdot = c.qp.vdot(eta, c.nominal.a, c.nominal.b, c.u)
            v = c.qp.V
            slack = max(c.slack, 0.0)
            assert vdot <= -c.qp.clf.rate * v + slack + 1e-6 * (1.0 + v)
            if slack <= 1e-3 * (1.0 + v):
                checked += 1
        assert np.all(np.abs(c.u) <= robot.config.torque_limit + 1e-6)
        robot.advance()
    assert checked > 50


def test_failed_qp_falls_back_and_counts(monkeypatch):
    import resadapt.robots.biped.clf_qp as clf_qp
    from resadapt.control.qp import QPResult

    robot = make()
    monkeypatch.setattr(clf_qp.InPlaceQP, "solve", lambda self: QPResult(False, None, 0.0))
    robot.control()
    assert robot.qp_failures == 1
    assert np.all(np.isfinite(robot.data.ctrl))
    assert np.all(np.abs(robot.data.ctrl) <= robot.config.torque_limit)


# -- config, plant variants, falls ---------------------------------------------------------
def test_scenarios_and_overrides_change_the_plant():
    assert set(SPEC.scenarios) == {"nominal", "mass2x", "input-half", "torso4x", "right-leg4x"}
    assert SPEC.default_scenario == "nominal" and SPEC.default_duration_s == 20.0
    base = make().model.body_mass.copy()
    np.testing.assert_allclose(make("mass2x").model.body_mass, 2 * base)
    torso = make("torso4x").model
    assert torso.body_mass[torso.body("torso").id] == pytest.approx(4 * C.TORSO_MASS_KG)
    leg = make("right-leg4x").model
    assert leg.body_mass[leg.body("right_tibia").id] == pytest.approx(4 * C.TIBIA_MASS_KG)
    assert leg.body_mass[leg.body("left_tibia").id] == pytest.approx(C.TIBIA_MASS_KG)
    assert make("input-half").model.actuator_gear[0, 0] == pytest.approx(0.5)
    cfg = apply_overrides(SPEC.default_config(), {"mass_scale.left_femur": "3", "friction": "0.7",
                                                  "torque_limit": "inf", "clf.eps": "0.05"})
    assert cfg.mass_scale.body_scale() == (1.0, 1.0, 1.0, 3.0, 1.0)
    robot = SPEC.build(cfg, "nominal", 0)
    assert not robot.model.actuator_ctrllimited.any()
    assert robot.model.geom_friction[robot.model.geom("left_foot").id, 0] == pytest.approx(0.7)
    # the controller's model is always nominal
    np.testing.assert_allclose(make("mass2x").controller.nominal.model.body_mass, base)


@pytest.mark.parametrize("key,value", [("mass_scale", "-1"), ("clf.eps", "0"),
                                       ("torque_limit", "0"), ("impact_skip_steps", "0"),
                                       ("sample_cutoff_hz", "600"), ("speed.gain", "-1"),
                                       ("speed.max_mps", "0"), ("impact_window", "drop"),
                                       ("min_gain_ratio", "nan"), ("min_gain_ratio", "1.5")])
def test_bad_values_raise_config_error(key, value):
    with pytest.raises(ConfigError):
        apply_overrides(SPEC.default_config(), {key: value})


def test_unknown_key_and_controller_name_the_choices():
    with pytest.raises(UnknownChoiceError, match="mass_scale.torso"):
        apply_overrides(SPEC.default_config(), {"mass_scale.head": "2"})
    with pytest.raises(UnknownChoiceError, match="residual"):
        SPEC.build(SPEC.default_config(), "pid", 0)
    with pytest.raises(UnknownChoiceError, match="nominal"):
        build_controller(SPEC.default_config(), "residul")


def test_fall_detection():
    robot = make()
    q = robot.gait.q0.copy()
    q[C.IPITCH] = 1.0
    robot.reset_state(q, robot.gait.qd0)
    assert "pitch" in robot.fall_reason()
    robot = make()
    robot.data.qpos[C.IZ] = 0.3
    assert "height" in robot.fall_reason()
    robot.data.qvel[C.IX] = np.nan
    assert "non-finite" in robot.fall_reason()


def test_record_channels_have_fixed_shapes():
    robot = make()
    robot.control()
    rec = robot.record()
    for key in ("t", "V", "torso_pitch", "hip_x", "hip_z", "stance", "phase",
                "residual_weight_norm", "residual_bias_norm", "qp_found"):
        assert np.ndim(rec[key]) == 0, key
    for key in ("y", "dy", "torque"):
        assert np.shape(rec[key]) == (4,), key
    assert SPEC.camera.body in [robot.model.body(i).name for i in range(robot.model.nbody)]


# -- walking -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def nominal_walk():
    robot = make()
    return robot, run_loop(robot, 3.0)


def test_short_nominal_walk(nominal_walk):
    robot, result = nominal_walk
    assert not result.fell, result.fall_reason
    m = robot.metrics(result.series)
    assert set(m) == {"steps", "rms_output_error", "rms_torque", "peak_torque",
                      "mean_forward_speed", "model_fallback_fraction"}
    assert m["steps"] >= 6
    assert m["mean_forward_speed"] == pytest.approx(robot.gait.speed_mps, rel=0.25)
    assert robot.qp_failures == 0
    assert np.all(np.isfinite(result.series["torque"]))


def test_reference_gait_is_a_periodic_orbit(nominal_walk):
    """Impact to impact (the Poincare map): step time and pre-impact speed settle."""
    _, result = nominal_walk
    s = result.series
    impacts = np.flatnonzero(np.diff(s["stance"]) != 0) + 1
    durations = np.diff(s["t"][impacts])
    assert np.ptp(durations[-3:]) < 0.01
    assert durations[-1] == pytest.approx(load_gait().step_time_s, rel=0.1)
    vx = s["hip_vx"][impacts - 1]
    assert abs(vx[-1] - vx[-3]) < 0.02
    # impact (near) invariance: the first samples of each step stay close to the constraints
    assert np.max(np.abs(s["y"][impacts[1:] + 1])) < 0.05


def _end_of_step(gait, theta_dot=1.0):
    """The gait's state at s = 1 (right stance, foot pinned) for a phase rate ``theta_dot``."""
    v, d1, d2 = np.zeros(4), np.zeros(4), np.zeros(4)
    bezier_eval(gait.alpha, 1.0, v, d1, d2)
    q = np.zeros(7)
    q[3:] = v
    q[2] = gait.theta_end - q[3] - 0.5 * q[4]
    qd = np.zeros(7)
    qd[3:] = d1 * theta_dot / (gait.theta_end - gait.theta_start)
    qd[2] = theta_dot - qd[3] - 0.5 * qd[4]
    jac = np.zeros((2, 7))
    stance_foot_kernel(q, qd, C.RIGHT, C.FEMUR_LENGTH_M, C.TIBIA_LENGTH_M - C.FOOT_RADIUS_M,
                       C.FOOT_RADIUS_M, jac, np.zeros(2))
    qd[:2] = -jac[:, 2:] @ qd[2:]  # the stance foot does not move
    return q, qd


def test_rigid_impact_maps_the_gaits_end_onto_its_start():
    """The HZD impact map on our model: the reference gait's end-of-step state (both feet on
    the ground), through a rigid plastic touchdown of the left foot and the leg relabelling,
    lands on the gait's own post-impact state x0, dx0 (FROST's, optimised on its model)."""
    gait = load_gait()
    model = build_model(PlantParameters(), contact=False)
    data = mujoco.MjData(model)
    q, qd_minus = _end_of_step(gait)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    toes = [data.site_xpos[model.site(n).id][2] for n in ("right_toe", "left_toe")]
    assert abs(toes[0] - toes[1]) < 1e-4  # s = 1 is a touchdown configuration
    qd_plus, impulse = rigid_impact(model, data, q, qd_minus, C.LEFT)
    jac = np.zeros((2, 7))
    stance_foot_kernel(q, qd_plus, C.LEFT, C.FEMUR_LENGTH_M, C.TIBIA_LENGTH_M - C.FOOT_RADIUS_M,
                       C.FOOT_RADIUS_M, jac, np.zeros(2))
    np.testing.assert_allclose(jac @ qd_plus, 0.0, atol=1e-12)  # new stance foot stops
    assert impulse[1] > 0  # the ground pushes up
    q_rel, qd_rel = swap_legs(q), swap_legs(qd_plus)
    np.testing.assert_allclose(q_rel[2:], gait.q0[2:], atol=0.01)
    scale = float(qd_rel @ gait.qd0 / (qd_rel @ qd_rel))  # theta_dot before impact
    assert 1.0 < scale < 2.0
    err = np.linalg.norm(scale * qd_rel - gait.qd0) / np.linalg.norm(gait.qd0)
    assert err < 0.04, err  # measured 0.024
    # and the post-impact state is (near) the zero-dynamics manifold: impact invariance
    y, dy, *_ = outputs(q_rel, scale * qd_rel, gait=gait)
    assert np.abs(y).max() < 0.01 and np.abs(dy).max() < 0.3


def test_rigid_impact_depends_on_mass_ratios_only():
    """Doubling every mass and inertia leaves the post-impact velocity unchanged and doubles
    the impulse; a 4x torso changes the velocity (the map sees the real inertia)."""
    gait = load_gait()
    q, qd_minus = _end_of_step(gait)

    def impact(**scale):
        body_scale = tuple(scale.get(name, 1.0) for name in C.BODIES)
        model = build_model(PlantParameters(body_scale=body_scale), contact=False)
        return rigid_impact(model, mujoco.MjData(model), q, qd_minus, C.LEFT)

    base, f_base = impact()
    doubled, f_doubled = impact(**dict.fromkeys(C.BODIES, 2.0))
    np.testing.assert_allclose(doubled, base, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(f_doubled, 2.0 * f_base, rtol=1e-9)
    heavy_torso, _ = impact(torso=4.0)
    assert np.abs(heavy_torso - base).max() > 0.05
    np.testing.assert_array_equal(swap_legs(np.arange(7)), [0, 1, 2, 5, 6, 3, 4])


def test_fall_is_reported_and_stops_the_loop():
    robot = make("mass2x")
    result = run_loop(robot, 3.0)
    assert result.fell and result.survived_s < 3.0
    assert result.fall_reason


def test_residual_walks_mass2x_and_learns_the_applied_torque():
    """The CI version of the paper's Fig. 3 (the nominal controller falls at ~1.1 s, above).

    5 s of mass2x: no fall, windows restored at touchdowns, tracking after the first second
    within 3x the nominal controller's on the nominal plant, and every learned sample's input
    is the torque the plant applied in that period (motor order mapped to stance order).
    """
    robot = make("mass2x", "residual")
    step = robot.residual
    learned, applied = [], []
    update = step.update

    def spy(ydd, a_bar, b_bar, fresh=True, usable=True):
        u = step.u_held.copy()
        out = update(ydd, a_bar, b_bar, fresh, usable)
        if step.learned_now:
            learned.append(u)
            applied.append(robot.data.ctrl[list(np.array(stance_dofs(robot.stance)) - 3)].copy())
        return out

    step.update = spy
    result = run_loop(robot, 5.0)
    assert not result.fell, result.fall_reason
    s = result.series
    assert robot.metrics(s)["steps"] >= 11 and robot.controller.windows.restores >= 8
    assert len(learned) == step.learned > 3000
    late = s["t"] > 1.0
    assert np.sqrt(np.mean(s["y"][late] ** 2)) < 3 * 0.0025
    assert np.all(np.abs(s["torque"]) <= robot.config.torque_limit + 1e-6)
    # update() runs in control() before the new torque is written, so ctrl still holds the
    # torque applied over the period the sample describes
    np.testing.assert_allclose(np.array(learned), np.array(applied), atol=1e-9)


def relative_gain_floor(a_bar, a):
    """Reference: the smallest real part of the eigenvalues of a_bar^-1 a."""
    return float(np.linalg.eigvals(np.linalg.solve(a_bar, a)).real.min())


def gain_passes(a_bar, a, ratio) -> bool:
    """RABBIT's gain check as the controller builds it."""
    return HurwitzGainCheck(ratio)(a_bar, a)


def test_gain_passes_on_known_gains():
    rng = np.random.default_rng(5)
    a_bar = rng.normal(size=(4, 4)) + 5 * np.eye(4)
    assert gain_passes(a_bar, a_bar, 0.99) and not gain_passes(a_bar, a_bar, 1.01)
    assert gain_passes(a_bar, 0.5 * a_bar, 0.1)  # mass2x: G = I / 2
    heavier = a_bar @ np.diag([1.0, 0.25, 1.0, 1.0])  # one input 4x weaker
    assert gain_passes(a_bar, heavier, 0.2) and not gain_passes(a_bar, heavier, 0.3)
    flipped = a_bar @ np.diag([1.0, -0.5, 1.0, 1.0])  # one input acting backwards
    assert not gain_passes(a_bar, flipped, 0.1) and gain_passes(a_bar, flipped, -0.6)
    g = np.eye(4)
    g[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]  # eigenvalues +-i: no positive effect at all
    assert not gain_passes(a_bar, a_bar @ g, 0.1) and gain_passes(a_bar, a_bar @ g, -0.1)
    assert not gain_passes(np.zeros((4, 4)), a_bar, 0.1)  # singular nominal gain


def test_gain_passes_agrees_with_the_eigenvalues():
    """The Routh-Hurwitz test used in the loop == min Re eig(a_bar^-1 a) > ratio."""
    rng = np.random.default_rng(6)
    checked = 0
    for _ in range(3000):
        a_bar = rng.normal(size=(4, 4)) + rng.uniform(0, 4) * np.eye(4)
        g = rng.normal(size=(4, 4)) * rng.uniform(0.1, 1) + rng.uniform(0, 2) * np.eye(4)
        a, ratio = a_bar @ g, rng.uniform(-0.5, 1.0)
        floor = relative_gain_floor(a_bar, a)
        if abs(floor - ratio) < 1e-6:
            continue
        assert gain_passes(a_bar, a, ratio) == (floor > ratio), (floor, ratio)
        checked += 1
    assert checked > 2900
    a_bar = np.eye(4)
    assert not gain_passes(a_bar, np.full((4, 4), np.nan), 0.1)
    assert gain_passes(a_bar, -a_bar, -np.inf)  # -inf: the check is off


class ReversingLearner:
    """A learner whose weight the test sets (read through ``parameter_views``), learning
    nothing."""

    n_inputs = n_outputs = 4
    ready = True
    n_samples = 100

    def __init__(self, bias):
        self.weight_view = np.zeros((4, 4))
        self.bias_view = np.array(bias, dtype=float)

    def parameter_views(self):
        return self.weight_view, self.bias_view

    def learn_one(self, u, label):
        return True

    def reset(self):
        pass


def test_gain_check_falls_back_to_the_nominal_gain_with_the_residual_offset():
    """A learned weight that reverses an input: that step uses a_bar, with the offset the
    corrected model predicts at the last input, and is counted. (Innovation test off: the
    reversed weight's prediction would be refused as a burst before the gain check sees it.)"""
    robot = make("mass2x", "residual", **{"learner.gate": "0"})
    c = robot.controller
    for _ in range(150):
        robot.control()
        robot.advance()
    assert robot.residual.ready and robot.model_fallbacks == 0
    seen = {}
    solve = c.qp.solve

    def spy(eta, a, b):
        seen["a"], seen["b"] = a.copy(), b.copy()
        return solve(eta, a, b)

    c.qp.solve = spy
    terms = c.model_terms  # the step's nominal (a_bar, b_bar), fused or not
    reverser = ReversingLearner(robot.residual.bias)
    robot.residual.set_learner(reverser)

    def nominal_spy(*args):
        a_bar, b_bar = terms(*args)
        seen["a_bar"], seen["b_bar"] = a_bar.copy(), b_bar.copy()  # terms() reuses buffers
        reverser.weight_view[:] = -2.0 * a_bar  # corrected gain -a_bar
        return a_bar, b_bar

    c.model_terms = nominal_spy
    bias = reverser.bias_view.copy()
    u_prev = c.qp.u_prev.copy()
    robot.control()
    assert robot.model_fallbacks == 1 and robot.record()["model_fallback"] == 1.0
    a_bar, b_bar = seen["a_bar"], seen["b_bar"]
    np.testing.assert_array_equal(seen["a"], a_bar)
    np.testing.assert_allclose(seen["b"], b_bar - 2.0 * a_bar @ u_prev + bias, rtol=1e-12,
                               atol=1e-9)


def test_long_window_acts_after_100_samples_not_after_k():
    """k = 1000 on mass2x without the warm start: the paper's warm-up capped at 100 samples
    keeps the robot up past the baseline's fall at ~1.1 s; waiting for the full window
    (min_samples = k) falls with it. With the default warm start the fit acts from 10 samples
    (the issue's trust work changed this default)."""
    paper = {"learner.window": "1000", "learner.warm_start": "0"}
    waits = run_loop(make("mass2x", "residual", **paper, **{"learner.min_samples": "1000"}),
                     2.5)
    assert waits.fell and waits.survived_s < 1.3
    for sets, first in ((paper, (0.08, 0.2)), ({"learner.window": "1000"}, (0.005, 0.03))):
        result = run_loop(make("mass2x", "residual", **sets), 2.5)
        assert not result.fell, result.fall_reason
        active = result.series["residual_bias_norm"] > 0
        assert first[0] < result.series["t"][np.argmax(active)] < first[1]


def test_touchdown_reorders_the_last_input_for_the_smoothing_term():
    """The QP compares u with the last input motor by motor: at a touchdown the halves swap."""
    robot = make()
    qp = robot.controller.qp
    seen = []
    solve = qp.solve

    def spy(eta, a, b):
        seen.append((robot.n_impacts, qp.u_prev.copy()))
        return solve(eta, a, b)

    qp.solve = spy
    last_motor_torque = None
    while robot.n_impacts == 0:
        last_motor_torque = robot.data.ctrl.copy()  # right hip, right knee, left hip, left knee
        robot.control()
        robot.advance()
    u_prev = next(u for n, u in seen if n == 1)  # the solve of the touchdown step
    assert robot.stance == C.LEFT
    # new stance order [left hip, left knee, right hip, right knee] of the motors' last torque
    np.testing.assert_allclose(u_prev, last_motor_torque[[2, 3, 0, 1]])


def test_plot_comparison_writes_a_file(nominal_walk, tmp_path):
    from resadapt.robots.biped.plots import plot_comparison

    _, result = nominal_walk
    out = plot_comparison({"nominal": result.series}, tmp_path / "cmp.png")
    assert out.exists() and out.stat().st_size > 1000
