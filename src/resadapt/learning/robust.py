"""Robust label clipping around any online learner, against outliers in acceleration labels.

A finite-difference acceleration is only as good as the two velocities it differences: a
contact glitch or a bad encoder sample makes one label hundreds of times too large, and a
window ridge fit takes it at full weight for ``window`` steps. :class:`ClippedLabels` limits
how far one sample can pull the fit, per output row, while still following genuine changes
of the dynamics.
"""

from __future__ import annotations

import math

import numpy as np

from resadapt.errors import ConfigError

# E|e| = sigma sqrt(2/pi) for Gaussian e: converts a mean absolute deviation into a sigma.
_MEAN_ABS_PER_SIGMA = math.sqrt(2.0 / math.pi)
# 1 / Phi^-1(3/4): converts a median absolute deviation into a sigma.
_MAD_PER_SIGMA = 1.0 / 1.482602218505602


class ClippedLabels:
    """Wraps an online learner; clips each label row to ``prediction +- clip * sigma``.

    For each sample the innovation ``e = label - learner.predict_one(u)`` is formed per output
    row (the wrapped learner's prediction *before* it sees the sample: evaluate the way the
    robot runs). Its scale ``sigma`` is tracked robustly per row:

    - the first ``warmup`` finite samples pass unclipped; ``sigma`` starts at the median
      absolute innovation over them (in Gaussian sigmas), so a few outliers among them do
      not inflate it;
    - afterwards ``e`` is clipped to ``[-clip sigma, clip sigma]``, the wrapped learner learns
      ``prediction + clipped e``, and the mean absolute *clipped* innovation is tracked by an
      exponential average of half-life ``halflife`` samples.

    An isolated outlier therefore moves the fit by at most ``clip sigma / window``. A genuine,
    lasting change of the dynamics saturates the clip, and the tracked scale grows by a factor
    ``1 + (clip / 0.8 - 1) ln 2 / halflife`` per sample (about 7 % for the defaults): the
    bound doubles every ten samples or so, and the fit follows the change within a few tens
    of samples instead of one step. ``sigma`` never drops below ``min_scale``.

    Non-finite samples go to the wrapped learner untouched (it refuses them) and do not
    change the scale. Everything else (``weight``, ``bias``, ``parameter_views``,
    ``n_samples``, ``ready``, ``window``, ...) is the wrapped learner's.
    """

    def __init__(self, learner, clip: float = 5.0, halflife: float = 50.0, warmup: int = 10,
                 min_scale: float = 1e-9):
        self.learner = learner
        self.clip = clip
        self.halflife = halflife
        self.warmup = warmup
        self.min_scale = min_scale
        for name, value in (("clip", clip), ("halflife", halflife), ("min_scale", min_scale)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if isinstance(warmup, bool) or not isinstance(warmup, int) or warmup < 1:
            raise ConfigError(f"warmup must be an integer >= 1, got {warmup!r}")
        self.n_inputs = learner.n_inputs
        self.n_outputs = learner.n_outputs
        self._alpha = 1.0 - 0.5 ** (1.0 / float(halflife))
        self._warm = np.zeros((warmup, int(self.n_outputs)))
        self.reset_scale()

    # -- protocol -------------------------------------------------------------------------
    def learn_one(self, u, label) -> bool:
        """Clip ``label`` (d,) around the prediction for ``u`` (m,), then learn it."""
        u = np.asarray(u, dtype=float)
        label = np.asarray(label, dtype=float)
        # a wrong label shape would broadcast against the prediction: let the learner raise
        if label.shape != (self.n_outputs,) or not (np.isfinite(u).all()
                                                    and np.isfinite(label).all()):
            return self.learner.learn_one(u, label)  # refused and counted, or ShapeError
        prediction = self.learner.predict_one(u)
        e = label - prediction
        if not np.isfinite(e).all():  # a prediction overflow: nothing sensible to clip to
            return self.learner.learn_one(u, label)
        if self._n_warm < self.warmup:
            accepted = self.learner.learn_one(u, label)
            if accepted:
                self._warm[self._n_warm] = np.abs(e)
                self._n_warm += 1
                if self._n_warm == self.warmup:
                    sigma = np.median(self._warm, axis=0) / _MAD_PER_SIGMA
                    self._mean_abs[:] = np.maximum(sigma, self.min_scale) * _MEAN_ABS_PER_SIGMA
            return accepted
        bound = self.clip * np.maximum(self._mean_abs / _MEAN_ABS_PER_SIGMA, self.min_scale)
        clipped = np.clip(e, -bound, bound)
        hit = np.abs(e) > bound
        accepted = self.learner.learn_one(u, prediction + clipped)
        if accepted:
            self.n_clipped += int(hit.any())
            self._mean_abs += self._alpha * (np.abs(clipped) - self._mean_abs)
        return accepted

    def predict_one(self, u) -> np.ndarray:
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
    def sigma(self) -> np.ndarray:
        """The tracked innovation scale per output row (zeros during warm-up)."""
        if self._n_warm < self.warmup:
            return np.zeros(int(self.n_outputs))
        return np.maximum(self._mean_abs / _MEAN_ABS_PER_SIGMA, self.min_scale)

    def reset_scale(self) -> None:
        """Forget the scale (warm up again); the wrapped learner keeps its samples."""
        self._n_warm = 0
        self._mean_abs = np.zeros(int(self.n_outputs))
        self.n_clipped = 0

    def reset(self) -> None:
        self.learner.reset()
        self.reset_scale()

    def __getattr__(self, name):
        # Only reached for names not found normally: the wrapped learner's extras
        # (parameter_views, window, window_samples, n_rejected, ...).
        if name.startswith("_") or name == "learner":
            raise AttributeError(name)
        return getattr(self.learner, name)

    def __repr__(self) -> str:
        return (f"ClippedLabels({self.learner!r}, clip={self.clip!r}, "
                f"halflife={self.halflife!r}, warmup={self.warmup!r}, "
                f"min_scale={self.min_scale!r})")
