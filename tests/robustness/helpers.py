"""Shared checks of the robustness tests."""

from __future__ import annotations

import numpy as np
from helpers import batch_ridge  # tests/helpers.py, shared by all the tests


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
