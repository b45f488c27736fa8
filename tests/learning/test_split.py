"""SplitResidualStep: rows learned in groups, one gain check on the assembled model. Equal
settings give the single window; the compiled step equals its numpy twin sample by sample,
through skipped, refused and gated samples, floors and fallbacks; misuse raises."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.errors import ConfigError, ShapeError
from resadapt.learning import ResidualStep, SlidingWindowRidge, SplitResidualStep
from resadapt.learning.step import GATE_REFUSED, SymmetricGainCheck

M = D = 6
GROUPS = ((0, 1, 2, 4, 5), (3,))
A_BAR = np.diag([1 / 11.0] * 3 + [14.7, 4.4, 3.9])
B_BAR = np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0])
SCALE = 1.0 / np.array([30.0, 30.0, 30.0, 1.5, 1.5, 4.0])
ROLL_SCALE = 1.0 / np.array([30.0, 30.0, 30.0, 0.2, 1.5, 4.0])  # the roll moment in 0.2 N m


def step(rows, window=100, scale=SCALE, ridge=100.0, backend="numba", **kw):
    return ResidualStep(SlidingWindowRidge(M, rows, window=window, ridge=ridge, backend=backend),
                        M, D, learned_rows=rows, input_scale=scale, backend=backend, **kw)


def split(windows=(100, 100), scales=(SCALE, SCALE), check=0.0, floors=None, backend="auto",
          step_backend="numba", **kw):
    steps = [step(len(g), w, s, backend=step_backend, **kw)
             for g, w, s in zip(GROUPS, windows, scales, strict=True)]
    gain = None if check is None else SymmetricGainCheck(check)
    return SplitResidualStep(steps, GROUPS, gain_check=gain, floors=floors, backend=backend)


def samples(n=300, seed=1, roll_gain=4.65, events=False):
    """(u, a_bar, b_bar, ydd, fresh) of a linear plant around the nominal model; with
    ``events``: held readings, non-finite values in one row or all, and pushes."""
    rng = np.random.default_rng(seed)
    a_true = A_BAR + rng.normal(0.0, 0.02, (6, 6))
    a_true[3, 3] = roll_gain
    for t in range(n):
        u = rng.normal([0, 0, 110, 0, 0, 0], [15, 15, 15, 2, 3, 1])
        a_bar = A_BAR * (1.0 + 0.01 * np.sin(0.1 * t))  # the nominal model moves every step
        ydd = a_true @ u + B_BAR + rng.normal(0, 0.05, 6)
        fresh = True
        if events:
            if t % 37 == 5:
                fresh = False
            if t % 53 == 7:
                ydd[3] = np.nan
            if t % 71 == 9:
                ydd[:] = np.inf
            if 150 <= t < 154:
                ydd[1] += 400.0  # a push: the innovation test keeps it out
        yield u, a_bar, B_BAR, ydd, fresh


def drive(residual, data, record=None):
    """The control loop's order: the acceleration u caused is measured at the next step."""
    measured, fresh_now = None, True
    a = b = None
    for u, a_bar, b_bar, ydd, fresh in data:
        a, b = residual.update(measured, a_bar, b_bar, fresh_now)
        if record is not None:
            record.append(_state(residual))
        residual.hold(u)
        measured, fresh_now = ydd, fresh
    return np.array(a), np.array(b)


def _state(r):
    return (r.a.copy(), r.b.copy(), r.fallback, r.fallbacks, r.learned, r.refused, r.skipped,
            r.gated, r.shrunk, r.learned_now, r.rejected_samples, r.ready,
            tuple(r.diagnostics().items()), r.a_res().copy(), r.b_res().copy(),
            r.parameter_norms(), r.floor_fallback, r.floor_fallbacks)


def _same(x, y):
    if isinstance(x, np.ndarray):
        return np.array_equal(x, y, equal_nan=True)
    if isinstance(x, tuple):
        return len(x) == len(y) and all(_same(p, q) for p, q in zip(x, y, strict=True))
    return x == y or (x != x and y != y)  # NaN == NaN here


