"""RABBIT's online residual across touchdowns: which window the learner holds, and why its
samples are filtered.

**Window at touchdown.** The paper's window holds the last k samples, which assumes the
residual changes smoothly in time (its Assumption 2). A touchdown breaks that: the pinned leg
changes, a_bar jumps (by about a third of its norm on the reference gait), and the soft impact
leaves ``impact_skip_steps`` (30 ms) with no usable label. A window of end-of-stance samples
then predicts the post-impact residual badly (measured on mass2x: median error 58 rad/s^2 over
the hold-off, against 125 for no residual at all), and the output error built up in those
30 ms decays only at the CLF rate.

``restore`` (default, :class:`WindowRestore`): for each leg, a second learner collects the
first k samples learned in its stance. At the next touchdown on that leg, once that learner
holds a full window, it becomes the residual step's learner: the stance starts with the
residual fitted on the same part of the last stance of the same leg (median error 17 rad/s^2
over the hold-off), and fresh samples replace the old ones one by one once learning resumes.
The learner, its ridge and k are unchanged; only which k samples form the window right after a
touchdown differs. A window longer than the samples of one stance (k = 1000) is never full, so
it is never restored: the plain sliding window. ``keep``: the paper's plain sliding window
across touchdowns. Memory: three windows.

**Samples.** Label ``ydd - (a_bar u + b_bar)`` and covariate ``u`` pass through the same
first-order low-pass (the residual step's ``filter_alpha``, from ``sample_cutoff_hz``;
restarted at each touchdown). Because the model ``label = W u + b`` is linear, the filtered
pair obeys the same ``W``, ``b``; the filter only removes what is faster than the residual can
follow: the stance foot's contact vibrating at 100-500 Hz when the swing leg is heavy
(right-leg4x), which puts spikes of up to ~300 rad/s^2 into single labels. A filter on the
label alone would lag it behind its covariate.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from resadapt.robots.biped import constants as C


class WindowRestore:
    """Per-leg first windows, handed to a :class:`~resadapt.learning.step.ResidualStep` at
    touchdowns (see module).

    ``make`` builds a fresh learner like the step's (``learn_one``, ``n_samples``, ``reset``);
    ``window`` is its k. The controller calls :meth:`collect` with every sample the step
    learned (its filtered ``covariate`` and ``label``) while ``full[stance]`` is False, and
    :meth:`touchdown` when a stance begins.
    """

    def __init__(self, make: Callable[[], object], window: int):
        self.window = window
        self._first = [make(), make()]  # indexed by stance leg (constants.RIGHT, LEFT)
        self.full = [False, False]  # that leg's collector holds a full window
        self.restores = 0  # touchdowns that handed the step a restored window

    @property
    def collectors(self) -> tuple:
        """The two per-leg learners (right, left) collecting first windows."""
        return self._first[C.RIGHT], self._first[C.LEFT]

    def touchdown(self, stance: int, step) -> None:
        """A stance on leg ``stance`` begins: give ``step`` that leg's first window of last
        time if it is full (the step's learner becomes the next collector), else start
        collecting afresh."""
        first = self._first[stance]
        if self.full[stance]:
            old = step.learner
            step.set_learner(first)
            old.reset()
            self._first[stance] = old
            self.restores += 1
        else:
            first.reset()
        self.full[stance] = False

    def collect(self, stance: int, covariate: np.ndarray, label: np.ndarray) -> None:
        """A sample the step learned in a stance on leg ``stance``: kept until k are held."""
        if not self.full[stance]:
            first = self._first[stance]
            first.learn_one(covariate, label)
            self.full[stance] = first.n_samples >= self.window
