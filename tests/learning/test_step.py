"""ResidualStep: the per-step loop (hold, learn, correct, gain check, fallback, counters)."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ConfigError, ShapeError
from resadapt.learning import RecursiveLeastSquares, SlidingWindowRidge
from resadapt.learning.robust import ClippedLabels
from resadapt.learning.step import (
    HurwitzGainCheck,
    MovingAverage,
    ResidualStep,
    SymmetricGainCheck,
)

M, D = 3, 2
BACKENDS = ("numba", "numpy")


def plant(rng, d=D, m=M):
    """A nominal (a_bar, b_bar) and the true (a, b), off by a fixed residual."""
    a_bar = rng.normal(0, 1, (d, m))
    b_bar = rng.normal(0, 1, d)
    return a_bar, b_bar, a_bar + 0.3 * rng.normal(0, 1, (d, m)), b_bar + 0.5 * rng.normal(0, 1, d)


def make(backend="numba", window=20, **kw):
    learner = SlidingWindowRidge(M, kw.pop("rows", D), window=window, ridge=1e-9, backend=backend)
    return ResidualStep(learner, M, D, backend=backend, **kw)


def run_loop(step, rng, a_bar, b_bar, a_true, b_true, n, ydd_of=None, use_update=False):
    """n control steps on a plant with constant true terms; returns the last (a, b).

    ``use_update``: one ``update`` call per step instead of ``learn`` then ``correct``."""
    ydd_of = ydd_of or (lambda u: a_true @ u + b_true)
    ydd = None
    for _ in range(n):
        if use_update:
            a, b = step.update(ydd, a_bar, b_bar)
        else:
            step.learn(ydd)
            a, b = step.correct(a_bar, b_bar)
        u = rng.normal(0, 1, M)
        step.hold(u)
        ydd = ydd_of(u)
    if use_update:
        return step.update(ydd, a_bar, b_bar)
    step.learn(ydd)
    return step.correct(a_bar, b_bar)


@pytest.mark.parametrize("backend", BACKENDS)
def test_learns_the_residual_and_is_nominal_until_ready(backend):
    rng = np.random.default_rng(0)
    a_bar, b_bar, a_true, b_true = plant(rng)
    step = make(backend)
    ydd = None
    for t in range(21):
        step.learn(ydd)
        a, b = step.correct(a_bar, b_bar)
        if t < 20:  # fewer than k = 20 samples learned: the nominal terms exactly
            assert not step.ready
            np.testing.assert_array_equal(a, a_bar)
            np.testing.assert_array_equal(b, b_bar)
        u = rng.normal(0, 1, M)
        step.hold(u)
        ydd = a_true @ u + b_true
    step.learn(ydd)
    a, b = step.correct(a_bar, b_bar)
    np.testing.assert_allclose(a, a_true, atol=1e-6)
    np.testing.assert_allclose(b, b_true, atol=1e-6)
    np.testing.assert_allclose(step.a_res(), a_true - a_bar, atol=1e-6)
    assert step.learned == 21 and step.rejected_samples == 0 and step.fallbacks == 0


def test_label_pairs_each_input_with_the_nominal_terms_of_its_own_step():
    """a_bar, b_bar change every step: the sample keeps those that were in force with u."""
    rng = np.random.default_rng(1)
    a_res, b_res = rng.normal(0, 1, (D, M)), rng.normal(0, 1, D)
    step = make(window=10)
    ydd = None
    for _ in range(12):
        step.learn(ydd)
        a_bar, b_bar = rng.normal(0, 1, (D, M)), rng.normal(0, 1, D)
        step.correct(a_bar, b_bar)
        u = rng.normal(0, 1, M)
        step.hold(u)
        ydd = (a_bar + a_res) @ u + b_bar + b_res
    step.learn(ydd)
    np.testing.assert_allclose(step.weight, a_res, atol=1e-6)
    np.testing.assert_allclose(step.bias, b_res, atol=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("which", ["u", "ydd", "a_bar", "a_bar_times_zero_input", "b_bar"])
def test_non_finite_samples_are_refused_and_change_nothing(backend, which):
    rng = np.random.default_rng(2)
    a_bar, b_bar, a_true, b_true = plant(rng)
    step = make(backend, window=5)
    run_loop(step, rng, a_bar, b_bar, a_true, b_true, 7)
    state = step.learner._f.copy()
    a_in, b_in, u = a_bar.copy(), b_bar.copy(), rng.normal(0, 1, M)
    if which == "a_bar_times_zero_input":
        u[1] = 0.0
        a_in[0, 1] = np.inf  # inf * 0 must not slip through the product
    elif which in ("a_bar", "b_bar", "u"):
        {"a_bar": a_in, "b_bar": b_in, "u": u}[which].flat[0] = np.nan
    step.correct(a_in, b_in)
    step.hold(u)
    ydd = a_true @ np.nan_to_num(u) + b_true
    if which == "ydd":
        ydd[0] = np.nan
    assert step.learn(ydd) is False
    assert step.refused == 1 and step.rejected_samples == 1
    np.testing.assert_array_equal(step.learner._f, state)


def test_held_readings_skip_the_labels_that_span_them():
    rng = np.random.default_rng(3)
    a_bar, b_bar, a_true, b_true = plant(rng)
    step = make(window=5)
    run_loop(step, rng, a_bar, b_bar, a_true, b_true, 3)
    learned = step.learned
    assert step.learn(np.zeros(D), fresh=False) is False  # this reading is held
    step.hold(np.ones(M))
    assert step.learn(np.zeros(D), fresh=True) is False  # differenced across the held one
    step.hold(np.ones(M))
    assert step.learn(a_true @ np.ones(M) + b_true, fresh=True)
    assert (step.skipped, step.learned) == (2, learned + 1)
    # dropped on purpose (e.g. after an impact) or without an estimate: not counted
    step.hold(np.ones(M))
    assert step.learn(np.zeros(D), usable=False) is False
    step.hold(np.ones(M))
    assert step.learn(None) is False
    assert step.skipped == 2 and step.refused == 0


def test_nothing_is_learned_before_a_sample_is_held():
    step = make()
    assert step.learn(np.zeros(D)) is False
    assert step.learned == step.rejected_samples == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_failed_gain_check_uses_nominal_gain_with_the_corrected_value_as_offset(backend):
    rng = np.random.default_rng(4)
    a_bar, b_bar, a_true, b_true = plant(rng)
    calls = []

    def refuse(a_nominal, a):
        calls.append((a_nominal.copy(), a.copy()))
        return False

    step = make(backend, gain_check=refuse)
    a, b = run_loop(step, rng, a_bar, b_bar, a_true, b_true, 25)
    u_held = step.u_held.copy()
    np.testing.assert_array_equal(a, a_bar)
    np.testing.assert_allclose(b, b_bar + step.a_res() @ u_held + step.b_res(), atol=1e-12)
    # the check saw the nominal and the corrected gain of this step
    np.testing.assert_array_equal(calls[-1][0], a_bar)
    np.testing.assert_allclose(calls[-1][1], a_bar + step.a_res(), atol=1e-12)
    assert step.fallback and step.fallbacks == 26  # every correct() of the run


def test_learned_rows_and_input_scale():
    """Only the first rows learn; the learner works in scaled inputs, a_res in model units."""
    rng = np.random.default_rng(5)
    d, m, r = 4, 3, 2
    a_bar, b_bar = rng.normal(0, 1, (d, m)), rng.normal(0, 1, d)
    a_res = np.zeros((d, m))
    a_res[:r] = rng.normal(0, 1, (r, m))
    b_res = np.zeros(d)
    b_res[:r] = rng.normal(0, 1, r)
    scale = np.array([0.1, 2.0, 30.0])
    step = ResidualStep(SlidingWindowRidge(m, r, window=30, ridge=1e-9), m, d, learned_rows=r,
                        input_scale=scale)
    ydd = None
    for _ in range(40):
        step.learn(ydd)
        step.correct(a_bar, b_bar)
        u = rng.normal(0, 1, m)
        step.hold(u)
        ydd = (a_bar + a_res) @ u + b_bar + b_res
        ydd[r:] += 5.0  # what the unlearned rows get wrong stays wrong
    step.learn(ydd)
    a, b = step.correct(a_bar, b_bar)
    np.testing.assert_allclose(a, a_bar + a_res, atol=1e-6)
    np.testing.assert_allclose(b, b_bar + b_res, atol=1e-6)
    np.testing.assert_allclose(step.weight, a_res[:r] / scale, atol=1e-6)


def test_label_average_matches_an_averaged_acceleration():
    """ydd measured as the mean over the last n steps: covariate and prediction averaged too."""
    rng = np.random.default_rng(6)
    a_bar, b_bar, a_true, b_true = plant(rng)
    n = 4
    step = make(window=20, label_average=n)
    history: list[np.ndarray] = []
    ydd = None
    for _ in range(40):
        step.learn(ydd)
        a_bar_t = a_bar + 0.1 * rng.normal(0, 1, (D, M))
        step.correct(a_bar_t, b_bar)
        u = rng.normal(0, 1, M)
        step.hold(u)
        history.append((a_bar_t - a_bar + a_true) @ u + b_true)
        ydd = np.mean(history[-n:], axis=0)
    step.learn(ydd)
    np.testing.assert_allclose(step.a_res(), a_true - a_bar, atol=1e-6)
    np.testing.assert_allclose(step.b_res(), b_true - b_bar, atol=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_sample_filter_keeps_a_constant_residual_exact(backend):
    rng = np.random.default_rng(7)
    a_bar, b_bar, a_true, b_true = plant(rng)
    step = make(backend, window=20, filter_alpha=0.3)
    a, b = run_loop(step, rng, a_bar, b_bar, a_true, b_true, 40)
    np.testing.assert_allclose(a, a_true, atol=1e-6)
    np.testing.assert_allclose(b, b_true, atol=1e-6)
    step.restart_filter()
    u = rng.normal(0, 1, M)
    step.correct(a_bar, b_bar)
    step.hold(u)
    step.learn(a_true @ u + b_true)
    np.testing.assert_allclose(step.covariate, u)  # restarted: the raw sample


def test_backends_agree():
    rng_a, rng_b = np.random.default_rng(8), np.random.default_rng(8)
    plant_terms = plant(np.random.default_rng(9))
    check = SymmetricGainCheck(0.0)
    steps = [ResidualStep(SlidingWindowRidge(M, D, window=10, backend=be), M, D, backend=be,
                          filter_alpha=0.5, input_scale=[1.0, 2.0, 3.0],
                          gain_check=lambda a0, a: check(a0[:, :D], a[:, :D]))
             for be in BACKENDS]
    a1, b1 = run_loop(steps[0], rng_a, *plant_terms, 50)
    a2, b2 = run_loop(steps[1], rng_b, *plant_terms, 50)
    np.testing.assert_allclose(a1, a2, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b1, b2, rtol=1e-9, atol=1e-12)
    assert steps[0].fallbacks == steps[1].fallbacks


def test_permute_held_input_and_set_learner():
    step = make()
    step.correct(np.zeros((D, M)), np.zeros(D))
    step.hold(np.array([1.0, 2.0, 3.0]))
    step.permute_held_input([2, 0, 1])
    np.testing.assert_array_equal(step.u_held, [3.0, 1.0, 2.0])
    other = SlidingWindowRidge(M, D, window=7)
    step.set_learner(other)
    assert step.learner is other
    with pytest.raises(ConfigError):
        step.set_learner(SlidingWindowRidge(M + 1, D))


@pytest.mark.parametrize("learner", [
    RecursiveLeastSquares(M, D, forgetting=1.0, ridge=1e-9),
    ClippedLabels(SlidingWindowRidge(M, D, window=30, ridge=1e-9)),
], ids=["rls", "clipped-window"])
def test_any_learner_with_the_protocol(learner):
    rng = np.random.default_rng(10)
    a_bar, b_bar, a_true, b_true = plant(rng)
    step = ResidualStep(learner, M, D)
    a, b = run_loop(step, rng, a_bar, b_bar, a_true, b_true, 40)
    np.testing.assert_allclose(a, a_true, atol=1e-4)
    step.reset()
    assert step.learned == 0 and not step.weight.any()


def test_misuse_raises():
    with pytest.raises(ConfigError):
        ResidualStep(SlidingWindowRidge(M, D), M, D, learned_rows=D + 1)
    with pytest.raises(ConfigError):
        ResidualStep(SlidingWindowRidge(M, D), M, D, filter_alpha=0.0)
    with pytest.raises(ConfigError):
        ResidualStep(SlidingWindowRidge(M, D), M, D, input_scale=[1.0, 0.0, 1.0])
    step = make()
    with pytest.raises(ShapeError):
        step.correct(np.zeros((M, D)), np.zeros(D))


@pytest.mark.parametrize("backend", BACKENDS)
def test_symmetric_gain_check_is_the_normalized_test(backend):
    """sym(a - r a_bar) > 0 iff sym(S a S) > r I with S = a_bar^(-1/2) (a congruence)."""
    rng = np.random.default_rng(11)
    agree = 0
    for _ in range(300):
        q = rng.normal(0, 1, (4, 4))
        a_bar = q @ q.T + 0.1 * np.eye(4)
        a = a_bar + rng.normal(0, 0.8, (4, 4)) * np.sqrt(np.diag(a_bar))[None, :]
        r = rng.uniform(-0.5, 0.5)
        w, v = np.linalg.eigh(a_bar)
        s = v @ np.diag(w ** -0.5) @ v.T
        sas = s @ a @ s
        expected = np.linalg.eigvalsh(0.5 * (sas + sas.T)).min() > r
        assert SymmetricGainCheck(r, backend=backend)(a_bar, a) == expected
        agree += expected
    assert 30 < agree < 270  # both outcomes exercised
    assert SymmetricGainCheck(-np.inf, backend=backend)(np.eye(2), -np.eye(2))
    assert not SymmetricGainCheck(0.0, backend=backend)(np.eye(2), np.full((2, 2), np.nan))


def test_moving_average():
    avg = MovingAverage(2, 3)
    xs = np.arange(20.0).reshape(10, 2)
    for i, x in enumerate(xs):
        np.testing.assert_allclose(avg.push(x), xs[max(0, i - 2):i + 1].mean(axis=0))


def test_fused_and_generic_learning_agree():
    """A compiled window is labelled and advanced in one kernel; a wrapped one generically."""
    rng_a, rng_b = np.random.default_rng(12), np.random.default_rng(12)
    terms = plant(np.random.default_rng(13))
    fused = make("numba", window=15, filter_alpha=0.7)
    generic = ResidualStep(ClippedLabels(SlidingWindowRidge(M, D, window=15, ridge=1e-9),
                                         clip=1e9), M, D, filter_alpha=0.7)
    assert fused._fused is not None and generic._fused is None
    a1, b1 = run_loop(fused, rng_a, *terms, 40, use_update=True)
    a2, b2 = run_loop(generic, rng_b, *terms, 40, use_update=True)
    np.testing.assert_allclose(a1, a2, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b1, b2, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("check", [None, "symmetric", "hurwitz", "custom"])
@pytest.mark.parametrize("filter_alpha", [1.0, 0.6])
def test_update_is_learn_then_correct(check, filter_alpha):
    """The one-call update (fused for a compiled window) equals learn + correct, step by step,
    including skipped, dropped and refused samples and gain-check fallbacks."""
    d = m = 4
    checks = {None: lambda: None, "symmetric": lambda: SymmetricGainCheck(0.5),
              "hurwitz": lambda: HurwitzGainCheck(0.5),
              "custom": lambda: (lambda a0, a: bool(np.abs(a - a0).max() < 1.0))}
    steps = [ResidualStep(SlidingWindowRidge(m, d, window=12, ridge=1e-6), m, d,
                          gain_check=checks[check](), filter_alpha=filter_alpha)
             for _ in range(2)]
    rng = np.random.default_rng(14)
    a_res = 2.0 * rng.normal(0, 1, (d, m))
    ydd = None
    for t in range(120):
        a_bar = np.eye(d) + 0.2 * rng.normal(0, 1, (d, m))
        b_bar = rng.normal(0, 1, d)
        fresh, usable = t % 17 != 5, t % 23 != 7
        if t == 60:
            ydd = ydd.copy()
            ydd[1] = np.nan  # refused
        a1, b1 = steps[0].update(ydd, a_bar, b_bar, fresh, usable)
        steps[1].learn(ydd, fresh, usable)
        a2, b2 = steps[1].correct(a_bar, b_bar)
        np.testing.assert_allclose(a1, a2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b1, b2, rtol=1e-12, atol=1e-12)
        assert steps[0].fallback == steps[1].fallback
        assert steps[0].learned_now == steps[1].learned_now
        u = rng.normal(0, 2, m)
        for s in steps:
            s.hold(u)
        ydd = (a_bar + a_res) @ u + b_bar + 0.3
    counts = [(s.learned, s.refused, s.skipped, s.fallbacks) for s in steps]
    assert counts[0] == counts[1]
    assert counts[0][1] == 1 and counts[0][2] > 0
    if check is not None:
        assert counts[0][3] > 0  # the checks were exercised


@pytest.mark.parametrize("backend", BACKENDS)
def test_hurwitz_gain_check_is_the_eigenvalue_test(backend):
    rng = np.random.default_rng(15)
    agree = 0
    for n in (4, 4, 4, 3, 6):
        for _ in range(100):
            a_bar = rng.normal(0, 1, (n, n)) + 2 * np.eye(n)
            a = a_bar @ (np.eye(n) + rng.normal(0, 0.6, (n, n)))
            r = rng.uniform(-0.3, 0.3)
            expected = np.linalg.eigvals(np.linalg.solve(a_bar, a)).real.min() > r
            assert HurwitzGainCheck(r, backend=backend)(a_bar, a) == expected
            agree += expected
    assert 50 < agree < 450
    assert not HurwitzGainCheck(0.0, backend=backend)(np.zeros((4, 4)), np.eye(4))


def test_compiled_update_handle_is_the_update():
    """A robot's own compiled step can make the step's update: ``begin_update`` then the
    kernel from ``compiled_update`` give the same model, bit for bit, as ``update``."""
    d = m = 4
    steps = [ResidualStep(SlidingWindowRidge(m, d, window=12, ridge=1e-6), m, d,
                          gain_check=SymmetricGainCheck(0.5)) for _ in range(2)]
    generic = ResidualStep(ClippedLabels(SlidingWindowRidge(m, d, window=12), clip=1e9), m, d)
    assert generic.compiled_update() is None
    kernel, ws, f, s = steps[1].compiled_update()
    rng = np.random.default_rng(15)
    ydd = None
    for t in range(80):
        a_bar = np.eye(d) + 0.2 * rng.normal(0, 1, (d, m))
        b_bar = rng.normal(0, 1, d)
        fresh, usable = t % 13 != 4, t % 19 != 6
        a1, b1 = steps[0].update(ydd, a_bar, b_bar, fresh, usable)
        label = steps[1].begin_update(ydd, fresh, usable)
        assert kernel(label, a_bar, b_bar, ws, f, s) >= 0
        np.testing.assert_array_equal(a1, steps[1].a)
        np.testing.assert_array_equal(b1, steps[1].b)
        u = rng.normal(0, 2, m)
        for st in steps:
            st.hold(u)
        ydd = 1.5 * a_bar @ u + b_bar
    assert steps[0].learned == steps[1].learned > 0
    assert steps[0].skipped == steps[1].skipped > 0


def _in_place_and_fresh_arrays(steps, n, rng, swap_at=None):
    """Drive steps[0] with the caller's own arrays filled in place (a controller's buffers:
    bound after two calls) and steps[1] with new arrays every step; assert they agree bit for
    bit, step by step. ``swap_at``: from that step on steps[0] gets other buffers."""
    d, m = 4, 4
    bufs = [(np.zeros(d), np.zeros((d, m)), np.zeros(d)) for _ in range(2)]
    a_res = 2.0 * rng.normal(0, 1, (d, m))
    have = False
    for t in range(n):
        a_bar = np.eye(d) + 0.2 * rng.normal(0, 1, (d, m))
        b_bar = rng.normal(0, 1, d)
        ydd, ab, bb = bufs[int(swap_at is not None and t >= swap_at)]
        ab[:] = a_bar
        bb[:] = b_bar
        fresh, usable = t % 17 != 5, t % 23 != 7
        if t == 60:
            ydd[1] = np.nan  # refused
        a1, b1 = steps[0].update(ydd if have else None, ab, bb, fresh, usable)
        a2, b2 = steps[1].update(ydd.copy() if have else None, a_bar.copy(), b_bar.copy(),
                                 fresh, usable)
        np.testing.assert_array_equal(a1, a2)
        np.testing.assert_array_equal(b1, b2)
        np.testing.assert_array_equal(steps[0]._ws, steps[1]._ws)
        u = rng.normal(0, 2, m)
        for s in steps:
            s.hold(u)
        have = True
        ydd[:] = (a_bar + a_res) @ u + b_bar + 0.3
        for bd, _, _ in bufs:
            bd[:] = ydd
    return bufs


@pytest.mark.parametrize("check", [None, "symmetric", "hurwitz"])
def test_update_with_the_callers_own_buffers_is_bit_identical(check):
    """A caller that passes the same arrays every step (filled in place) is served through
    the step's address table, one argument per call; the numbers are those of passing new
    arrays every step, bit for bit, through refusals, skips, drops, fallbacks and the trust
    options; other buffers are bound afresh."""
    checks = {None: lambda: None, "symmetric": lambda: SymmetricGainCheck(0.5),
              "hurwitz": lambda: HurwitzGainCheck(0.5)}
    steps = [ResidualStep(SlidingWindowRidge(4, 4, window=12, ridge=1e-6), 4, 4,
                          gain_check=checks[check](), gate=3.0, warm_start=4,
                          excitation_floor=0.05, filter_alpha=0.7) for _ in range(2)]
    bufs = _in_place_and_fresh_arrays(steps, 120, np.random.default_rng(21), swap_at=80)
    assert all(x is y for x, y in zip(steps[0]._bound, bufs[1], strict=True))  # in use now
    assert steps[1]._bound is None
    counts = [(s.learned, s.refused, s.skipped, s.fallbacks, s.gated) for s in steps]
    assert counts[0] == counts[1] and counts[0][0] > 0 and counts[0][1] == 1


def test_binding_needs_float64_contiguous_arrays_and_a_new_learner_unbinds():
    step = ResidualStep(SlidingWindowRidge(2, 2, window=5), 2, 2)
    ydd, a_bar, b_bar = np.zeros(2), np.eye(2), np.zeros(2)
    wide = np.zeros((2, 4))
    for _ in range(3):
        step.update(ydd, wide[:, ::2], b_bar)  # a strided view: converted, never bound
    assert step._bound is None
    for _ in range(3):
        step.update(ydd, a_bar, b_bar)
    assert step._bound is not None
    step.set_learner(SlidingWindowRidge(2, 2, window=5))
    assert step._bound is None
    with pytest.raises(ShapeError):
        step.update(np.zeros(1), a_bar, b_bar)
