"""BatchedSlidingWindowRidge equals N separate SlidingWindowRidge learners."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ShapeError
from resadapt.learning import BatchedSlidingWindowRidge, SlidingWindowRidge


def robots_stream(rng, steps, n, m, d, nan_rate=0.0):
    w = rng.normal(0, 1, (n, d, m))
    u = 3.0 + rng.normal(0, 1, (steps, n, m))
    y = np.einsum("rdm,trm->trd", w, u) + 0.05 * rng.normal(0, 1, (steps, n, d))
    bad = rng.random((steps, n)) < nan_rate
    u[bad, 0] = np.nan
    return u, y


@pytest.mark.parametrize("regularize_bias", [False, True], ids=["free-bias", "ridge-bias"])
@pytest.mark.parametrize("nan_rate", [0.0, 0.05], ids=["clean", "5%-nan"])
def test_equals_separate_learners(regularize_bias, nan_rate):
    """Bitwise, including robots whose refused samples put their ring buffer out of step."""
    rng = np.random.default_rng(0)
    n, m, d, k, steps = 37, 6, 6, 12, 120
    u, y = robots_stream(rng, steps, n, m, d, nan_rate)
    mask = rng.random((steps, n)) > 0.1
    batched = BatchedSlidingWindowRidge(n, m, d, window=k, ridge=0.01, min_samples=5,
                                        regularize_bias=regularize_bias, rebuild_every=30)
    singles = [SlidingWindowRidge(m, d, window=k, ridge=0.01, min_samples=5,
                                  regularize_bias=regularize_bias, rebuild_every=30)
               for _ in range(n)]
    for t in range(steps):
        accepted = batched.learn(u[t], y[t], mask=mask[t])
        expected = [bool(mask[t, r]) and s.learn_one(u[t, r], y[t, r])
                    for r, s in enumerate(singles)]
        np.testing.assert_array_equal(accepted, expected)
    np.testing.assert_array_equal(batched.weight, np.stack([s.weight for s in singles]))
    np.testing.assert_array_equal(batched.bias, np.stack([s.bias for s in singles]))
    np.testing.assert_array_equal(batched.n_samples, [s.n_samples for s in singles])
    np.testing.assert_array_equal(batched.n_rejected, [s.n_rejected for s in singles])
    np.testing.assert_array_equal(batched.ready, [s.ready for s in singles])
    if nan_rate:
        assert batched.n_rejected.sum() > 0


def test_lockstep_robots_then_one_out_of_step():
    """Every robot at the same ring slot (the kernel's whole-row path) through periodic and
    churn rebuilds, then one robot refuses a sample and runs one slot behind its chunk."""
    rng = np.random.default_rng(5)
    n, m, d, k, steps = 40, 6, 6, 10, 90
    u, y = robots_stream(rng, steps, n, m, d)
    u[25, 3] += 1e5  # a transient: its removal triggers a churn rebuild
    u[50, 7, 0] = np.inf  # robot 7 refuses one sample
    batched = BatchedSlidingWindowRidge(n, m, d, window=k, ridge=0.01, rebuild_every=20)
    singles = [SlidingWindowRidge(m, d, window=k, ridge=0.01, rebuild_every=20)
               for _ in range(n)]
    for t in range(steps):
        batched.learn(u[t], y[t])
        for r, s in enumerate(singles):
            s.learn_one(u[t, r], y[t, r])
        if t == 36:  # the transient left robot 3's window: an early rebuild
            assert batched.n_rebuilds[3] == batched.n_rebuilds[0] + 1
        if t in (29, 49, 51, steps - 1):
            np.testing.assert_array_equal(batched.weight, np.stack([s.weight for s in singles]))
            np.testing.assert_array_equal(batched.bias, np.stack([s.bias for s in singles]))
    np.testing.assert_array_equal(batched.n_rebuilds, [s.n_rebuilds for s in singles])
    assert batched.n_rejected[7] == 1


def test_numpy_backend_equals_numba_backend():
    rng = np.random.default_rng(1)
    n, m, d, k = 5, 2, 2, 8
    u, y = robots_stream(rng, 40, n, m, d, nan_rate=0.1)
    a = BatchedSlidingWindowRidge(n, m, d, window=k, backend="numba")
    b = BatchedSlidingWindowRidge(n, m, d, window=k, backend="numpy")
    for t in range(40):
        np.testing.assert_array_equal(a.learn(u[t], y[t]), b.learn(u[t], y[t]))
    np.testing.assert_allclose(a.weight, b.weight, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.bias, b.bias, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.predict(np.ones((n, m))), b.predict(np.ones((n, m))),
                               atol=1e-10)


def test_serial_equals_parallel():
    rng = np.random.default_rng(3)
    n, m, d = 300, 2, 2
    u, y = robots_stream(rng, 30, n, m, d, nan_rate=0.05)
    a = BatchedSlidingWindowRidge(n, m, d, window=8, parallel=True)
    b = BatchedSlidingWindowRidge(n, m, d, window=8, parallel=False)
    for t in range(30):
        a.learn(u[t], y[t])
        b.learn(u[t], y[t])
    np.testing.assert_array_equal(a.weight, b.weight)
    np.testing.assert_array_equal(a.bias, b.bias)


def test_predict_and_partial_reset():
    rng = np.random.default_rng(2)
    n, m, d = 4, 2, 2
    u, y = robots_stream(rng, 30, n, m, d)
    learner = BatchedSlidingWindowRidge(n, m, d, window=10)
    for t in range(30):
        learner.learn(u[t], y[t])
    pred = learner.predict(u[-1])
    np.testing.assert_allclose(pred, np.einsum("rdm,rm->rd", learner.weight, u[-1])
                               + learner.bias)
    learner.reset([0, 2])
    np.testing.assert_array_equal(learner.n_samples, [0, 10, 0, 10])
    assert not learner.weight[0].any() and learner.weight[1].any()
    learner.reset()
    assert not learner.n_samples.any() and not learner.weight.any()


def test_masked_out_robots_accept_nothing():
    """A step where no robot is active returns all False, not the previous step's mask."""
    rng = np.random.default_rng(6)
    u, y = robots_stream(rng, 2, 20, 2, 2)
    learner = BatchedSlidingWindowRidge(20, 2, 2, window=4)
    assert learner.learn(u[0], y[0]).all()
    assert not learner.learn(u[1], y[1], mask=np.zeros(20, bool)).any()
    np.testing.assert_array_equal(learner.n_samples, 1)


def test_shapes_are_checked():
    learner = BatchedSlidingWindowRidge(3, 2, 2, window=4)
    with pytest.raises(ShapeError):
        learner.learn(np.zeros((3, 3)), np.zeros((3, 2)))
    with pytest.raises(ShapeError):
        learner.learn(np.zeros((3, 2)), np.zeros((3, 2)), mask=np.ones(2, bool))


def test_pickle_round_trip_and_views():
    import pickle

    rng = np.random.default_rng(4)
    u, y = robots_stream(rng, 15, 3, 2, 2)
    learner = BatchedSlidingWindowRidge(3, 2, 2, window=5)
    for t in range(10):
        learner.learn(u[t], y[t])
    clone = pickle.loads(pickle.dumps(learner))
    for t in range(10, 15):
        learner.learn(u[t], y[t])
        clone.learn(u[t], y[t])
    np.testing.assert_array_equal(clone.weight, learner.weight)
    w_view, b_view = learner.parameter_views()
    np.testing.assert_array_equal(w_view.transpose(2, 0, 1), learner.weight)
    np.testing.assert_array_equal(b_view.T, learner.bias)


def test_parallel_with_fewer_threads_equals_serial():
    """The parallel kernel runs one share of the chunks per possible thread; with fewer
    threads allowed (numba.set_num_threads) a thread runs several shares, same results."""
    from numba import config, get_num_threads, set_num_threads

    rng = np.random.default_rng(7)
    n, m, d = 200, 2, 2
    u, y = robots_stream(rng, 25, n, m, d, nan_rate=0.05)
    a = BatchedSlidingWindowRidge(n, m, d, window=8, parallel=True)
    b = BatchedSlidingWindowRidge(n, m, d, window=8, parallel=False)
    before = get_num_threads()
    try:
        for t in range(25):
            set_num_threads(1 if t % 2 else config.NUMBA_NUM_THREADS)
            np.testing.assert_array_equal(a.learn(u[t], y[t]), b.learn(u[t], y[t]))
    finally:
        set_num_threads(before)
    np.testing.assert_array_equal(a.weight, b.weight)
    np.testing.assert_array_equal(a.bias, b.bias)
    np.testing.assert_array_equal(a.n_rejected, b.n_rejected)


def test_steady_chunks_then_refusals_equal_separate_learners():
    """Full chunks whose every robot accepts (the select-free slide) through a periodic
    rebuild, then steps where a few robots of a chunk refuse or are masked out (the general
    slide), then steady again: bitwise the single learners throughout."""
    rng = np.random.default_rng(8)
    n, m, d, k, steps = 32, 6, 6, 10, 70
    u, y = robots_stream(rng, steps, n, m, d)
    u[40, 3, 1] = np.nan
    u[41, 20, 0] = np.inf
    mask = np.ones((steps, n), bool)
    mask[45, 5] = False
    batched = BatchedSlidingWindowRidge(n, m, d, window=k, ridge=0.01, rebuild_every=25)
    singles = [SlidingWindowRidge(m, d, window=k, ridge=0.01, rebuild_every=25)
               for _ in range(n)]
    for t in range(steps):
        accepted = batched.learn(u[t], y[t], mask=mask[t])
        expected = [bool(mask[t, r]) and s.learn_one(u[t, r], y[t, r])
                    for r, s in enumerate(singles)]
        np.testing.assert_array_equal(accepted, expected)
        if t in (24, 39, 40, 41, 45, steps - 1):
            np.testing.assert_array_equal(batched.weight, np.stack([s.weight for s in singles]))
            np.testing.assert_array_equal(batched.bias, np.stack([s.bias for s in singles]))
    np.testing.assert_array_equal(batched.n_rebuilds, [s.n_rebuilds for s in singles])
    np.testing.assert_array_equal(batched.n_rejected, [s.n_rejected for s in singles])
    np.testing.assert_array_equal(batched.n_samples, [s.n_samples for s in singles])


def _steady_step_operations(m: int, d: int) -> int:
    """Adds and multiplies of one steady robot-step, from the single learner's algorithm:
    counters; the two coefficients of each part and both samples' mean, churn and label
    updates; the rank-one removal and addition of every scatter entry, the trace and the
    churn tests; the factor (diagonals with the ridge, the pivot floor, per column the
    entries' dot products and scaling); the d forward and back substitutions and the bias."""
    intake = 5
    means = 5 + 2 * (6 * m + 7 * d)
    scatters = 2 * m + 4 * m * (m + 1) // 2 + m + 4 * m * d + 2
    factor = m + 1 + sum(1 + 2 * j + (m - 1 - j) * (2 * j + 1) for j in range(m))
    substitute = d * m * m + d * (m * m + 2 * m)
    return intake + means + scatters + factor + substitute


@pytest.mark.parametrize("m, d", [(1, 1), (2, 3), (6, 6)])
def test_step_operations_counts_the_generated_steady_step(m, d):
    from resadapt.learning._kernels_batched import step_operations

    ops = step_operations(m, d)
    assert ops == {"add_mul": _steady_step_operations(m, d), "div": 4 + m, "sqrt": m}


def test_compute_bound_is_the_slower_unit_at_the_measured_rates():
    from resadapt.experiments.bench.learner import batched_compute_bound

    out = batched_compute_bound(0.1, 6, 6, n_robots=1000, start_us=3.0)
    assert out["add_mul_per_robot_step"] == _steady_step_operations(6, 6)
    assert out["add_mul_gflop_s"] > 0 and out["div_per_ns"] > 0 and out["sqrt_per_ns"] > 0
    assert out["min_per_robot_us"] == pytest.approx(
        max(out["add_mul_us"], out["divider_us"]) + 3.0 / 1000, abs=2e-4)
    assert out["measured_over_min"] == pytest.approx(0.1 / out["min_per_robot_us"], rel=0.02)
