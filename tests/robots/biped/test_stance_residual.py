"""RABBIT's residual across touchdowns: window restore per leg, consistent sample filter."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.learning import ResidualModel, SlidingWindowRidge
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.stance_residual import StanceResidual

K = 20


def make_model():
    return ResidualModel(4, 4, SlidingWindowRidge(4, 4, window=K, ridge=1e-6))


def feed(res, stance, w, b, n, rng):
    """n samples of a plant whose residual is label = w u + b exactly (a_bar = 0, b_bar = 0)."""
    zero_a, zero_b = np.zeros((4, 4)), np.zeros(4)
    for _ in range(n):
        u = rng.normal(0, 30, 4)
        assert res.learn(stance, u, w @ u + b, zero_a, zero_b)


def test_touchdown_restores_the_first_window_of_the_same_leg():
    rng = np.random.default_rng(0)
    res = StanceResidual(make_model, window=K, restore=True)
    w_r, b_r = rng.normal(size=(4, 4)), rng.normal(size=4)  # right stance early ...
    w_l, b_l = rng.normal(size=(4, 4)), rng.normal(size=4)  # left stance early ...
    late = rng.normal(size=(4, 4))  # ... and what both legs look like late in stance
    res.touchdown(C.RIGHT)
    feed(res, C.RIGHT, w_r, b_r, K, rng)
    feed(res, C.RIGHT, late, b_r, K, rng)
    res.touchdown(C.LEFT)  # no left window yet: the late right samples stay (paper's window)
    np.testing.assert_allclose(res.weight, late, atol=1e-5)
    feed(res, C.LEFT, w_l, b_l, K, rng)
    feed(res, C.LEFT, late, b_l, K, rng)
    res.touchdown(C.RIGHT)  # right's first window of last time is back
    np.testing.assert_allclose(res.weight, w_r, atol=1e-5)
    np.testing.assert_allclose(res.bias, b_r, atol=1e-5)
    assert res.n_samples == K and res.restores == 1
    feed(res, C.RIGHT, late, b_r, K, rng)  # fresh samples replace the restored ones
    np.testing.assert_allclose(res.weight, late, atol=1e-5)
    res.touchdown(C.LEFT)
    np.testing.assert_allclose(res.weight, w_l, atol=1e-5)


def test_keep_and_long_windows_are_the_plain_sliding_window():
    rng = np.random.default_rng(1)
    for restore, window in ((False, K), (True, None)):
        res = StanceResidual(make_model, window=window, restore=restore)
        assert not res.restore
        w = rng.normal(size=(4, 4))
        feed(res, C.RIGHT, w, np.zeros(4), K, rng)
        res.touchdown(C.LEFT)
        np.testing.assert_allclose(res.weight, w, atol=1e-5)
    # a stance shorter than the window never fills the collector: nothing is restored
    res = StanceResidual(make_model, window=K, restore=True)
    for stance in (C.RIGHT, C.LEFT) * 3:
        res.touchdown(stance)
        feed(res, stance, rng.normal(size=(4, 4)), np.zeros(4), K // 2, rng)
    assert res.restores == 0


def test_sample_filter_keeps_the_linear_residual():
    """Filtering covariate and label alike leaves label = W u + b intact."""
    rng = np.random.default_rng(2)
    res = StanceResidual(make_model, window=K, restore=False, filter_alpha=0.3)
    w, b = rng.normal(size=(4, 4)), rng.normal(size=4)
    res.touchdown(C.RIGHT)
    feed(res, C.RIGHT, w, b, 3 * K, rng)
    np.testing.assert_allclose(res.weight, w, atol=1e-4)
    np.testing.assert_allclose(res.bias, b, atol=1e-4)


def test_non_finite_samples_are_refused_and_do_not_poison_the_filter():
    rng = np.random.default_rng(3)
    res = StanceResidual(make_model, window=K, restore=True, filter_alpha=0.5)
    w = rng.normal(size=(4, 4))
    feed(res, C.RIGHT, w, np.zeros(4), K, rng)
    bad = np.array([np.nan, 0.0, 0.0, 0.0])
    assert not res.learn(C.RIGHT, np.ones(4), bad, np.zeros((4, 4)), np.zeros(4))
    assert res.rejected_samples == 1
    feed(res, C.RIGHT, w, np.zeros(4), K, rng)
    assert np.all(np.isfinite(res.weight))
    np.testing.assert_allclose(res.weight, w, atol=1e-3)


@pytest.mark.parametrize("method", ["window", "rls"])
def test_robot_builds_its_residual_from_the_config(method):
    from resadapt.experiments.config import apply_overrides
    from resadapt.robots.biped import SPEC

    cfg = apply_overrides(SPEC.default_config(), {"learner.method": method})
    robot = SPEC.build(cfg, "residual", 0)
    assert robot.residual.restore == (method == "window")
    assert 0.0 < robot.residual.filter_alpha < 1.0  # sample_cutoff_hz = 100 by default
