"""SlidingWindowRidge against batch ridge, scikit-learn, itself (numba vs numpy) and misuse."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import batch_ridge
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from resadapt.errors import ConfigError, ShapeError, UnknownChoiceError
from resadapt.learning import SlidingWindowRidge
from resadapt.learning._layout import S_REJECTED
from resadapt.learning.window import WARMUP_CAP

from .reference import assert_close_params, ridge_objective

BACKENDS = ["numba", "numpy"]


def stream(rng, n, m, d, offset=0.0, scale=1.0, noise=0.05):
    w = rng.normal(0, 1, (d, m))
    b = rng.normal(0, 1, d)
    u = offset + scale * rng.normal(0, 1, (n, m))
    y = u @ w.T + b + noise * rng.normal(0, 1, (n, d))
    return u, y


def check_against_batch(learner, u, y, rtol=1e-9):
    """Feed the stream; after every step the parameters equal a batch fit of the window."""
    k, lam, rb = learner.window, learner.ridge, learner.regularize_bias
    for t in range(len(u)):
        assert learner.learn_one(u[t], y[t])
        lo = max(0, t + 1 - k)
        if t + 1 >= learner._min_samples:
            w_ref, b_ref = batch_ridge(u[lo:t + 1], y[lo:t + 1], lam, rb)
            assert_close_params(learner.weight, learner.bias, w_ref, b_ref, rtol)
        else:
            assert not learner.weight.any() and not learner.bias.any()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("regularize_bias", [False, True], ids=["free-bias", "ridge-bias"])
def test_equals_batch_ridge_after_every_step(backend, regularize_bias):
    rng = np.random.default_rng(1)
    u, y = stream(rng, 150, 3, 2, offset=4.0)
    learner = SlidingWindowRidge(3, 2, window=25, ridge=0.1, regularize_bias=regularize_bias,
                                 min_samples=5, backend=backend, rebuild_every=40)
    check_against_batch(learner, u, y)
    assert learner.n_samples == 25 and learner.n_rebuilds >= 3


@pytest.mark.parametrize("backend", BACKENDS)
def test_equals_scikit_learn_ridge(backend):
    sklearn = pytest.importorskip("sklearn.linear_model")
    rng = np.random.default_rng(2)
    u, y = stream(rng, 300, 6, 6, offset=2.0)
    learner = SlidingWindowRidge(6, 6, window=100, ridge=1e-3, backend=backend)
    for t in range(300):
        learner.learn_one(u[t], y[t])
        if t in (99, 150, 299):
            ref = sklearn.Ridge(alpha=1e-3, fit_intercept=True).fit(u[t - 99:t + 1],
                                                                   y[t - 99:t + 1])
            assert_close_params(learner.weight, learner.bias, ref.coef_, ref.intercept_)


def test_paper_default_zero_until_window_full():
    rng = np.random.default_rng(3)
    u, y = stream(rng, 101, 2, 2)
    learner = SlidingWindowRidge(2, 2)  # window 100: min_samples = min(100, 100) = window
    for t in range(99):
        learner.learn_one(u[t], y[t])
        assert not learner.ready
        assert np.all(learner.weight == 0) and np.all(learner.bias == 0)
        assert np.all(learner.predict_one(u[t]) == 0)
    learner.learn_one(u[99], y[99])
    assert learner.ready and np.abs(learner.weight).max() > 0.1


def test_long_window_warms_up_at_100_samples_as_a_growing_window():
    """k > 100: the residual starts at 100 samples, fitted on every sample so far."""
    rng = np.random.default_rng(13)
    u, y = stream(rng, 400, 3, 2)
    learner = SlidingWindowRidge(3, 2, window=1000, ridge=1e-3)
    assert learner._min_samples == WARMUP_CAP == 100
    for t in range(400):
        learner.learn_one(u[t], y[t])
        assert learner.ready == (t + 1 >= 100)
        if t + 1 in (100, 250, 400):
            assert_close_params(learner.weight, learner.bias,
                                *batch_ridge(u[:t + 1], y[:t + 1], 1e-3))
    assert SlidingWindowRidge(3, 2, window=40)._min_samples == 40


@pytest.mark.parametrize("backend", BACKENDS)
def test_refused_samples_leave_state_untouched(backend):
    rng = np.random.default_rng(4)
    u, y = stream(rng, 60, 3, 2)
    learner = SlidingWindowRidge(3, 2, window=20, backend=backend)
    for t in range(40):
        learner.learn_one(u[t], y[t])
    f, s = learner._f.copy(), learner._s.copy()
    bad = [np.nan, np.inf, -np.inf, 1e200]
    for value in bad:
        uu = u[40].copy()
        uu[1] = value
        assert learner.learn_one(uu, y[40]) is False
        yy = y[40].copy()
        yy[0] = value
        assert learner.learn_one(u[40], yy) is False
    assert learner.n_rejected == 2 * len(bad)
    np.testing.assert_array_equal(learner._f, f)  # every float of the state, bit for bit
    s_expected = s.copy()
    s_expected[S_REJECTED] += 2 * len(bad)  # the only counter that moved
    np.testing.assert_array_equal(learner._s, s_expected)
    for t in range(40, 60):  # and learning continues as if nothing happened
        learner.learn_one(u[t], y[t])
    assert_close_params(learner.weight, learner.bias, *batch_ridge(u[40:60], y[40:60], 1e-3))


@pytest.mark.parametrize("backend", BACKENDS)
def test_constant_inputs_give_finite_parameters(backend):
    learner = SlidingWindowRidge(3, 2, window=10, backend=backend)
    for _ in range(50):
        assert learner.learn_one(np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.25]))
    assert np.isfinite(learner.weight).all() and np.isfinite(learner.bias).all()
    # rank-deficient window: the ridge picks the minimum-norm weight, prediction is exact
    np.testing.assert_allclose(learner.predict_one([1.0, -2.0, 3.0]), [0.5, 0.25], atol=1e-9)
    w_ref, b_ref = batch_ridge(np.tile([1.0, -2.0, 3.0], (10, 1)), np.tile([0.5, 0.25], (10, 1)),
                               1e-3)
    assert_close_params(learner.weight, learner.bias, w_ref, b_ref, rtol=1e-9)


def test_numba_equals_numpy():
    rng = np.random.default_rng(5)
    u, y = stream(rng, 400, 6, 6, offset=-3.0, scale=5.0)
    a = SlidingWindowRidge(6, 6, window=30, min_samples=4, backend="numba")
    b = SlidingWindowRidge(6, 6, window=30, min_samples=4, backend="numpy")
    for t in range(400):
        a.learn_one(u[t], y[t])
        b.learn_one(u[t], y[t])
        assert_close_params(a.weight, a.bias, b.weight, b.bias, rtol=1e-10)
    assert a.n_rebuilds == b.n_rebuilds


def test_one_million_steps_still_exact():
    """10^6 steps with regime changes (scale jumps x1000 up and down) vs a fresh batch fit."""
    rng = np.random.default_rng(6)
    m, d, k = 6, 6, 100
    block = 4096
    learner = SlidingWindowRidge(m, d, window=k)
    w = rng.normal(0, 1, (d, m))
    step = 0
    while step < 1_000_000:
        scale = 10.0 ** rng.choice([-3, 0, 3])
        u = 5.0 + scale * rng.normal(0, 1, (block, m))
        y = u @ w.T + 1.0 + 0.01 * rng.normal(0, 1, (block, d))
        learn = learner.learn_one
        for t in range(block):
            learn(u[t], y[t])
        step += block
        if step % (20 * block) == 0 or step >= 1_000_000:
            assert_close_params(learner.weight, learner.bias,
                                *batch_ridge(u[-k:], y[-k:], 1e-3), rtol=1e-9)
    assert learner.n_samples == k and learner.n_rejected == 0


@pytest.mark.slow
def test_ten_million_steps_without_periodic_rebuild():
    """Only the churn trigger guards accuracy here (periodic rebuild disabled)."""
    rng = np.random.default_rng(7)
    m, d, k = 6, 6, 100
    learner = SlidingWindowRidge(m, d, window=k, rebuild_every=10**12)
    w = rng.normal(0, 1, (d, m))
    for _ in range(10_000_000 // 8192):
        scale = 10.0 ** rng.uniform(-4, 4)
        u = scale * rng.normal(0, 1, (8192, m)) + rng.normal(0, 100)
        y = u @ w.T + 0.01 * scale * rng.normal(0, 1, (8192, d))
        for t in range(8192):
            learner.learn_one(u[t], y[t])
        w_ref, b_ref = batch_ridge(u[-k:], y[-k:], 1e-3)
        assert_close_params(learner.weight, learner.bias, w_ref, b_ref, rtol=1e-8)


# ---- adversarial data (hypothesis) ----------------------------------------------------------

def adversarial_streams():
    scales = st.sampled_from([1e-6, 1e-3, 1.0, 1e3, 1e6, 1e100])
    kinds = st.sampled_from(["random", "collinear", "constant", "offset", "spiky", "switch"])
    return st.tuples(kinds, scales, scales, st.integers(0, 2**31 - 1))


def make_adversarial(kind, u_scale, y_scale, seed, n=80, m=3, d=2):
    rng = np.random.default_rng(seed)
    u = u_scale * rng.normal(0, 1, (n, m))
    if kind == "collinear":
        u[:, 1] = 2.0 * u[:, 0]
        u[:, 2] = u[:, 0] - u[:, 1]
    elif kind == "constant":
        u[:] = u[0]
    elif kind == "offset":
        u = u_scale * (1e4 + rng.normal(0, 1, (n, m)))
    elif kind == "spiky":
        u[rng.integers(0, n, 5)] *= 1e6
    elif kind == "switch":
        u[n // 2:] *= 1e-6
    y = y_scale * (u / u_scale) @ rng.normal(0, 1, (m, d)) + y_scale * rng.normal(0, 1, (n, d))
    return u, y


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(adversarial_streams(), st.sampled_from(BACKENDS), st.booleans())
def test_adversarial_windows_are_solved_optimally(case, backend, regularize_bias):
    """Finite parameters, and as good as the batch solution for the window's ridge objective."""
    kind, u_scale, y_scale, seed = case
    u, y = make_adversarial(kind, u_scale, y_scale, seed)
    k, lam = 15, 1e-3
    learner = SlidingWindowRidge(3, 2, window=k, ridge=lam, regularize_bias=regularize_bias,
                                 min_samples=3, backend=backend)
    for t in range(len(u)):
        assert learner.learn_one(u[t], y[t])
        if t < 2 or t % 7:
            continue
        w, b = learner.weight, learner.bias
        assert np.isfinite(w).all() and np.isfinite(b).all()
        lo = max(0, t + 1 - k)
        uu, yy = u[lo:t + 1], y[lo:t + 1]
        w_ref, b_ref = batch_ridge(uu, yy, lam, regularize_bias)
        ours = ridge_objective(uu, yy, w, b, lam, regularize_bias)
        best = ridge_objective(uu, yy, w_ref, b_ref, lam, regularize_bias)
        floor = 1e-12 * (np.sum(yy * yy) + lam * np.sum(w_ref * w_ref)) + 1e-300
        assert ours <= best * (1 + 1e-9) + floor, (kind, t, ours, best)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 5), st.integers(1, 4), st.integers(2, 12), st.integers(0, 2**31 - 1))
