"""RABBIT's online residual across touchdowns, and the samples it learns from.

**Window at touchdown.** The paper's window holds the last k samples, which assumes the
residual changes smoothly in time (its Assumption 2). A touchdown breaks that: the pinned leg
changes, a_bar jumps (by about a third of its norm on the reference gait), and the soft impact
leaves ``impact_skip_steps`` (30 ms) with no usable label. A window of end-of-stance samples
then predicts the post-impact residual badly (measured on mass2x: median error 58 rad/s^2 over
the hold-off, against 125 for no residual at all), and the output error built up in those
30 ms decays only at the CLF rate.

``restore`` (default): for each leg, a second learner collects the first k samples learned in
its stance. At the next touchdown on that leg, once that learner holds a full window, it becomes
the live learner: the stance starts with the residual fitted on the same part of the last
stance of the same leg (median error 17 rad/s^2 over the hold-off), and fresh samples replace
the old ones one by one once learning resumes. The learner, its ridge and k are unchanged; only
which k samples form the window right after a touchdown differs. A window longer than the
samples of one stance (k = 1000) is never full, so it is never restored: the plain sliding
window. ``keep``: the paper's plain sliding window across touchdowns. Memory: three windows.

**Samples.** Label ``ydd - (a_bar u + b_bar)`` and covariate ``u`` pass through the same
first-order low-pass (gain ``filter_alpha`` per sample, 1 = none, restarted at each
touchdown). Because the model ``label = W u + b`` is linear, the filtered pair obeys the same
``W``, ``b``; the filter only removes what is faster than the residual can follow: the stance
foot's contact vibrating at 100-500 Hz when the swing leg is heavy (right-leg4x), which puts
spikes of up to ~300 rad/s^2 into single labels. A filter on the label alone would lag it
behind its covariate.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from resadapt.robots.biped import constants as C


class StanceResidual:
    """Residual (``correct``, ``learn``) with its window restored at touchdowns (see module).

    ``make`` builds a fresh :class:`resadapt.learning.ResidualModel`; ``window`` is its k, or
    ``None`` for a learner without a window (never restored).
    """

    def __init__(self, make: Callable[[], object], window: int | None, restore: bool = True,
                 filter_alpha: float = 1.0):
        self.window = window
        self.restore = bool(restore) and window is not None
        self.filter_alpha = filter_alpha
        self.live = make()
        self._first = {C.RIGHT: make(), C.LEFT: make()} if self.restore else {}
        self._full = {C.RIGHT: False, C.LEFT: False}
        self._u_f = np.zeros(self.live.n_inputs)
        self._label_f = np.zeros(self.live.n_outputs)
        self._have_f = False
        self.refused = 0
        self.restores = 0

    def touchdown(self, stance: int) -> None:
        """A stance on leg ``stance`` begins: restore that leg's first window of last time."""
        self._have_f = False
        if not self.restore:
            return
        first = self._first[stance]
        if self._full[stance]:
            old = self.live
            self.live = first
            old.reset()
            self._first[stance] = old
            self.restores += 1
        else:
            first.reset()
        self._full[stance] = False

    def learn(self, stance: int, u, ydd, a_bar, b_bar) -> bool:
        """Learn from one step on stance leg ``stance``; False if the sample was refused."""
        u = np.asarray(u, dtype=float)
        label = np.asarray(ydd, dtype=float) - a_bar @ u - b_bar
        if not (np.isfinite(u).all() and np.isfinite(label).all()):
            self.refused += 1  # also keeps a non-finite value out of the filter
            return False
        a = self.filter_alpha
        if a < 1.0:
            if self._have_f:
                self._u_f += a * (u - self._u_f)
                self._label_f += a * (label - self._label_f)
            else:
                self._u_f[:] = u
                self._label_f[:] = label
                self._have_f = True
            u, label = self._u_f, self._label_f
        ok = bool(self.live.learner.learn_one(u, label))
        self.refused += not ok
        if ok and self.restore and not self._full[stance]:
            first = self._first[stance]
            first.learner.learn_one(u, label)
            self._full[stance] = first.n_samples >= self.window
        return ok

    def correct(self, a_bar: np.ndarray, b_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a_bar + weight, b_bar + bias) of the live learner."""
        return self.live.correct(a_bar, b_bar)

    @property
    def weight(self) -> np.ndarray:
        return self.live.weight

    @property
    def bias(self) -> np.ndarray:
        return self.live.bias

    @property
    def n_samples(self) -> int:
        return self.live.n_samples

    @property
    def rejected_samples(self) -> int:
        """Samples refused (non-finite) since construction."""
        return self.refused

