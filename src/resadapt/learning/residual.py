"""The residual model: corrects a nominal control-affine model with an online learner."""

from __future__ import annotations

import math

import numpy as np

from resadapt.errors import ConfigError
from resadapt.learning._common import as_array, as_vector, positive_int
from resadapt.learning.window import SlidingWindowRidge

__all__ = ["ResidualModel"]


class ResidualModel:
    """Learned correction of a nominal output model ydd = a_bar u + b_bar (paper eq. 5).

    The plant is modelled as ydd = (a_bar + W) u + (b_bar + b), with W (d x m) and b (d,) the
    parameters of ``learner`` (default: ``SlidingWindowRidge(n_inputs, n_outputs)``, the
    paper's window of k = 100). a_bar and b_bar come from any black box, fresh every step.
    Three lines added to someone else's controller::

        residual = ResidualModel(n_inputs=m, n_outputs=d)  # once
        a, b = residual.correct(a_bar, b_bar)              # each step: use a, b for u
        residual.learn(u, ydd, a_bar, b_bar)               # when ydd after u is measured

    ``learn`` builds the label ydd - (a_bar u + b_bar) of the paper and feeds (u, label) to the
    learner. Samples with anything non-finite are refused (False, counted in
    ``rejected_samples``) and change nothing. Until the learner is ``ready`` the correction is
    zero, so ``correct`` returns the nominal terms.
    """

    def __init__(self, n_inputs: int, n_outputs: int, learner=None):
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self._m = positive_int("n_inputs", n_inputs)
        self._d = positive_int("n_outputs", n_outputs)
        if learner is None:
            learner = SlidingWindowRidge(self._m, self._d)
        for attr, want in (("n_inputs", self._m), ("n_outputs", self._d)):
            have = getattr(learner, attr, want)
            if have != want:
                raise ConfigError(f"learner has {attr}={have!r}, the model needs {want}")
        self.learner = learner
        self._rejected = 0

    # ---- the two calls of the control loop ------------------------------------------------
    def correct(self, a_bar, b_bar, out=None) -> tuple[np.ndarray, np.ndarray]:
        """Corrected (a, b) = (a_bar + weight, b_bar + bias): new arrays, or into ``out``.

        a_bar: (d, m), b_bar: (d,). ``out``: optional preallocated (a, b) pair to write into.
        """
        w, b = self._parameters()
        a_bar = as_array(a_bar, (self._d, self._m), "a_bar")
        b_bar = as_vector(b_bar, self._d, "b_bar")
        if out is None:
            return a_bar + w, b_bar + b
        a_out, b_out = out
        np.add(a_bar, w, out=a_out)
        np.add(b_bar, b, out=b_out)
        return a_out, b_out

    def learn(self, u, ydd, a_bar, b_bar) -> bool:
        """Learn from one step: input u (m,), measured output acceleration ydd (d,) and the
        nominal terms a_bar (d, m), b_bar (d,) that were in force. False if refused."""
        u = as_vector(u, self._m, "u")
        ydd = as_vector(ydd, self._d, "ydd")
        a_bar = as_array(a_bar, (self._d, self._m), "a_bar")
        b_bar = as_vector(b_bar, self._d, "b_bar")
        # non-finite ydd, b_bar or u propagate into the label, which the learner checks; a_bar
        # needs its own check (an inf times a zero input is not guaranteed to reach the label)
        if not math.isfinite(a_bar.sum()):
            self._rejected += 1
            return False
        label = ydd - a_bar @ u - b_bar
        accepted = self.learner.learn_one(u, label)
        if not accepted:
            self._rejected += 1
        return accepted

    # ---- inspection ------------------------------------------------------------------------
    def label(self, u, ydd, a_bar, b_bar) -> np.ndarray:
        """What the nominal model got wrong at this sample: ydd - (a_bar u + b_bar), (d,)."""
        u = as_vector(u, self._m, "u")
        a_bar = as_array(a_bar, (self._d, self._m), "a_bar")
        return as_vector(ydd, self._d, "ydd") - a_bar @ u - as_vector(b_bar, self._d, "b_bar")

    def predict_one(self, u) -> np.ndarray:
        """The learned residual of ydd for input u: weight @ u + bias."""
        return self.learner.predict_one(u)

    def _parameters(self) -> tuple[np.ndarray, np.ndarray]:
        views = getattr(self.learner, "parameter_views", None)
        return views() if views is not None else (self.learner.weight, self.learner.bias)

    @property
    def weight(self) -> np.ndarray:
        """Learned correction of a (d x m), a copy."""
        return np.array(self.learner.weight)

    @property
    def bias(self) -> np.ndarray:
        """Learned correction of b (d,), a copy."""
        return np.array(self.learner.bias)

    @property
    def rejected_samples(self) -> int:
        """Samples refused since construction or ``reset`` (non-finite anything)."""
        return self._rejected

    @property
    def n_samples(self) -> int:
        return self.learner.n_samples

    @property
    def ready(self) -> bool:
        return self.learner.ready

    def reset(self) -> None:
        """Forget everything learned; the correction is zero again."""
        self.learner.reset()
        self._rejected = 0

    def __repr__(self) -> str:
        return (f"ResidualModel(n_inputs={self.n_inputs!r}, n_outputs={self.n_outputs!r}, "
                f"learner={self.learner!r})")