def test_random_sizes_match_batch(m, d, k, seed):
    rng = np.random.default_rng(seed)
    u, y = stream(rng, 3 * k + 5, m, d, offset=rng.normal(0, 3))
    learner = SlidingWindowRidge(m, d, window=k, ridge=0.05, min_samples=1, backend="numpy")
    check_against_batch(learner, u, y, rtol=1e-8)


# ---- protocol details and misuse ------------------------------------------------------------

def test_inputs_of_other_kinds_are_accepted():
    learner = SlidingWindowRidge(2, 2, window=3, min_samples=1)
    assert learner.learn_one([1, 2], [3, 4])  # lists of ints
    assert learner.learn_one(np.array([1, 2], dtype=np.float32), np.array([3.0, 0.0]))
    ro = np.array([1.0, 0.0])
    ro.flags.writeable = False
    assert learner.learn_one(ro, np.array([1.0, 2.0]))  # read-only
    assert learner.learn_one(np.arange(4.0)[::2], np.arange(4.0)[1::2])  # strided
    assert learner.n_samples == 3


@pytest.mark.parametrize("backend", BACKENDS)
def test_wrong_shapes_raise(backend):
    learner = SlidingWindowRidge(3, 2, window=5, backend=backend)
    with pytest.raises(ShapeError, match=r"\(3,\)"):
        learner.learn_one(np.zeros(4), np.zeros(2))
    with pytest.raises(ShapeError):
        learner.learn_one(np.zeros(3), np.zeros((2, 1)))
    with pytest.raises(ShapeError):
        learner.predict_one(np.zeros(2))
    assert learner.n_samples == 0 and learner.n_rejected == 0


