"""check_learner passes on every learner the package ships, and fails on broken ones."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.learning import LearnerConfig, SlidingWindowRidge, make_learner
from resadapt.learning.checks import check_learner
from resadapt.learning.factory import METHODS
from resadapt.learning.robust import ClippedLabels


def _from_config(**fields):
    return lambda: make_learner(LearnerConfig(**fields), 3, 2)


# every method the factory builds, on both backends, bare and label-clipped
LEARNERS = {
    f"{'clipped-' if clip else ''}{method}-{backend}":
        _from_config(method=method, backend=backend, label_clip=clip)
    for method in METHODS for backend in ("numba", "numpy") for clip in (0.0, 5.0)
}
LEARNERS["window-regularize-bias"] = _from_config(window=20, regularize_bias=True)
LEARNERS["window-1000-6x6"] = lambda: SlidingWindowRidge(6, 6, window=1000)
LEARNERS["clipped-window-tight"] = lambda: ClippedLabels(SlidingWindowRidge(3, 2, window=30),
                                                         clip=2.0, halflife=10.0, warmup=3)


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_every_learner_passes(name):
    assert check_learner(LEARNERS[name]()) is None


def test_the_learner_checked_is_left_alone():
    learner = SlidingWindowRidge(3, 2, window=10)
    rng = np.random.default_rng(0)
    for _ in range(15):
        u = rng.normal(size=3)
        learner.learn_one(u, np.array([u.sum(), 1.0]))
    before = learner.weight, learner.bias, learner.n_samples, learner.n_rejected
    check_learner(learner)
    after = learner.weight, learner.bias, learner.n_samples, learner.n_rejected
    np.testing.assert_array_equal(after[0], before[0])
    np.testing.assert_array_equal(after[1], before[1])
    assert after[2:] == before[2:]


# --------------------------------------------------------------- broken learners fail
class AcceptsNaN(SlidingWindowRidge):
    """Learns a non-finite sample with its NaNs replaced by zeros."""

    def learn_one(self, u, label):
        return super().learn_one(np.nan_to_num(np.asarray(u, float), posinf=0.0, neginf=0.0),
                                 np.nan_to_num(np.asarray(label, float), posinf=0.0,
                                               neginf=0.0))


class ResetKeepsSamples(SlidingWindowRidge):
    def reset(self):
        pass


class ResetKeepsScale(ClippedLabels):
    """Looks fresh after reset (the wrapped learner is), but keeps its clipping scale."""

    def reset(self):
        self.learner.reset()


class HidesWindow(SlidingWindowRidge):
    def __init__(self, n_inputs, n_outputs, window=100):
        super().__init__(n_inputs, n_outputs, window=window)
        del self.window
        self._k = window

    def __repr__(self):
        return f"HidesWindow({self.n_inputs}, {self.n_outputs})"


class StoresDoubledRidge(SlidingWindowRidge):
    """Stores a value derived from the argument: re-constructing from it changes the learner."""

    def __init__(self, n_inputs, n_outputs, ridge=1e-3):
        super().__init__(n_inputs, n_outputs, ridge=ridge)
        self.ridge = 2 * ridge


class Jittery(SlidingWindowRidge):
    """Adds a little noise of its own: still fits, but two runs differ."""

    def learn_one(self, u, label):
        label = np.asarray(label, float)
        if label.shape == (self.n_outputs,):
            label = label + np.random.default_rng().normal(0.0, 1e-12, self.n_outputs)
        return super().learn_one(u, label)


class BroadcastsLabels(SlidingWindowRidge):
    def learn_one(self, u, label):
        return super().learn_one(u, np.broadcast_to(np.asarray(label, float),
                                                    (self.n_outputs,)).copy())


class NoPredict(SlidingWindowRidge):
    predict_one = None


class ForgetsOnPickle(SlidingWindowRidge):
    def __setstate__(self, state):
        super().__setstate__(state)
        self._f[-1] += 1.0  # the last label in the ring buffer is lost


class WrongFit(SlidingWindowRidge):
    """Reports the bias one tenth too small."""

    @property
    def bias(self):
        return 0.9 * super().bias


BROKEN = {
    "accepts-nan": (lambda: AcceptsNaN(3, 2), "non-finite samples"),
    "reset-keeps-samples": (lambda: ResetKeepsSamples(3, 2), "after reset"),
    "reset-keeps-state": (lambda: ResetKeepsScale(SlidingWindowRidge(3, 2)),
                          "learns differently from a fresh learner"),
    "argument-not-stored": (lambda: HidesWindow(3, 2, window=50), "'window' is not stored"),
    "argument-changed": (lambda: StoresDoubledRidge(3, 2), "ridge=0.002 was given"),
    "non-deterministic": (lambda: Jittery(3, 2), "determinism"),
    "accepts-wrong-shape": (lambda: BroadcastsLabels(3, 2), "wrong shapes"),
    "no-predict": (lambda: NoPredict(3, 2), r"no method predict_one\(\)"),
    "pickle-loses-state": (lambda: ForgetsOnPickle(3, 2, window=1000), "pickle"),
    "wrong-fit": (lambda: WrongFit(3, 2), "does not recover"),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_a_broken_learner_fails_with_the_property_named(name):
    make, message = BROKEN[name]
    with pytest.raises(AssertionError, match=message):
        check_learner(make())
