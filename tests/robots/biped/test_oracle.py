"""The oracle: the CLF-QP with the plant's own model (the comparison's upper bound)."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.robots.biped import SPEC
from resadapt.robots.biped.gait import output_kernel
from resadapt.sim.loop import run_loop


def make(scenario, controller):
    config = apply_overrides(SPEC.default_config(), dict(SPEC.scenario(scenario).overrides))
    return SPEC.build(config, controller, 0)


def test_oracle_is_the_nominal_controller_on_the_nominal_plant():
    oracle, nominal = make("nominal", "oracle"), make("nominal", "nominal")
    for _ in range(300):
        oracle.control()
        nominal.control()
        np.testing.assert_array_equal(oracle.data.ctrl, nominal.data.ctrl)
        oracle.advance()
        nominal.advance()


def output_rate(robot):
    """dy of the robot's current state (the controller's outputs left untouched)."""
    g, c = robot.gait, robot.controller
    y, dy, jy, jdq = np.zeros(4), np.zeros(4), np.zeros((4, 7)), np.zeros(4)
    output_kernel(robot.data.qpos, robot.data.qvel, c.stance, c.outputs.alpha, g.theta_start,
                  g.theta_end, y, dy, jy, jdq, np.zeros((3, 4)))
    return dy


@pytest.mark.parametrize("scenario", ["mass2x", "input-half", "torso4x", "right-leg4x"])
def test_oracles_model_predicts_the_plant_where_the_nominal_one_does_not(scenario):
    """Over the first 0.15 s of stance: the oracle's a u + b matches the measured output
    acceleration of the perturbed plant; the nominal model misses it by far more."""
    robot = make(scenario, "oracle")
    c = robot.controller
    shadow = make("nominal", "nominal").controller.nominal  # the nominal model, same states
    err_oracle, err_nominal = [], []
    for _ in range(150):
        robot.control()
        q, qd, u = robot.data.qpos.copy(), robot.data.qvel.copy(), c.u.copy()
        pred = c.nominal.a @ u + c.nominal.b
        a_bar, b_bar = shadow.terms(q, qd, c.stance, c.outputs.jac_y, c.outputs.jy_dqd)
        pred_nominal = a_bar @ u + b_bar
        dy0 = output_rate(robot)
        robot.advance()
        measured = (output_rate(robot) - dy0) / robot.control_period_s
        err_oracle.append(np.abs(measured - pred).max())
        err_nominal.append(np.abs(measured - pred_nominal).max())
    assert np.median(err_oracle) < 0.2 * np.median(err_nominal)


def test_oracle_walks_mass2x_where_nominal_falls():
    assert not run_loop(make("mass2x", "oracle"), 3.0).fell
    assert run_loop(make("mass2x", "nominal"), 3.0).fell
