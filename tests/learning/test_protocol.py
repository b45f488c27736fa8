"""The same contract for every online learner: one table, readable ids."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.learning import RecursiveLeastSquares, SlidingWindowRidge

LEARNERS = {
    "window-numba": lambda m, d: SlidingWindowRidge(m, d, window=20, backend="numba"),
    "window-numpy": lambda m, d: SlidingWindowRidge(m, d, window=20, backend="numpy"),
    "window-ridge-bias": lambda m, d: SlidingWindowRidge(m, d, window=20, regularize_bias=True),
    "rls-numba": lambda m, d: RecursiveLeastSquares(m, d, backend="numba"),
    "rls-numpy": lambda m, d: RecursiveLeastSquares(m, d, backend="numpy"),
}


def run(learner, seed, steps=60, m=3, d=2):
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        u = rng.normal(0, 1, m)
        learner.learn_one(u, np.array([u.sum(), 1.0]) + 0.01 * rng.normal(0, 1, d))
    return learner


@pytest.fixture(params=sorted(LEARNERS), ids=sorted(LEARNERS))
def make(request):
    return LEARNERS[request.param]


def test_finite_outputs_of_the_right_shape(make):
    learner = run(make(3, 2), seed=0)
    assert learner.weight.shape == (2, 3) and learner.bias.shape == (2,)
    assert learner.predict_one(np.ones(3)).shape == (2,)
    assert np.isfinite(learner.weight).all() and learner.ready
    np.testing.assert_allclose(learner.predict_one(np.ones(3)), [3.0, 1.0], atol=0.05)


def test_deterministic(make):
    a, b = run(make(3, 2), seed=1), run(make(3, 2), seed=1)
    np.testing.assert_array_equal(a.weight, b.weight)
    np.testing.assert_array_equal(a.bias, b.bias)


def test_reset_equals_fresh(make):
    learner = run(make(3, 2), seed=2)
    learner.reset()
    fresh = make(3, 2)
    assert learner.n_samples == fresh.n_samples == 0 and not learner.ready
    np.testing.assert_array_equal(run(learner, 3).weight, run(fresh, 3).weight)


def test_refuses_non_finite_and_counts(make):
    learner = run(make(3, 2), seed=4)
    w = learner.weight
    assert learner.learn_one(np.array([np.nan, 0, 0]), np.zeros(2)) is False
    assert learner.n_rejected == 1
    np.testing.assert_array_equal(learner.weight, w)


def test_constructor_arguments_are_stored_as_given(make):
    learner = make(3, 2)
    assert (learner.n_inputs, learner.n_outputs) == (3, 2)
    assert repr(learner).startswith(type(learner).__name__ + "(n_inputs=3")


def test_pickle_round_trip(make):
    import pickle

    learner = run(make(3, 2), seed=5)
    clone = pickle.loads(pickle.dumps(learner))
    np.testing.assert_array_equal(clone.weight, learner.weight)
    u, y = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0])
    clone.learn_one(u, y)
    learner.learn_one(u, y)
    np.testing.assert_array_equal(clone.weight, learner.weight)
    np.testing.assert_array_equal(clone.parameter_views()[0], clone.weight)