def test_groups_with_equal_settings_are_the_single_window():
    # innovation test off: each row of one window is its own ridge regression on the shared
    # covariates, so fitting the rows in groups changes nothing
    one = step(6, gain_check=SymmetricGainCheck(0.0))
    two = split()
    assert two.compiled
    data = list(samples())
    a1, b1 = drive(one, data)
    a2, b2 = drive(two, data)
    np.testing.assert_allclose(a2, a1, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b2, b1, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(two.a_res(), one.a_res(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(two.b_res(), one.b_res(), rtol=1e-12, atol=1e-12)
    assert (two.learned, two.refused, two.skipped) == (one.learned, one.refused, one.skipped)
    assert two.ready and one.ready


@pytest.mark.parametrize("kind", ["plain", "trust", "fallbacks", "floor"])
def test_compiled_step_is_its_numpy_twin(kind):
    """Sample by sample: the model, every counter, the channels, through held readings,
    non-finite rows, a push the innovation test keeps out, gain-check fallbacks and floors."""
    settings = {"plain": {}, "trust": {"gate": 3.0, "warm_start": 20},
                "fallbacks": {"check": 0.6}, "floor": {"floors": (0.0, 0.5)}}[kind]
    kw = dict(windows=(100, 250), scales=(SCALE, ROLL_SCALE), **settings)
    fused, twin = split(**kw), split(**kw, backend="numpy")
    assert fused.compiled and not twin.compiled
    data = list(samples(400, roll_gain=1.0 if kind == "floor" else 4.65, events=True))
    rec_fused, rec_twin = [], []
    drive(fused, data, rec_fused)
    drive(twin, data, rec_twin)
    for t, (x, y) in enumerate(zip(rec_fused, rec_twin, strict=True)):
        assert _same(x, y), f"step {t}: compiled {x} != numpy twin {y}"
    last = rec_fused[-1]
    assert fused.skipped > 0 and fused.refused > 0 and fused.learned > 300
    if kind == "trust":
        assert fused.gated > 0
        assert any(dict(s[12])["residual_gate"] == GATE_REFUSED for s in rec_fused)
    if kind == "fallbacks":
        assert 0 < fused.fallbacks < len(data)
    if kind == "floor":
        assert fused.floor_fallbacks[1] > 0 and fused.floor_fallbacks[0] == 0
        np.testing.assert_array_equal(last[0][3], data[-1][1][3])  # the roll row: nominal gain
    assert fused.rejected_samples == fused.refused + fused.skipped


def test_a_refused_row_refuses_the_sample_for_the_split():
    r = split()
    data = list(samples(50))
    drive(r, data)
    learned, refused = r.learned, r.refused
    ydd = data[-1][3].copy()
    ydd[3] = np.nan  # only the roll group's row
    r.update(ydd, A_BAR, B_BAR)
    assert r.steps[0].learned_now and not r.steps[1].learned_now
    assert (r.learned, r.refused) == (learned, refused + 1) and not r.learned_now


def test_the_floor_falls_back_its_group_only():
    data = list(samples(300, roll_gain=1.0))
    # a weak ridge on the roll moment: the roll group learns the plant's low roll gain
    free = split(scales=(SCALE, ROLL_SCALE))
    floored = split(scales=(SCALE, ROLL_SCALE), floors=(0.0, 0.25))
    a1, b1 = drive(free, data)
    a2, b2 = drive(floored, data)
    assert a1[3, 3] < 0.25 * data[-1][1][3, 3]  # the roll group learned a gain below the floor
    assert floored.floor_fallback == (False, True) and floored.floor_fallbacks[1] > 0
    np.testing.assert_array_equal(a2[3], data[-1][1][3])
    others = [0, 1, 2, 4, 5]
    np.testing.assert_array_equal(a2[others], a1[others])
    np.testing.assert_array_equal(b2[others], b1[others])
    u = data[-2][0]  # the fallback row predicts what the learned row did at the held input
    np.testing.assert_allclose(a2[3] @ u + b2[3], a1[3] @ u + b1[3], rtol=1e-12)


def test_a_failed_check_uses_the_nominal_gain_with_the_assembled_offset():
    data = list(samples(200))
    r = split(check=0.9)
    drive(r, data[:-1])
    a_bar = data[-1][1]
    a, b = r.update(data[-2][3], a_bar, B_BAR)
    assert r.fallback
    np.testing.assert_array_equal(a, a_bar)
    a_fit = a_bar + r.a_res()
    u = r.u_held
    np.testing.assert_allclose(b, B_BAR + r.b_res() + (a_fit - a_bar) @ u, rtol=1e-9,
                               atol=1e-9)


@pytest.mark.parametrize("backend", ["auto", "numpy"])
def test_wrong_shapes_raise(backend):
    r = split(backend=backend)
    drive(r, list(samples(5)))
    for ydd, a_bar, b_bar in ((np.ones(5), A_BAR, B_BAR), (np.ones(6), A_BAR[:5], B_BAR),
                              (np.ones(6), A_BAR, B_BAR[:5])):
        with pytest.raises(ShapeError):
            r.update(ydd, a_bar, b_bar)


def test_lists_are_accepted():
    r, s = split(), split()
    data = list(samples(30))
    drive(r, data)
    drive(s, data)
    a1, b1 = r.update(list(data[-1][3]), A_BAR.tolist(), list(B_BAR))
    a2, b2 = s.update(data[-1][3], A_BAR, B_BAR)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(b1, b2)


@pytest.mark.parametrize("groups,match", [
    (((0, 1, 2, 3, 4), (3,)), "groups 0 and 1"),
    (((0, 1, 2, 4), (3,)), "in no group"),
    (((0, 1, 2, 4, 6), (3,)), "outside"),
    (((0, 1, 2, 4, 5), ()), "empty"),
])
def test_groups_must_partition_the_rows(groups, match):
    steps = [step(5), step(max(len(groups[1]), 1))]
    with pytest.raises(ConfigError, match=match):
        SplitResidualStep(steps, groups)


@pytest.mark.parametrize("make,match", [
    (lambda: SplitResidualStep([step(5)], GROUPS), "one ResidualStep per group"),
    (lambda: SplitResidualStep([step(5), step(2)], GROUPS), "learns 2 rows"),
    (lambda: SplitResidualStep(
        [step(5), step(1, gain_check=SymmetricGainCheck())], GROUPS), "gain check"),
    (lambda: SplitResidualStep([step(5), step(1, input_lag=1.0)], GROUPS), "input_lag"),
    (lambda: SplitResidualStep([step(5), step(1)], GROUPS, floors=(0.1,)), "one ratio"),
    (lambda: SplitResidualStep([step(5), step(1)], GROUPS, floors=(0.0, -1.0)), "floors"),
    (lambda: SplitResidualStep([step(5), "roll"], GROUPS), "ResidualStep"),
])
def test_misuse_raises_config_error(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def test_a_step_used_twice_raises():
    s = step(3)
    with pytest.raises(ConfigError, match="own ResidualStep"):
        SplitResidualStep([s, s], ((0, 1, 2), (3, 4, 5)))


def test_a_swapped_learner_is_followed():
    """set_learner on a group's step: the split's compiled call uses the new learner."""
    data = list(samples(120))
    r, s = split(), split()
    drive(r, data[:60])
    drive(s, data[:60])
    for res in (r, s):
        res.steps[1].set_learner(SlidingWindowRidge(M, 1, window=30, ridge=100.0))
    s.steps[1]._fused = None  # the twin of the swapped group: its own update in Python
    rec_r, rec_s = [], []
    drive(r, data[60:], rec_r)
    drive(s, data[60:], rec_s)
    assert r.compiled and r.steps[1].learner.n_samples == s.steps[1].learner.n_samples > 0
    for x, y in zip(rec_r, rec_s, strict=True):
        assert _same(x[:2], y[:2])


def test_learn_then_correct_is_update():
    """The two-call form (what a controller with its own order, or the diagnose recorder,
    uses) gives the compiled update's numbers and counters."""
    one, two = split(check=0.6), split(check=0.6)
    data = list(samples(200, events=True))
    measured, fresh_now = None, True
    for u, a_bar, b_bar, ydd, fresh in data:
        a1, b1 = one.update(measured, a_bar, b_bar, fresh_now)
        two.learn(measured, fresh_now)
        a2, b2 = two.correct(a_bar, b_bar)
        np.testing.assert_array_equal(a1, a2)
        np.testing.assert_array_equal(b1, b2)
        one.hold(u)
        two.hold(u)
        measured, fresh_now = ydd, fresh
    counters = ("learned", "refused", "skipped", "gated", "fallbacks")
    assert [getattr(one, c) for c in counters] == [getattr(two, c) for c in counters]
    assert one.fallbacks > 0 and one.skipped > 0


def test_reset_forgets_everything():
    data = list(samples(120, events=True))
    used, fresh = split(floors=(0.0, 0.5)), split(floors=(0.0, 0.5))
    drive(used, data)
    used.reset()
    assert (used.learned, used.fallbacks, used.floor_fallbacks) == (0, 0, (0, 0))
    rec_used, rec_fresh = [], []
    drive(used, data, rec_used)
    drive(fresh, data, rec_fresh)
    for x, y in zip(rec_used, rec_fresh, strict=True):
        assert _same(x, y)
