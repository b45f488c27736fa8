"""Outliers in acceleration labels: ClippedLabels keeps a burst from blowing up the fit."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ConfigError
from resadapt.experiments.run import RunRequest, execute
from resadapt.learning import ResidualStep, SlidingWindowRidge
from resadapt.learning.robust import ClippedLabels

M, D, K = 4, 4, 100  # the biped's sizes: their compiled kernels are shared
W_TRUE = np.array([[1.0, -2.0, 0.5, 0.0], [0.3, 0.0, -1.0, 0.2], [0.0, 0.4, 0.1, -0.5],
                   [-0.6, 0.0, 0.0, 1.2]])
B_TRUE = np.array([0.7, -0.2, 0.0, 1.5])


def stream(n, seed=0, noise=0.05, w=W_TRUE, b=B_TRUE):
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, 1.0, (n, M))
    y = u @ w.T + b + noise * rng.normal(0.0, 1.0, (n, D))
    return u, y


def fit(learner, u, y):
    for ui, yi in zip(u, y, strict=True):
        learner.learn_one(ui, yi)
    return learner


def param_error(learner, w=W_TRUE, b=B_TRUE):
    return max(np.abs(learner.weight - w).max(), np.abs(learner.bias - b).max())


@pytest.mark.parametrize("burst", ["isolated", "consecutive"])
def test_an_outlier_burst_does_not_blow_up_the_fit(burst):
    u, y = stream(400)
    y = y.copy()
    rng = np.random.default_rng(1)
    if burst == "isolated":  # 10 % of the window, spread out, 1e4 sigma
        hit = rng.choice(np.arange(300, 400), 10, replace=False)
    else:  # 20 samples in a row, as a contact glitch would make
        hit = np.arange(370, 390)
    y[hit] += rng.choice([-1.0, 1.0], (hit.size, D)) * 500.0
    plain = fit(SlidingWindowRidge(M, D, window=K), u, y)
    clipped = fit(ClippedLabels(SlidingWindowRidge(M, D, window=K), clip=5.0), u, y)
    assert param_error(plain) > 10.0  # the plain window fit is wrecked...
    assert param_error(clipped) < 0.3, param_error(clipped)  # ...the clipped one is not
    assert clipped.n_clipped >= hit.size // 2


def test_clean_labels_are_left_alone():
    u, y = stream(400)
    plain = fit(SlidingWindowRidge(M, D, window=K), u, y)
    clipped = fit(ClippedLabels(SlidingWindowRidge(M, D, window=K), clip=5.0), u, y)
    assert clipped.n_clipped <= 2  # 5 sigma: essentially never on Gaussian noise
    np.testing.assert_allclose(clipped.weight, plain.weight, atol=1e-3)


def test_a_lasting_change_of_the_dynamics_is_followed():
    """A real jump looks like outliers at first; the scale grows and the fit catches up."""
    u1, y1 = stream(300, seed=2)
    w2, b2 = W_TRUE + 3.0, B_TRUE - 20.0
    u2, y2 = stream(400, seed=3, w=w2, b=b2)
    learner = ClippedLabels(SlidingWindowRidge(M, D, window=K), clip=5.0)
    fit(learner, u1, y1)
    errors = []
    for ui, yi in zip(u2, y2, strict=True):
        learner.learn_one(ui, yi)
        errors.append(param_error(learner, w2, b2))
    assert errors[0] > 10.0
    assert errors[200] < 0.05  # adapted within two windows (a plain window needs one)
    assert errors[-1] < 0.05


def test_non_finite_samples_pass_to_the_wrapped_learner_untouched():
    learner = ClippedLabels(SlidingWindowRidge(M, D, window=K))
    u, y = stream(150)
    fit(learner, u, y)
    w, sigma = learner.weight, learner.sigma
    assert not learner.learn_one(u[0], np.array([np.nan, 1.0, 0.0, 0.0]))
    assert not learner.learn_one(np.array([np.inf, 0, 0, 0]), y[0])
    assert learner.n_rejected == 2
    np.testing.assert_array_equal(learner.weight, w)
    np.testing.assert_array_equal(learner.sigma, sigma)


def test_wrapper_follows_the_learner_protocol():
    inner = SlidingWindowRidge(M, D, window=K)
    learner = ClippedLabels(inner, clip=4.0)
    step = ResidualStep(learner, M, D)  # accepted as a learner: shapes and protocol
    assert learner.window == K and learner.parameter_views()[0].base is not None
    u, y = stream(120)
    fit(learner, u, y)
    assert learner.ready and learner.n_samples == K
    np.testing.assert_allclose(learner.predict_one(u[0]), inner.predict_one(u[0]))
    a, b = step.correct(np.zeros((D, M)), np.zeros(D))
    np.testing.assert_array_equal(a, inner.weight)
    learner.reset()
    assert learner.n_samples == 0 and learner.n_clipped == 0 and not learner.sigma.any()
    assert "clip=4.0" in repr(learner)


@pytest.mark.parametrize("kwargs", [{"clip": 0}, {"clip": -1}, {"halflife": np.inf},
                                    {"warmup": 0}, {"min_scale": 0}])
def test_bad_settings_are_config_errors(kwargs):
    with pytest.raises(ConfigError):
        ClippedLabels(SlidingWindowRidge(M, D), **kwargs)


def test_robots_take_label_clip_from_their_config():
    clip = {"learner.label_clip": "6"}
    out = execute(RunRequest("quadruped", "residual", "no-payload", clip, 1.2))
    assert not out.summary["fell"]
    # the quadruped's residual learns in two groups of rows (the roll row in its own window)
    steps = out.robot.residual.steps
    assert len(steps) == 2 and all(isinstance(s.learner, ClippedLabels) for s in steps)
    assert steps[1].learner.learner.window == 500  # the roll row's window, also clipped
    arm = execute(RunRequest("arm", "residual", "payload", clip, 0.5))
    assert isinstance(arm.robot.residual.learner, ClippedLabels)
    assert np.isfinite(arm.summary["metrics"]["rms_tracking_error"])


def test_make_learner_wraps_only_when_label_clip_is_set():
    from resadapt.learning import LearnerConfig, make_learner

    assert isinstance(make_learner(LearnerConfig(), M, D), SlidingWindowRidge)
    clipped = make_learner(LearnerConfig(label_clip=4.0), M, D)
    assert isinstance(clipped, ClippedLabels) and clipped.clip == 4.0
