"""make_learner: the learner a LearnerConfig describes."""

from __future__ import annotations

import pytest

from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.learning import LearnerConfig, RecursiveLeastSquares, SlidingWindowRidge, make_learner

M, D = 3, 2


def test_make_learner_from_config():
    window = make_learner(LearnerConfig(window=50, ridge=0.1), M, D)
    assert isinstance(window, SlidingWindowRidge)
    assert (window.window, window.ridge, window._min_samples) == (50, 0.1, 50)
    rls = make_learner(LearnerConfig(method="rls", forgetting=0.95, min_samples=7), M, D)
    assert isinstance(rls, RecursiveLeastSquares) and rls.forgetting == 0.95
    assert rls._min_samples == 7
    with pytest.raises(UnknownChoiceError, match="rls, window"):
        make_learner(LearnerConfig(method="kalman"), M, D)
    with pytest.raises(ConfigError):
        make_learner(LearnerConfig(window=1), M, D)
