"""Rank-deficient or constant inputs: the ridge term keeps every parameter finite."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import batch_ridge

from resadapt.learning import BatchedSlidingWindowRidge, RecursiveLeastSquares, SlidingWindowRidge
from resadapt.learning.robust import ClippedLabels

M, D, K = 4, 4, 50  # the biped's sizes: their compiled kernels are shared


def _inputs(kind: str, n: int, rng) -> np.ndarray:
    if kind == "zeros":
        return np.zeros((n, M))
    if kind == "constant":
        return np.tile([1.0, -2.0, 3.0, 0.5], (n, 1))
    if kind == "collinear":  # rank 1: every column a multiple of the first
        return rng.normal(0, 1, (n, 1)) * np.array([1.0, 2.0, -1.0, 0.0])
    if kind == "huge-offset":  # constant 1e6 offset, tiny variation: cancellation bait
        return 1e6 + 1e-3 * rng.normal(0, 1, (n, M))
    if kind == "one-dead-column":
        u = rng.normal(0, 1, (n, M))
        u[:, 2] = 0.0
        return u
    raise ValueError(kind)


KINDS = ["zeros", "constant", "collinear", "huge-offset", "one-dead-column"]


def _learners(ridge):
    return {
        "window-numba": SlidingWindowRidge(M, D, window=K, ridge=ridge, backend="numba"),
        "window-numpy": SlidingWindowRidge(M, D, window=K, ridge=ridge, backend="numpy"),
        "rls": RecursiveLeastSquares(M, D, ridge=ridge),
        "clipped-window": ClippedLabels(SlidingWindowRidge(M, D, window=K, ridge=ridge)),
    }


@pytest.mark.parametrize("ridge", [1e-3, 1e-9])
@pytest.mark.parametrize("kind", KINDS)
def test_degenerate_inputs_give_finite_parameters(kind, ridge):
    rng = np.random.default_rng(0)
    u = _inputs(kind, 3 * K, rng)
    y = rng.normal(0, 1, (3 * K, D)) + np.array([1.0, -1.0, 2.0, 0.0])
    for name, learner in _learners(ridge).items():
        for ui, yi in zip(u, y, strict=True):
            learner.learn_one(ui, yi)
        w, b = learner.weight, learner.bias
        assert np.isfinite(w).all() and np.isfinite(b).all(), name
        assert np.isfinite(learner.predict_one(u[-1])).all(), name
        assert np.isfinite(learner.predict_one(rng.normal(0, 1, M))).all(), name
        if name.startswith("window"):
            # still the ridge solution of its window, to a precision the conditioning allows
            w_ref, b_ref = batch_ridge(u[-K:], y[-K:], ridge)
            fit = u[-K:] @ w.T + b
            fit_ref = u[-K:] @ w_ref.T + b_ref
            np.testing.assert_allclose(fit, fit_ref, atol=1e-5 * (1 + np.abs(fit_ref).max()))


@pytest.mark.parametrize("kind", KINDS)
def test_batched_learner_with_degenerate_robots(kind):
    rng = np.random.default_rng(1)
    n_robots, m, d = 4, 6, 6  # the sizes the learner tests compile
    learner = BatchedSlidingWindowRidge(n_robots, m, d, window=K, ridge=1e-6, parallel=False)
    for _ in range(2 * K):
        u = rng.normal(0, 1, (n_robots, m))
        u[0, :M] = _inputs(kind, 1, rng)[0]  # robot 0 degenerate, the others healthy
        u[0, M:] = u[0, 0]
        learner.learn(u, rng.normal(0, 1, (n_robots, d)))
    w, b = learner.parameter_views()
    assert np.isfinite(w).all() and np.isfinite(b).all()


def test_window_of_identical_samples_then_recovery():
    """A long stretch of identical samples (robot standing still), then real excitation."""
    learner = SlidingWindowRidge(M, D, window=K, ridge=1e-6)
    u0, y0 = np.array([0.5, 0.5, 0.5, 0.5]), np.array([1.0, 2.0, 3.0, 4.0])
    for _ in range(5 * K):
        learner.learn_one(u0, y0)
    assert np.isfinite(learner.weight).all()
    np.testing.assert_allclose(learner.predict_one(u0), y0, atol=1e-6)
    rng = np.random.default_rng(2)
    w_true = rng.normal(0, 1, (D, M))
    for _ in range(K):
        u = rng.normal(0, 1, M)
        learner.learn_one(u, w_true @ u)
    np.testing.assert_allclose(learner.weight, w_true, atol=1e-4)
