"""Shared checks of the robustness tests."""

from __future__ import annotations

import numpy as np


def batch_ridge(u, y, ridge):
    """argmin_{W,b} sum ||y - W u - b||^2 + ridge ||W||^2 (bias unregularized): (W, b).

    With the bias free, the optimum is the ridge fit of the centered data, b = mean(y) -
    W mean(u); solved as least squares on [U_c; sqrt(ridge) I] (accurate even when u carries
    a large offset).
    """
    u, y = np.atleast_2d(u), np.atleast_2d(y)
    n, m = u.shape
    u_mean, y_mean = u.mean(axis=0), y.mean(axis=0)
    a = np.vstack([u - u_mean, np.sqrt(ridge) * np.eye(m)])
    rhs = np.vstack([y - y_mean, np.zeros((m, y.shape[1]))])
    w = np.linalg.lstsq(a, rhs, rcond=None)[0].T
    return w, y_mean - w @ u_mean


def assert_learner_consistent(learner, ridge, rtol=1e-7):
    """The learner's state is sane: finite window samples, and parameters equal to a batch
    ridge fit of exactly those samples (nothing half-applied, nothing non-finite inside)."""
    u, y = learner.window_samples()
    assert np.isfinite(u).all() and np.isfinite(y).all()
    w, b = learner.weight, learner.bias
    assert np.isfinite(w).all() and np.isfinite(b).all()
    if not learner.ready:
        return
    w_ref, b_ref = batch_ridge(u, y, ridge)
    scale = max(np.abs(w_ref).max(), np.abs(b_ref).max(), 1e-300)
    np.testing.assert_allclose(w, w_ref, rtol=0, atol=rtol * scale)
    np.testing.assert_allclose(b, b_ref, rtol=0, atol=rtol * scale)
