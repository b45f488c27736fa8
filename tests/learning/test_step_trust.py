"""ResidualStep's trust: excitation, innovation and gate state, and the three mechanisms that
act on them (innovation test, excitation floor, warm start), on both backends."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ConfigError
from resadapt.learning import RecursiveLeastSquares, SlidingWindowRidge
from resadapt.learning.step import GATE_REFUSED, GATE_SHRUNK, GATE_USED, ResidualStep

M, D = 3, 2
BACKENDS = ("numba", "numpy")


def make(backend="numba", window=40, ridge=1e-6, **kw):
    learner = SlidingWindowRidge(M, D, window=window, ridge=ridge, backend=backend)
    return ResidualStep(learner, M, D, backend=backend, **kw)


def drive(step, n, rng, a_true, b_true, u_scale=(1.0, 1.0, 1.0), burst=None, record=None):
    """n control steps, nominal model a_bar = I-like, zero b_bar; ``burst(i)``: an extra
    acceleration at step i (a push). Returns the last (a, b)."""
    a_bar = np.eye(D, M)
    b_bar = np.zeros(D)
    ydd = None
    out = None
    for i in range(n):
        out = step.update(ydd, a_bar, b_bar)
        if record is not None:
            record.append((out[0].copy(), out[1].copy(), step.excitation, step.innovation,
                           step.gate_state))
        u = rng.normal(0, 1, M) * np.asarray(u_scale)
        step.hold(u)
        ydd = a_true @ u + b_true
        if burst is not None:
            ydd = ydd + burst(i)
    return out


def truth(rng):
    return np.eye(D, M) + 0.3 * rng.normal(0, 1, (D, M)), 0.5 * rng.normal(0, 1, D)


@pytest.mark.parametrize("backend", BACKENDS)
def test_excitation_is_sigma_min_of_the_windows_centred_covariates(backend):
    rng = np.random.default_rng(1)
    step = make(backend)
    drive(step, 120, rng, *truth(rng), u_scale=(1.0, 0.2, 3.0))
    u, _ = step.learner.window_samples()
    expect = np.linalg.svd(u - u.mean(axis=0), compute_uv=False).min()
    assert step.excitation == pytest.approx(expect, rel=1e-9)
    assert step.gate_state == GATE_USED


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("warm_start", [0, 10])
def test_excitation_read_now_and_then_is_the_windows_sigma_min_and_never_steers(backend,
                                                                                 warm_start):
    """The excitation is computed when read: read every step, every 7th or never, the
    corrections are the same, and every read matches an SVD of the window's centred inputs
    (round-off relative to the largest singular value)."""
    rng_truth = np.random.default_rng(4)
    a_true, b_true = truth(rng_truth)
    runs = {}
    for every in (1, 7, None):
        step = make(backend, warm_start=warm_start)
        rng = np.random.default_rng(5)
        a_bar, b_bar, ydd = np.eye(D, M), np.zeros(D), None
        models, errors = [], []
        for i in range(150):
            a, b = step.update(ydd, a_bar, b_bar)
            models.append(np.r_[a.ravel(), b])
            if every is not None and i % every == 0 and step.ready:
                u, _ = step.learner.window_samples()
                sv = np.linalg.svd(u - u.mean(axis=0), compute_uv=False)
                errors.append(abs(step.excitation - sv.min()) / sv.max())
            u = rng.normal(0, 1, M) * np.array([1.0, 0.05, 2.0])
            step.hold(u)
            ydd = a_true @ u + b_true
        runs[every] = np.array(models)
        if every is not None:
            assert len(errors) > 10 and max(errors) < 1e-12
    np.testing.assert_array_equal(runs[1], runs[7])
    np.testing.assert_array_equal(runs[1], runs[None])


@pytest.mark.parametrize("backend", BACKENDS)
def test_only_a_certainly_definite_scatter_skips_the_eigendecomposition(backend):
    """With the floor at 0 the fit needs no eigenvalue of a window that is definite far beyond
    round-off; a singular or nearly singular one is not certified (the eigenvalues decide)."""
    from resadapt.learning import step as step_module

    rng = np.random.default_rng(6)
    x = rng.normal(size=(50, 4))
    cases = {"well conditioned": (x, True), "one input constant": (x * [1, 1, 0, 1], False),
             "condition 1e12": (x * [1, 1, 1e-6, 1], False), "zero": (0 * x, False)}
    for name, (u, expect) in cases.items():
        c = (u - u.mean(axis=0)).T @ (u - u.mean(axis=0))
        if backend == "numpy":
            got = step_module._np_certainly_definite(c)
        else:
            from resadapt.learning._step_kernels import certainly_definite

            got = certainly_definite(np.tril(c).ravel(), np.zeros(16), np.zeros(4), 4)
        assert bool(got) == expect, name


def test_excitation_is_nan_until_the_fit_is_used_and_innovation_nan_without_a_sample():
    rng = np.random.default_rng(2)
    step = make(window=40)
    rec = []
    drive(step, 60, rng, *truth(rng), record=rec)
    exc = np.array([r[2] for r in rec])
    assert np.isnan(exc[:40]).all() and np.isfinite(exc[42:]).all()
    assert np.isnan(rec[0][3]) and np.isfinite(rec[5][3])


def test_compiled_and_numpy_steps_agree_with_every_mechanism_on():
    kw = dict(gate=4.0, gate_hold=15, excitation_floor=0.3, warm_start=8)
    recs = []
    for backend in BACKENDS:
        rng = np.random.default_rng(3)
        a_true, b_true = truth(rng)
        rec = []
        drive(make(backend, **kw), 200, rng, a_true, b_true, u_scale=(1.0, 1.0, 0.01),
              burst=lambda i: 8.0 * (100 <= i < 110), record=rec)
        recs.append(rec)
    for r0, r1 in zip(*recs, strict=True):
        np.testing.assert_allclose(r0[0], r1[0], atol=1e-9)
        np.testing.assert_allclose(r0[1], r1[1], atol=1e-9)
        np.testing.assert_allclose(r0[2], r1[2], rtol=1e-7)
        assert r0[4] == r1[4]


@pytest.mark.parametrize("backend", BACKENDS)
def test_innovation_test_keeps_a_burst_out_of_the_window(backend):
    rng = np.random.default_rng(4)
    a_true, b_true = truth(rng)
    step = make(backend, gate=5.0, gate_hold=50)
    noise = np.random.default_rng(5)
    rec = []
    a, b = drive(step, 300, rng, a_true, b_true, record=rec,
                 burst=lambda i: noise.normal(0, 0.01, D) + 20.0 * (200 <= i < 220))
    assert step.gated == 20
    assert [r[4] for r in rec[201:221]] == [GATE_REFUSED] * 20
    # the fit after the burst is the fit of the plant, not of the push
    np.testing.assert_allclose(b, b_true, atol=0.05)
    np.testing.assert_allclose(a, a_true, atol=0.05)
    # with the gate off the burst is learned and the bias is off after it
    rng = np.random.default_rng(4)
    noise = np.random.default_rng(5)
    off = make(backend)
    rec = []
    drive(off, 225, rng, a_true, b_true, record=rec,
          burst=lambda i: noise.normal(0, 0.01, D) + 20.0 * (200 <= i < 220))
    assert off.gated == 0 and np.abs(rec[-1][1] - b_true).max() > 1.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_refused_samples_use_the_nominal_model_when_asked(backend):
    rng = np.random.default_rng(6)
    a_true, b_true = truth(rng)
    step = make(backend, gate=5.0, gate_nominal=True)
    noise = np.random.default_rng(7)
    rec = []
    drive(step, 230, rng, a_true, b_true, record=rec,
          burst=lambda i: noise.normal(0, 0.01, D) + 20.0 * (200 <= i < 220))
    for a, b, *_rest, gate in rec[201:221]:
        assert gate == GATE_REFUSED
        np.testing.assert_array_equal(a, np.eye(D, M))
        np.testing.assert_array_equal(b, np.zeros(D))
    assert np.abs(rec[-1][1]).max() > 0.1  # the correction is back after the burst


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_lasting_change_is_learned_after_the_hold(backend):
    rng = np.random.default_rng(8)
    a_true, b_true = truth(rng)
    step = make(backend, gate=5.0, gate_hold=30)
    noise = np.random.default_rng(9)
    a, b = drive(step, 400, rng, a_true, b_true,
                 burst=lambda i: noise.normal(0, 0.01, D) + 5.0 * (i >= 150))
    assert 30 <= step.gated < 60
    np.testing.assert_allclose(b, b_true + 5.0, atol=0.05)


@pytest.mark.parametrize("backend", BACKENDS)
def test_excitation_floor_shrinks_only_the_unexcited_direction(backend):
    rng = np.random.default_rng(10)
    a_true, b_true = truth(rng)
    # input 2 barely moves: its column of the weight is fitted on noise without the floor
    args = dict(u_scale=(1.0, 1.0, 1e-3))
    plain = make(backend)
    floored = make(backend, excitation_floor=0.1)
    a0, _ = drive(plain, 200, np.random.default_rng(11), a_true, b_true, **args)
    a1, b1 = drive(floored, 200, np.random.default_rng(11), a_true, b_true, **args)
    assert floored.gate_state == GATE_SHRUNK and floored.shrunk > 0 and plain.shrunk == 0
    np.testing.assert_allclose(a1[:, :2], a_true[:, :2], atol=1e-3)  # excited: as fitted
    np.testing.assert_allclose(a1[:, 2], np.eye(D, M)[:, 2], atol=1e-3)  # unexcited: no residual
    np.testing.assert_allclose(a0[:, 2], a_true[:, 2], rtol=0.1)  # (noise-free: fits it)
    # the bias absorbs the unexcited column's part of the mean (tiny here)
    np.testing.assert_allclose(b1, b_true, atol=0.05)


@pytest.mark.parametrize("backend", BACKENDS)
def test_warm_start_acts_from_the_first_samples(backend):
    rng = np.random.default_rng(12)
    a_true, b_true = truth(rng)
    late = make(backend, window=40)
    early = make(backend, window=40, ridge=30.0, warm_start=5)
    rec0, rec1 = [], []
    drive(late, 12, np.random.default_rng(13), a_true, b_true, record=rec0)
    drive(early, 12, np.random.default_rng(13), a_true, b_true, record=rec1)
    assert not late.ready and early.ready
    np.testing.assert_array_equal(rec0[-1][1], np.zeros(D))
    # the strong early prior keeps the weight small and puts the mean label in the bias
    assert np.abs(rec1[-1][0] - np.eye(D, M)).max() < 0.2
    assert np.abs(rec1[-1][1] - b_true).max() < 0.3
    assert [r[1].any() for r in rec1[:5]] == [False] * 5


def test_defaults_leave_the_step_unchanged():
    rng = np.random.default_rng(14)
    a_true, b_true = truth(rng)
    recs = []
    for kw in ({}, dict(gate=0.0, excitation_floor=0.0, warm_start=0)):
        rec = []
        drive(make(**kw), 150, np.random.default_rng(15), a_true, b_true, record=rec)
        recs.append(rec)
    for r0, r1 in zip(*recs, strict=True):
        np.testing.assert_array_equal(r0[0], r1[0])
        np.testing.assert_array_equal(r0[1], r1[1])


@pytest.mark.parametrize("kw", [dict(gate=-1), dict(gate=float("inf")), dict(gate_hold=0),
                                dict(excitation_floor=-0.1), dict(warm_start=1),
                                dict(warm_start=-2), dict(gate="x")])
def test_bad_settings_raise_config_error(kw):
    with pytest.raises(ConfigError):
        make(**kw)


def test_floor_and_warm_start_need_a_window_learner():
    with pytest.raises(ConfigError, match="sliding-window"):
        ResidualStep(RecursiveLeastSquares(M, D), M, D, excitation_floor=0.1)
    step = ResidualStep(RecursiveLeastSquares(M, D), M, D, gate=4.0)  # the test is generic
    rng = np.random.default_rng(16)
    drive(step, 50, rng, *truth(rng))
    assert np.isnan(step.excitation) and np.isfinite(step.innovation)
