"""The quadruped's adaptive-control baselines: their math, and each one beating the nominal
controller in the case it is designed for (measured in closed loop, short runs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.control.adaptive import (
    L1Observer,
    RandomFourierResidual,
    composite_rigid_body,
    rigid_body_model,
    rigid_body_regressor,
)
from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.baselines import BASELINES
from resadapt.robots.quadruped.constants import GRAVITY, NOMINAL_INERTIA_BODY, NOMINAL_MASS_KG
from resadapt.sim.loop import run_loop


def _run(controller, overrides=None, duration=3.0, seed=0):
    config = apply_overrides(SPEC.default_config(), overrides or {})
    robot = SPEC.build(config, controller, seed)
    result = run_loop(robot, duration)
    return robot, result, robot.metrics(result.series)


# ------------------------------------------------------------------------------ the math
def test_rigid_body_model_solves_newton_euler_and_reduces_to_the_nominal():
    rng = np.random.default_rng(1)
    m, c = 3.0, rng.normal(size=3) * 0.1
    root = rng.normal(size=(3, 3))
    i_c = root @ root.T + 0.1 * np.eye(3)
    w = rng.normal(size=3)
    a, b = np.zeros((6, 6)), np.zeros(6)
    rigid_body_model(m, c, i_c, w, GRAVITY, a, b)
    assert np.allclose(a, a.T) and np.all(np.linalg.eigvalsh(a) > 0)
    u = rng.normal(size=6)
    pdd = a @ u + b
    h = m * c
    i_o = i_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    spec_acc = pdd[:3] - np.array([0.0, 0.0, -GRAVITY])
    alpha = pdd[3:]
    force = m * spec_acc + np.cross(alpha, h) + np.cross(w, np.cross(w, h))
    moment = np.cross(h, spec_acc) + i_o @ alpha + np.cross(w, i_o @ w)
    assert np.allclose(force, u[:3]) and np.allclose(moment, u[3:])
    # the regressor is linear in the same ten parameters
    y = np.zeros((6, 10))
    rigid_body_regressor(spec_acc, alpha, w, y)
    pi = np.r_[m, h, i_o[0, 0], i_o[1, 1], i_o[2, 2], i_o[0, 1], i_o[0, 2], i_o[1, 2]]
    assert np.allclose(y @ pi, np.r_[u])
    # c = 0, w = 0: the controller's nominal blockdiag(I/m, I^-1), b = -g z
    rigid_body_model(NOMINAL_MASS_KG, np.zeros(3), NOMINAL_INERTIA_BODY, np.zeros(3), GRAVITY,
                     a, b)
    expect = np.zeros((6, 6))
    expect[:3, :3] = np.eye(3) / NOMINAL_MASS_KG
    expect[3:, 3:] = np.linalg.inv(NOMINAL_INERTIA_BODY)
    assert np.allclose(a, expect) and np.allclose(b, [0, 0, -GRAVITY, 0, 0, 0])


def test_composite_rigid_body_matches_mujocos_subtree_mass_and_com():
    config = apply_overrides(SPEC.default_config(), {"payload.mass": "7"})
    robot = SPEC.build(config, "oracle", 0)
    m, com, inertia = composite_rigid_body(robot.model, robot.data, robot.trunk_id)
    assert m == pytest.approx(12.453 + 7.0, abs=1e-3)  # the URDF's 12.453 kg and the payload
    # MuJoCo's subtree_com divides by the compile-time subtree mass, so it is off once the
    # payload's mass changes at run time: compare with the mass-weighted body CoMs instead
    ids = np.arange(robot.trunk_id, robot.model.nbody)
    masses = robot.model.body_mass[ids]
    expect = masses @ robot.data.xipos[ids] / masses.sum() - robot.data.xpos[robot.trunk_id]
    assert np.allclose(com, expect, atol=1e-9)
    assert np.allclose(inertia, inertia.T) and np.all(np.linalg.eigvalsh(inertia) > 0)


def test_l1_observer_recovers_a_constant_disturbance_at_its_filter_bandwidth():
    """v_dot = u + sigma with the model knowing only u: sigma_f tends to sigma (within the
    piecewise-constant law's O(a_s T) sampling bias, 2 % at a_s T = 0.02), its step response
    reaches 63 % after about one filter time constant 1 / (2 pi f_c)."""
    dt, sigma, fc = 0.002, np.array([2.0, -1.0]), 5.0
    obs = L1Observer(2, dt, predictor_pole=10.0, cutoff_hz=fc)
    v = np.zeros(2)
    u = np.array([0.5, 0.1])
    history = []
    for _ in range(1000):
        history.append(obs.estimate(v).copy())
        obs.predict(u)  # the model's acceleration
        v = v + dt * (u + sigma)
    history = np.array(history)
    assert np.allclose(history[-1], sigma, rtol=0.02)
    tau_steps = 1.0 / (2 * math.pi * fc) / dt
    k63 = int(np.argmax(history[:, 0] >= 0.632 * sigma[0]))
    assert abs(k63 - tau_steps) <= 3


def test_rff_residual_fits_a_smooth_function_online():
    rng = np.random.default_rng(0)
    rff = RandomFourierResidual(2, 1, 200, bandwidth=1.0, forgetting=1.0, ridge=1e-3)
    f = lambda z: np.array([np.sin(2 * z[0]) + 0.5 * z[1] + 3.0])  # noqa: E731
    for _ in range(3000):
        z = rng.uniform(-1, 1, 2)
        rff.learn(z, f(z))
    test = rng.uniform(-1, 1, (200, 2))
    err = [abs(rff.predict(z)[0] - f(z)[0]) for z in test]
    assert np.median(err) < 0.05
    assert not rff.learn(np.array([np.nan, 0.0]), np.zeros(1)) and rff.refused == 1


# --------------------------------------------------------------------------- the contract
def test_every_baseline_is_a_declared_controller_and_a_bad_name_is_refused():
    assert set(BASELINES) <= set(SPEC.controllers)
    with pytest.raises(UnknownChoiceError,
                       match="identification, integral, l1, nominal, oracle, residual, rff"):
        SPEC.build(SPEC.default_config(), "l2", 0)


@pytest.mark.parametrize("key, value", [("l1.cutoff_hz", "0"), ("l1.cutoff_hz", "300"),
                                        ("identification.forgetting", "1.5"),
                                        ("integral.ki", "1,2,3"), ("rff.features", "0"),
                                        ("rff.bandwidth", "-1"), ("rff.seed", "-1")])
def test_bad_baseline_settings_raise_config_error(key, value):
    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        apply_overrides(SPEC.default_config(), {key: value})


def test_default_runs_are_unchanged_by_the_baselines_hooks():
    """The nominal controller's model is the nominal one at every step (no adapter)."""
    robot = SPEC.build(SPEC.default_config(), "nominal", 0)
    assert robot.baseline is None and robot.controller.adapter is None


# --------------------------------------------- each baseline in the case it is designed for
@pytest.fixture(scope="module")
def nominal_6kg():
    return _run("nominal", {"payload.mass": "6"}, duration=4.0)


@pytest.fixture(scope="module")
def nominal_12kg():
    return _run("nominal", {"payload.mass": "12"}, duration=3.0)


@pytest.mark.parametrize("controller", ["l1", "integral"])
def test_constant_6kg_payload_is_tracked_better_than_nominal(controller, nominal_6kg):
    """6 kg: the nominal controller walks but sags (height error ~3 cm); L1's adaptive term
    and the integral action remove most of the steady error."""
    _, res_nom, m_nom = nominal_6kg
    assert not res_nom.fell
    _, res, m = _run(controller, {"payload.mass": "6"}, duration=4.0)
    assert not res.fell, res.fall_reason
    assert m["mean_abs_height_error"] < 0.5 * m_nom["mean_abs_height_error"]
    assert m["mean_abs_vx_error"] < m_nom["mean_abs_vx_error"]


@pytest.mark.parametrize("controller", ["oracle", "identification", "rff", "l1"])
def test_12kg_payload_walks_where_nominal_falls(controller, nominal_12kg):
    _, res_nom, _ = nominal_12kg
    assert res_nom.fell
    robot, res, m = _run(controller, {"payload.mass": "12"}, duration=3.0)
    assert not res.fell, res.fall_reason
    assert m["mean_abs_height_error"] < 0.02
    if controller == "identification":  # the mass it found: the plant's 12.45 kg + 12 kg
        assert robot.baseline.parameters()[0] == pytest.approx(24.45, rel=0.1)
    if controller == "oracle":
        assert res.series["model_mass"][-1, 0] == pytest.approx(24.453, abs=1e-3)


def test_learning_baselines_take_the_bodys_nominal_model_and_the_kalman_window():
    """identification's prior is the body's nominal SRB; with the Kalman estimator (a moving
    average velocity) identification and rff average their model side over its window."""
    config = apply_overrides(SPEC.default_config(), {"estimator": "kalman",
                                                     "estimator_window": "40"})
    robot = SPEC.build(config, "identification", 0)
    ident = robot.baseline
    assert ident.pi[0] == pytest.approx(robot.body.nominal_mass)
    assert np.allclose(ident.parameters()[2], robot.body.nominal_inertia)
    assert ident._average is not None and ident._average.window == 40
    rff = SPEC.build(config, "rff", 0).baseline
    assert rff._average is not None and rff._average.window == 40
    assert SPEC.build(SPEC.default_config(), "rff", 0).baseline._average is None
