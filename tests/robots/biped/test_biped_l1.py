"""RABBIT's l1 baseline: L1 adaptive control on the CLF-QP walks where the nominal one falls."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.robots.biped import SPEC
from resadapt.sim.loop import run_loop


def _run(controller, scenario, duration=2.5, overrides=None):
    config = apply_overrides(SPEC.default_config(),
                             {**SPEC.scenario(scenario).overrides, **(overrides or {})})
    robot = SPEC.build(config, controller, 0)
    return robot, run_loop(robot, duration)


def test_l1_walks_mass2x_where_the_nominal_clf_qp_falls():
    _, nominal = _run("nominal", "mass2x")
    assert nominal.fell  # at 1.08 s (docs/biped.md)
    robot, res = _run("l1", "mass2x")
    assert not res.fell, res.fall_reason
    assert robot.n_impacts >= 5
    # the adaptive term is in use: |sigma_f| recorded in the bias channel
    assert np.max(res.series["residual_bias_norm"]) > 1.0
    assert robot.controller.qp_failures == 0


def test_l1_touchdown_reorders_the_adaptive_term_for_the_new_stance():
    robot, _ = _run("l1", "nominal", duration=0.05)
    adaptive = robot.controller.adaptive
    adaptive.observer.sigma_f[:] = (1.0, 2.0, 3.0, 4.0)
    robot.controller.touchdown(0.05, 0.0)
    assert np.array_equal(adaptive.observer.sigma_f, (3.0, 4.0, 1.0, 2.0))
    assert adaptive.hold_off == adaptive.hold_off_steps and not adaptive.observer.started


def test_l1_is_declared_and_its_settings_are_checked():
    assert "l1" in SPEC.controllers
    with pytest.raises(UnknownChoiceError, match="l1, nominal"):
        SPEC.build(SPEC.default_config(), "l2", 0)
    with pytest.raises(ConfigError, match="cutoff_hz"):
        apply_overrides(SPEC.default_config(), {"l1.cutoff_hz": "600"})
    with pytest.raises(ConfigError, match="hold_off_steps"):
        apply_overrides(SPEC.default_config(), {"l1.hold_off_steps": "-1"})