@pytest.mark.parametrize("kwargs", [
    {"window": 1}, {"window": 2.5}, {"ridge": 0.0}, {"ridge": -1.0}, {"ridge": float("nan")},
    {"min_samples": 0}, {"min_samples": 11}, {"rebuild_every": 0},
], ids=str)
def test_bad_configuration_raises(kwargs):
    base = {"window": 10}
    with pytest.raises(ConfigError):
        SlidingWindowRidge(2, 2, **{**base, **kwargs})


def test_unknown_backend_names_the_choices():
    with pytest.raises(UnknownChoiceError, match="numba, numpy"):
        SlidingWindowRidge(2, 2, backend="cuda")


def test_reset_returns_to_a_fresh_learner():
    rng = np.random.default_rng(8)
    u, y = stream(rng, 50, 2, 2)
    learner = SlidingWindowRidge(2, 2, window=10)
    fresh_f, fresh_s = learner._f.copy(), learner._s.copy()
    for t in range(50):
        learner.learn_one(u[t], y[t])
    learner.learn_one([np.nan, 0], [0, 0])
    learner.reset()
    np.testing.assert_array_equal(learner._f, fresh_f)
    np.testing.assert_array_equal(learner._s, fresh_s)
    assert learner.n_samples == 0 and learner.n_rejected == 0 and not learner.ready


