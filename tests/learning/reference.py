"""Batch references the online learners are held to (``batch_ridge`` is in tests/helpers.py)."""

from __future__ import annotations

import numpy as np


def ridge_objective(u, y, w, b, ridge, regularize_bias=False):
    r = y - u @ w.T - b
    value = np.sum(r * r) + ridge * np.sum(w * w)
    return value + (ridge * np.sum(b * b) if regularize_bias else 0.0)


def exp_weighted_ridge(u, y, forgetting, ridge):
    """Closed form of RLS with P0 = I / ridge: weights beta^(t-s), prior beta^t ridge I."""
    n, m = u.shape
    z = np.hstack([u, np.ones((n, 1))])
    w = forgetting ** np.arange(n - 1, -1, -1)
    gram = (z * w[:, None]).T @ z + forgetting ** n * ridge * np.eye(m + 1)
    theta = np.linalg.solve(gram, (z * w[:, None]).T @ y)
    return theta[:m].T, theta[m]


def assert_close_params(w, b, w_ref, b_ref, rtol=1e-9):
    """Parameters equal to rtol relative to their overall size (entries near zero included)."""
    scale = max(np.abs(w_ref).max(), np.abs(b_ref).max(), 1e-300)
    np.testing.assert_allclose(w, w_ref, rtol=0, atol=rtol * scale)
    np.testing.assert_allclose(b, b_ref, rtol=0, atol=rtol * scale)
