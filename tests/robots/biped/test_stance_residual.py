"""RABBIT's residual across touchdowns: per-leg window restore, consistent sample filter."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.learning import SlidingWindowRidge
from resadapt.learning.step import ResidualStep
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.controller import lowpass_alpha
from resadapt.robots.biped.stance_residual import WindowRestore

K = 20
ZERO_A, ZERO_B = np.zeros((4, 4)), np.zeros(4)


def make_learner():
    return SlidingWindowRidge(4, 4, window=K, ridge=1e-6)


def make(restore=True, filter_alpha=1.0):
    step = ResidualStep(make_learner(), n_inputs=4, n_outputs=4, filter_alpha=filter_alpha)
    return step, (WindowRestore(make_learner, K) if restore else None)


def touchdown(step, windows, stance):
    """What the controller does to the residual when a stance on ``stance`` begins."""
    step.restart_filter()
    if windows is not None:
        windows.touchdown(stance, step)


def feed(step, windows, stance, w, b, n, rng):
    """n samples of a plant whose residual is label = w u + b exactly (a_bar = 0, b_bar = 0),
    through the step as the controller runs it (correct, hold, learn next step)."""
    for _ in range(n):
        u = rng.normal(0, 30, 4)
        step.correct(ZERO_A, ZERO_B)
        step.hold(u)
        assert step.learn(w @ u + b)
        if windows is not None:
            windows.collect(stance, step.covariate, step.label)


def test_touchdown_restores_the_first_window_of_the_same_leg():
    rng = np.random.default_rng(0)
    step, windows = make()
    w_r, b_r = rng.normal(size=(4, 4)), rng.normal(size=4)  # right stance early ...
    w_l, b_l = rng.normal(size=(4, 4)), rng.normal(size=4)  # left stance early ...
    late = rng.normal(size=(4, 4))  # ... and what both legs look like late in stance
    touchdown(step, windows, C.RIGHT)
    feed(step, windows, C.RIGHT, w_r, b_r, K, rng)
    feed(step, windows, C.RIGHT, late, b_r, K, rng)
    touchdown(step, windows, C.LEFT)  # no left window yet: the late right samples stay
    np.testing.assert_allclose(step.weight, late, atol=1e-5)
    feed(step, windows, C.LEFT, w_l, b_l, K, rng)
    feed(step, windows, C.LEFT, late, b_l, K, rng)
    touchdown(step, windows, C.RIGHT)  # right's first window of last time is back
    np.testing.assert_allclose(step.weight, w_r, atol=1e-5)
    np.testing.assert_allclose(step.bias, b_r, atol=1e-5)
    assert step.learner.n_samples == K and windows.restores == 1
    feed(step, windows, C.RIGHT, late, b_r, K, rng)  # fresh samples replace the restored ones
    np.testing.assert_allclose(step.weight, late, atol=1e-5)
    touchdown(step, windows, C.LEFT)
    np.testing.assert_allclose(step.weight, w_l, atol=1e-5)
    # three windows in all, each its own: the live one and one collector per leg
    assert len({id(step.learner), *map(id, windows.collectors)}) == 3


def test_a_stance_shorter_than_the_window_is_never_restored():
    rng = np.random.default_rng(1)
    step, windows = make()
    for stance in (C.RIGHT, C.LEFT) * 3:
        touchdown(step, windows, stance)
        feed(step, windows, stance, rng.normal(size=(4, 4)), np.zeros(4), K // 2, rng)
    assert windows.restores == 0


def test_sample_filter_keeps_the_linear_residual():
    """Filtering covariate and label alike (the biped's 100 Hz) leaves label = W u + b."""
    rng = np.random.default_rng(2)
    step, _ = make(restore=False, filter_alpha=lowpass_alpha(100.0))
    w, b = rng.normal(size=(4, 4)), rng.normal(size=4)
    feed(step, None, C.RIGHT, w, b, 3 * K, rng)
    np.testing.assert_allclose(step.weight, w, atol=1e-4)
    np.testing.assert_allclose(step.bias, b, atol=1e-4)


def test_non_finite_samples_are_refused_and_reach_no_window():
    rng = np.random.default_rng(3)
    step, windows = make(filter_alpha=0.5)
    w = rng.normal(size=(4, 4))
    touchdown(step, windows, C.RIGHT)
    feed(step, windows, C.RIGHT, w, np.zeros(4), K // 2, rng)
    step.correct(ZERO_A, ZERO_B)
    step.hold(np.ones(4))
    assert not step.learn(np.array([np.nan, 0.0, 0.0, 0.0]))
    assert step.refused == 1 and step.rejected_samples == 1
    feed(step, windows, C.RIGHT, w, np.zeros(4), K, rng)
    assert np.all(np.isfinite(step.weight))
    np.testing.assert_allclose(step.weight, w, atol=1e-3)
    assert all(np.isfinite(x.weight).all() for x in windows.collectors)


def test_lowpass_alpha():
    assert lowpass_alpha(0.0) == 1.0
    dt = C.CONTROL_PERIOD_S
    assert lowpass_alpha(100.0) == pytest.approx(dt / (dt + 1.0 / (2 * np.pi * 100.0)))


@pytest.mark.parametrize("method,window", [("window", "restore"), ("window", "keep"),
                                           ("rls", "restore")])
def test_robot_builds_its_residual_from_the_config(method, window):
    from resadapt.config import apply_overrides
    from resadapt.robots.biped import SPEC

    cfg = apply_overrides(SPEC.default_config(), {"learner.method": method,
                                                  "impact_window": window})
    robot = SPEC.build(cfg, "residual", 0)
    restores = method == "window" and window == "restore"
    assert (robot.controller.windows is not None) == restores
    assert robot.residual is robot.controller.residual
    assert 0.0 < robot.residual.filter_alpha < 1.0  # sample_cutoff_hz = 100 by default
    assert SPEC.build(cfg, "nominal", 0).residual is None
