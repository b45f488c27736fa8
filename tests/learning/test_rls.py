"""RecursiveLeastSquares against the closed form of exponentially weighted ridge."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ConfigError, ShapeError
from resadapt.learning import RecursiveLeastSquares

from .reference import assert_close_params, exp_weighted_ridge

BACKENDS = ["numba", "numpy"]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("forgetting", [1.0, 0.99, 0.9])
def test_equals_exponentially_weighted_ridge(backend, forgetting):
    rng = np.random.default_rng(0)
    m, d, n = 3, 2, 200
    u = 2.0 + rng.normal(0, 1, (n, m))
    y = u @ rng.normal(0, 1, (d, m)).T + 0.5 + 0.1 * rng.normal(0, 1, (n, d))
    rls = RecursiveLeastSquares(m, d, forgetting=forgetting, ridge=0.1, backend=backend)
    for t in range(n):
        assert rls.learn_one(u[t], y[t])
        if t + 1 >= m + 1:
            w_ref, b_ref = exp_weighted_ridge(u[:t + 1], y[:t + 1], forgetting, 0.1)
            assert_close_params(rls.weight, rls.bias, w_ref, b_ref, rtol=1e-8)
    assert rls.n_samples == n and rls.n_capped == 0


def test_zero_until_ready_then_used():
    rls = RecursiveLeastSquares(2, 1)  # min_samples = m + 1 = 3
    for t in range(2):
        rls.learn_one([1.0, float(t)], [1.0])
        assert not rls.ready and not rls.weight.any() and not rls.bias.any()
    rls.learn_one([0.0, 1.0], [2.0])
    assert rls.ready and np.abs(rls.bias).max() > 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_refused_samples_leave_state_untouched(backend):
    rls = RecursiveLeastSquares(2, 2, backend=backend)
    for t in range(10):
        rls.learn_one([1.0, t], [t, 1.0])
    f = rls._f.copy()
    assert rls.learn_one([np.nan, 0.0], [0.0, 0.0]) is False
    assert rls.learn_one([0.0, 0.0], [np.inf, 0.0]) is False
    np.testing.assert_array_equal(rls._f, f)
    assert rls.n_rejected == 2 and rls.n_samples == 10


def test_numba_equals_numpy():
    rng = np.random.default_rng(1)
    a = RecursiveLeastSquares(4, 3, backend="numba")
    b = RecursiveLeastSquares(4, 3, backend="numpy")
    for _ in range(300):
        u, y = rng.normal(0, 3, 4), rng.normal(0, 1, 3)
        a.learn_one(u, y)
        b.learn_one(u, y)
    assert_close_params(a.weight, a.bias, b.weight, b.bias, rtol=1e-10)


def test_windup_is_capped_and_stays_finite():
    rls = RecursiveLeastSquares(2, 1, forgetting=0.9)
    for _ in range(20000):  # no excitation: P would grow like 0.9^-t and overflow
        rls.learn_one([1.0, 1.0], [2.0])
    assert rls.n_capped > 0
    assert np.isfinite(rls._f).all()
    np.testing.assert_allclose(rls.predict_one([1.0, 1.0]), [2.0], atol=1e-6)


def test_misuse_raises():
    with pytest.raises(ConfigError):
        RecursiveLeastSquares(2, 2, forgetting=1.5)
    with pytest.raises(ConfigError):
        RecursiveLeastSquares(2, 2, ridge=0)
    with pytest.raises(ShapeError):
        RecursiveLeastSquares(2, 2).learn_one(np.zeros(3), np.zeros(2))


def test_reset_restores_the_prior():
    rls = RecursiveLeastSquares(2, 1, ridge=0.5)
    fresh = rls._f.copy()
    for t in range(10):
        rls.learn_one([t, 1.0], [1.0])
    rls.reset()
    np.testing.assert_array_equal(rls._f, fresh)
    assert rls.n_samples == 0 and not rls.ready
