"""Learners from configuration (``learner.*`` keys)."""

from __future__ import annotations

from resadapt.errors import UnknownChoiceError
from resadapt.learning.rls import RecursiveLeastSquares
from resadapt.learning.robust import ClippedLabels
from resadapt.learning.settings import LearnerConfig
from resadapt.learning.window import SlidingWindowRidge

METHODS = ("window", "rls")


def make_learner(config: LearnerConfig, n_inputs: int, n_outputs: int):
    """The learner ``config`` describes, for n_inputs covariates and n_outputs labels.

    ``min_samples == 0`` means the learner's default (min(window, 100) for ``window``, m + 1 for
    ``rls``); ``label_clip > 0`` wraps the learner in :class:`ClippedLabels`. Bad values raise
    ConfigError, an unknown method UnknownChoiceError.
    """
    learner = _base_learner(config, n_inputs, n_outputs)
    if config.label_clip > 0:
        return ClippedLabels(learner, clip=config.label_clip)
    return learner


def _base_learner(config: LearnerConfig, n_inputs: int, n_outputs: int):
    min_samples = config.min_samples or None
    if config.method == "window":
        return SlidingWindowRidge(
            n_inputs, n_outputs, window=config.window, ridge=config.ridge,
            regularize_bias=config.regularize_bias, min_samples=min_samples,
            backend=config.backend,
        )
    if config.method == "rls":
        return RecursiveLeastSquares(
            n_inputs, n_outputs, forgetting=config.forgetting, ridge=config.ridge,
            min_samples=min_samples, backend=config.backend,
        )
    raise UnknownChoiceError("learner method", str(config.method), METHODS)
