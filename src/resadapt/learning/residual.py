"""The residual model: nominal control-affine terms in, corrected terms out (paper eqs. 3-5).

Three lines turn someone else's model-based controller into the paper's method::

    residual = ResidualModel(n_inputs=m, n_outputs=d)           # sliding-window ridge, k = 100
    a, b = residual.correct(a_bar, b_bar)                       # before solving for u_t
    residual.learn(u_prev, ydd_measured, a_bar_prev, b_bar_prev)  # once ydd of that step is known

``learn`` forms the label ``ydd - (a_bar u + b_bar)`` (what the nominal model got wrong) with
covariate ``u``; ``correct`` returns ``a_bar + weight`` and ``b_bar + bias``. The label of step t
exists only after step t, so a controller predicts before it learns (STYLE habit 4).
"""

from __future__ import annotations

import numpy as np

from resadapt.errors import ShapeError, UnknownChoiceError
from resadapt.learning.settings import LearnerConfig
from resadapt.learning.window import SlidingWindowRidge


class ResidualModel:
    """Online residual ``ydd = (a_bar + W) u + (b_bar + b)`` around any nominal model.

    ``learner`` is any object with the online-learner protocol (``learn_one``, ``predict_one``,
    ``weight``, ``bias``, ``n_samples``, ``ready``, ``reset``); default a
    :class:`SlidingWindowRidge` with the paper's k = 100.
    """

    def __init__(self, n_inputs: int, n_outputs: int, learner=None):
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.learner = SlidingWindowRidge(n_inputs, n_outputs) if learner is None else learner
        self._refused = 0
        self._label = np.zeros(n_outputs)
        views = getattr(self.learner, "parameter_views", None)
        self._views = views() if callable(views) else None

    def _params(self) -> tuple[np.ndarray, np.ndarray]:
        if self._views is not None:
            return self._views
        return self.learner.weight, self.learner.bias

    def correct(self, a_bar: np.ndarray, b_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a_bar + weight, b_bar + bias): the corrected terms, new arrays."""
        w, b = self._params()
        if a_bar.shape != w.shape or b_bar.shape != b.shape:
            raise ShapeError(
                f"correct expects a_bar {w.shape} and b_bar {b.shape}, "
                f"got {np.shape(a_bar)} and {np.shape(b_bar)}"
            )
        return a_bar + w, b_bar + b

    def label(self, u, ydd, a_bar, b_bar) -> np.ndarray:
        """What the nominal model got wrong at this sample: ``ydd - (a_bar u + b_bar)``."""
        return np.asarray(ydd, float) - (np.asarray(a_bar, float) @ np.asarray(u, float)
                                         + np.asarray(b_bar, float))

    def learn(self, u, ydd, a_bar, b_bar) -> bool:
        """Learn from one finished step; False (and counted) if any input is non-finite."""
        u = np.asarray(u, dtype=float)
        label = self.label(u, ydd, a_bar, b_bar)
        if not (np.all(np.isfinite(label)) and np.all(np.isfinite(u))):
            self._refused += 1
            return False
        return bool(self.learner.learn_one(u, label))

    def predict_one(self, u) -> np.ndarray:
        """The residual's prediction of the label for input ``u``."""
        return self.learner.predict_one(u)

    @property
    def weight(self) -> np.ndarray:
        return self.learner.weight

    @property
    def bias(self) -> np.ndarray:
        return self.learner.bias

    @property
    def n_samples(self) -> int:
        return self.learner.n_samples

    @property
    def ready(self) -> bool:
        return self.learner.ready

    @property
    def rejected_samples(self) -> int:
        """Samples refused as non-finite, here or by the learner."""
        return self._refused + int(getattr(self.learner, "n_rejected", 0))

    def reset(self) -> None:
        self.learner.reset()
        self._refused = 0


def make_learner(config: LearnerConfig, n_inputs: int, n_outputs: int):
    """The learner ``config`` names, for ``n_inputs`` covariates and ``n_outputs`` labels."""
    min_samples = config.min_samples or None
    if config.method == "window":
        return SlidingWindowRidge(
            n_inputs, n_outputs, window=config.window, ridge=config.ridge,
            regularize_bias=config.regularize_bias, min_samples=min_samples,
        )
    if config.method == "rls":
        from resadapt.learning.rls import RecursiveLeastSquares

        return RecursiveLeastSquares(
            n_inputs, n_outputs, forgetting=config.forgetting, ridge=config.ridge,
            min_samples=min_samples,
        )
    raise UnknownChoiceError("learner method", config.method, ("window", "rls"))
