"""ResidualModel: corrected terms and labels, on a plant the nominal model gets wrong."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ConfigError, ShapeError, UnknownChoiceError
from resadapt.learning import (
    LearnerConfig,
    RecursiveLeastSquares,
    ResidualModel,
    SlidingWindowRidge,
    make_learner,
)

M, D = 3, 2


def plant(rng):
    """A true (a, b) and a nominal (a_bar, b_bar) that is off by a fixed residual."""
    a_bar = rng.normal(0, 1, (D, M))
    b_bar = rng.normal(0, 1, D)
    a_res = 0.3 * rng.normal(0, 1, (D, M))
    b_res = 0.5 * rng.normal(0, 1, D)
    return a_bar, b_bar, a_bar + a_res, b_bar + b_res


def test_learns_the_residual_of_a_wrong_nominal_model():
    rng = np.random.default_rng(0)
    a_bar, b_bar, a_true, b_true = plant(rng)
    model = ResidualModel(M, D, SlidingWindowRidge(M, D, window=20, ridge=1e-9))
    for t in range(25):
        a, b = model.correct(a_bar, b_bar)
        if t < 20:  # zero residual until the window is full: nominal terms
            np.testing.assert_array_equal(a, a_bar)
            np.testing.assert_array_equal(b, b_bar)
        u = rng.normal(0, 1, M)
        ydd = a_true @ u + b_true
        assert model.learn(u, ydd, a_bar, b_bar)
    a, b = model.correct(a_bar, b_bar)
    np.testing.assert_allclose(a, a_true, atol=1e-6)
    np.testing.assert_allclose(b, b_true, atol=1e-6)
    np.testing.assert_allclose(model.weight, a_true - a_bar, atol=1e-6)
    np.testing.assert_allclose(model.predict_one(np.ones(M)), (a_true - a_bar).sum(1)
                               + b_true - b_bar, atol=1e-6)
    assert model.ready and model.n_samples == 20 and model.rejected_samples == 0


def test_label_uses_the_nominal_terms_in_force_at_each_step():
    """a_bar, b_bar change every step (time-varying model): the residual is still constant."""
    rng = np.random.default_rng(1)
    a_res, b_res = rng.normal(0, 1, (D, M)), rng.normal(0, 1, D)
    model = ResidualModel(M, D, SlidingWindowRidge(M, D, window=10, ridge=1e-9))
    for _ in range(10):
        a_bar, b_bar = rng.normal(0, 1, (D, M)), rng.normal(0, 1, D)
        u = rng.normal(0, 1, M)
        model.learn(u, (a_bar + a_res) @ u + b_bar + b_res, a_bar, b_bar)
    np.testing.assert_allclose(model.weight, a_res, atol=1e-6)
    np.testing.assert_allclose(model.bias, b_res, atol=1e-6)


@pytest.mark.parametrize("which", ["u", "ydd", "a_bar", "a_bar_zero_input", "b_bar"])
def test_non_finite_anything_is_refused_and_changes_nothing(which):
    rng = np.random.default_rng(2)
    a_bar, b_bar, a_true, b_true = plant(rng)
    model = ResidualModel(M, D, SlidingWindowRidge(M, D, window=5))
    for _ in range(7):
        u = rng.normal(0, 1, M)
        model.learn(u, a_true @ u + b_true, a_bar, b_bar)
    state = model.learner._f.copy()
    u = rng.normal(0, 1, M)
    args = {"u": u, "ydd": a_true @ u + b_true, "a_bar": a_bar.copy(), "b_bar": b_bar.copy()}
    if which == "a_bar_zero_input":
        args["u"][1] = 0.0
        args["a_bar"][0, 1] = np.inf  # inf * 0: must not slip through the matrix product
    else:
        arr = args[which] = np.array(args[which], dtype=float)
        arr.flat[0] = np.nan
    assert model.learn(**args) is False
    assert model.rejected_samples == 1
    np.testing.assert_array_equal(model.learner._f, state)


def test_correct_into_preallocated_arrays():
    model = ResidualModel(M, D)
    a_out, b_out = np.empty((D, M)), np.empty(D)
    a, b = model.correct(np.ones((D, M)), np.ones(D), out=(a_out, b_out))
    assert a is a_out and b is b_out
    np.testing.assert_array_equal(a_out, 1.0)


def test_shapes_and_learner_sizes_are_checked():
    model = ResidualModel(M, D)
    with pytest.raises(ShapeError):
        model.correct(np.zeros((M, D)), np.zeros(D))
    with pytest.raises(ShapeError):
        model.learn(np.zeros(M), np.zeros(D + 1), np.zeros((D, M)), np.zeros(D))
    with pytest.raises(ConfigError):
        ResidualModel(M, D, SlidingWindowRidge(M + 1, D, backend="numpy"))


def test_any_learner_with_the_protocol_works():
    rng = np.random.default_rng(3)
    a_bar, b_bar, a_true, b_true = plant(rng)
    model = ResidualModel(M, D, RecursiveLeastSquares(M, D, forgetting=1.0, ridge=1e-9))
    for _ in range(30):
        u = rng.normal(0, 1, M)
        model.learn(u, a_true @ u + b_true, a_bar, b_bar)
    a, b = model.correct(a_bar, b_bar)
    np.testing.assert_allclose(a, a_true, atol=1e-5)
    model.reset()
    assert model.n_samples == 0 and not model.weight.any()


def test_make_learner_from_config():
    window = make_learner(LearnerConfig(window=50, ridge=0.1), M, D)
    assert isinstance(window, SlidingWindowRidge)
    assert (window.window, window.ridge, window._min_samples) == (50, 0.1, 50)
    rls = make_learner(LearnerConfig(method="rls", forgetting=0.95, min_samples=7), M, D)
    assert isinstance(rls, RecursiveLeastSquares) and rls.forgetting == 0.95
    assert rls._min_samples == 7
    with pytest.raises(UnknownChoiceError, match="rls, window"):
        make_learner(LearnerConfig(method="kalman"), M, D)
    with pytest.raises(ConfigError):
        make_learner(LearnerConfig(window=1), M, D)