def test_parameters_are_copies_and_views_are_read_only():
    rng = np.random.default_rng(9)
    u, y = stream(rng, 20, 2, 2)
    learner = SlidingWindowRidge(2, 2, window=5)
    for t in range(10):
        learner.learn_one(u[t], y[t])
    w = learner.weight
    w[:] = 123.0
    assert not np.any(learner.weight == 123.0)
    wv, bv = learner.parameter_views()
    with pytest.raises(ValueError):
        wv[0, 0] = 1.0
    before = wv.copy()
    learner.learn_one(u[10], y[10])
    assert not np.array_equal(before, wv)  # views follow the learner


def test_window_samples_are_oldest_first():
    learner = SlidingWindowRidge(1, 1, window=4, min_samples=1, backend="numpy")
    for t in range(6):
        learner.learn_one([float(t)], [float(-t)])
    u, y = learner.window_samples()
    np.testing.assert_array_equal(u[:, 0], [2, 3, 4, 5])
    np.testing.assert_array_equal(y[:, 0], [-2, -3, -4, -5])


def test_repr_shows_constructor_arguments():
    assert repr(SlidingWindowRidge(2, 3, window=7, backend="numpy")).startswith(
        "SlidingWindowRidge(n_inputs=2, n_outputs=3, window=7")
