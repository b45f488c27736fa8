"""The residual step's argument contract: wrong shapes raise ShapeError before anything changes;
array-likes give what float64 arrays give; both backends and the split behave alike."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from resadapt.errors import ShapeError
from resadapt.learning import SlidingWindowRidge
from resadapt.learning.checks import check_residual_step
from resadapt.learning.split import SplitResidualStep
from resadapt.learning.step import ResidualStep, SymmetricGainCheck

BACKENDS = ("numba", "numpy")


def step(backend="numba", m=3, d=2, window=15, **kw):
    return ResidualStep(SlidingWindowRidge(m, kw.pop("rows", d), window=window,
                                           backend=backend), m, d, backend=backend, **kw)


def split(backend="numba"):
    groups = [(0, 2), (1,)]
    steps = [ResidualStep(SlidingWindowRidge(3, len(g), window=15, backend=backend), 3, 3,
                          learned_rows=len(g), backend=backend) for g in groups]
    return SplitResidualStep(steps, groups, gain_check=SymmetricGainCheck(0.0), backend=backend)


CONFIGS = {
    "plain": {},
    "rows": {"rows": 1, "learned_rows": 1},
    "lag": {"input_lag": 1.5},
    "average": {"label_average": 3},
    "filter": {"filter_alpha": 0.5},
    "check": {"d": 3, "gain_check": SymmetricGainCheck(0.0)},
    "external-check": {"d": 3, "gain_check": lambda a_bar, a: bool(np.trace(a) > 0.0)},
    "trust": {"excitation_floor": 0.05, "warm_start": 5, "gate": 3.0},
    "one-input": {"m": 1, "d": 1},
}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("config", sorted(CONFIGS))
def test_the_contract_holds(config, backend):
    kw = dict(CONFIGS[config])
    assert check_residual_step(lambda: step(backend, **kw)) is None


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_split_keeps_the_contract(backend):
    assert split(backend).compiled == (backend == "numba")
    assert check_residual_step(lambda: split(backend)) is None


def _driven(backend="numba", n=3):
    r = step(backend, m=2, d=2, window=10)
    a, b = np.eye(2), np.zeros(2)
    for i in range(n):
        r.update(np.ones(2) * i, a, b)
        r.hold(np.ones(2))
    return r


def _state(r):
    return (r.learned, r.refused, r.skipped, r.fallbacks, r.gated, r.u_held.tolist(),
            r.a_res().tolist(), r.b_res().tolist(), r.a.tolist(), r.b.tolist())


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_reported_misuse(backend):
    """A list label is a label; a (3,) label for d = 2 is an error that consumes nothing: the
    held sample is still learned by the next update."""
    r, twin = _driven(backend), _driven(backend)
    a, b = np.eye(2), np.zeros(2)
    np.testing.assert_array_equal(r.update([1.0, 2.0], a, b)[1],
                                  twin.update(np.array([1.0, 2.0]), a, b)[1])
    r.hold(np.ones(2))
    twin.hold(np.ones(2))
    before = _state(r)
    with pytest.raises(ShapeError, match=r"update: ydd must have shape \(2,\), got \(3,\)"):
        r.update(np.ones(3), a, b)
    assert _state(r) == before
    learned = twin.learned
    r.update(np.ones(2), a, b)
    twin.update(np.ones(2), a, b)
    assert _state(r) == _state(twin) and r.learned == learned + 1


def test_a_bound_step_stays_bound_through_a_misuse():
    r, twin = _driven(), _driven()
    y, a, b = np.zeros(2), np.eye(2), np.zeros(2)
    for s in (r, twin):
        for _ in range(2):
            s.update(y, a, b)
            s.hold(np.ones(2))
    bound = r._bound
    assert bound is not None and bound[0] is y
    with pytest.raises(ShapeError):
        r.update(np.zeros(3), a, b)
    with pytest.raises(ShapeError):
        r.update(y, a, np.zeros((2, 1)))
    assert r._bound is bound
    y[:] = [0.5, -1.0]
    np.testing.assert_array_equal(r.update(y, a, b)[1], twin.update(y, a, b)[1])
    assert _state(r) == _state(twin)


@pytest.mark.parametrize("backend", BACKENDS)
def test_begin_update_checks_before_it_records(backend):
    r, twin = _driven(backend), _driven(backend)
    with pytest.raises(ShapeError, match=r"begin_update: ydd must have shape \(2,\), got \(1, 2\)"):
        r.begin_update(np.ones((1, 2)))
    assert r._pending == twin._pending == 1
    label = r.begin_update([1.0, 2.0])
    assert label.dtype == np.float64 and label.flags.c_contiguous and label.shape == (2,)


def test_both_backends_say_the_same():
    """The same misuse gives the same message, whichever backend runs the step."""
    calls = [lambda r: r.update(np.ones(3), np.eye(2), np.zeros(2)),
             lambda r: r.update(np.ones(2), np.eye(3), np.zeros(2)),
             lambda r: r.update(np.ones(2), np.eye(2), "ab"),
             lambda r: r.learn(np.ones((2, 1))),
             lambda r: r.correct(np.eye(2), np.zeros(3)),
             lambda r: r.hold(np.ones(3)),
             lambda r: r.hold(1.0),
             lambda r: r.begin_update(np.ones(1))]
    for call in calls:
        messages = []
        for backend in BACKENDS:
            with pytest.raises(ShapeError) as info:
                call(_driven(backend))
            messages.append(str(info.value))
        assert messages[0] == messages[1]


def test_non_finite_labels_are_still_refused_not_errors():
    for backend in BACKENDS:
        r = _driven(backend)
        refused = r.refused
        r.update([np.nan, 1.0], np.eye(2), np.zeros(2))
        assert r.refused == refused + 1


SHAPES = st.lists(st.integers(1, 4), min_size=0, max_size=3).map(tuple)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(ydd=SHAPES, a_bar=SHAPES, b_bar=SHAPES, u=SHAPES, backend=st.sampled_from(BACKENDS))
def test_any_shape_is_taken_or_refused_without_a_trace(ydd, a_bar, b_bar, u, backend):
    """m = 3, d = 2: the exact shapes run as the twin does; any other raises ShapeError and
    leaves the step as it was."""
    r, twin = _driven_32(backend), _driven_32(backend)
    args = (np.full(ydd, 0.5), np.full(a_bar, 0.25), np.full(b_bar, -1.0))
    good = (ydd, a_bar, b_bar) == ((2,), (2, 3), (2,))
    before = _state(r)
    if good:
        np.testing.assert_array_equal(r.update(*args)[1], twin.update(*args)[1])
    else:
        with pytest.raises(ShapeError):
            r.update(*args)
        assert _state(r) == before
    before = _state(r)
    if u == (3,):
        r.hold(np.full(u, 0.3))
        twin.hold(np.full(u, 0.3))
    else:
        with pytest.raises(ShapeError):
            r.hold(np.full(u, 0.3))
        assert _state(r) == before
    if good:
        r.update(np.ones(2), np.ones((2, 3)), np.ones(2))
        twin.update(np.ones(2), np.ones((2, 3)), np.ones(2))
        assert _state(r) == _state(twin)


def _driven_32(backend):
    r = step(backend, m=3, d=2, window=10)
    rng = np.random.default_rng(1)
    for _ in range(6):
        r.update(rng.normal(size=2), np.eye(2, 3), np.zeros(2))
        r.hold(rng.normal(size=3))
    return r


# ------------------------------------------------------- the check fails on broken steps
class BroadcastsHold(ResidualStep):
    """Holds whatever numpy broadcasts into u (a (1,) u for m = 3)."""

    def hold(self, u):
        self.u_held[...] = u
        self._pending = 1


class TakesLongLabels(ResidualStep):
    """Learns the first d entries of a longer ydd."""

    def learn(self, ydd, fresh=True, usable=True):
        if ydd is not None and np.shape(ydd) == (self._d + 1,):
            ydd = np.asarray(ydd)[:self._d]
        return super().learn(ydd, fresh, usable)


class LosesHoldOnError(ResidualStep):
    """Forgets the hold since the last step when an update raises (what a step that records
    its event before checking the shapes does)."""

    def update(self, ydd, a_bar, b_bar, fresh=True, usable=True):
        try:
            return super().update(ydd, a_bar, b_bar, fresh, usable)
        except ShapeError:
            self._pending = 0
            raise


class RefusesLists(ResidualStep):
    def hold(self, u):
        if isinstance(u, list):
            raise TypeError("a list")
        super().hold(u)


@pytest.mark.parametrize("cls,match", [
    (BroadcastsHold, "hold with u of shape"),
    (TakesLongLabels, r"learn with ydd of shape \(3,\) returned"),
    (LosesHoldOnError, "after the misuse calls"),
    (RefusesLists, "array-likes|TypeError"),
])
def test_broken_steps_fail_the_check(cls, match):
    make = lambda: cls(SlidingWindowRidge(3, 2, window=15), 3, 2)  # noqa: E731
    with pytest.raises(AssertionError, match=match):
        check_residual_step(make)
