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

import numba
import numpy as np

from resadapt.robots.biped import constants as C


@numba.njit(cache=True)
def relative_gain_floor(a_bar: np.ndarray, a: np.ndarray) -> float:
    """Smallest real part of the eigenvalues of ``a_bar^-1 a`` (-inf if not finite).

    The corrected input gain relative to the nominal one: 1 where the residual adds nothing,
    1/s along a direction s times heavier. The plants' own models on the shipped scenarios give
    0.5 (mass2x, input-half), >= 0.27 (torso4x) and >= 0.24 (right-leg4x); a value near 0 or
    below says the corrected model has an input direction with almost no or the opposite effect
    of the nominal one, which no heavier or weaker plant produces.
    """
    if not (np.all(np.isfinite(a_bar)) and np.all(np.isfinite(a))):
        return -np.inf
    g = np.linalg.solve(a_bar, a)
    return float(np.linalg.eigvals(g.astype(np.complex128)).real.min())


@numba.njit(cache=True)
def gain_passes(a_bar: np.ndarray, a: np.ndarray, ratio: float) -> bool:
    """``relative_gain_floor(a_bar, a) > ratio`` without an eigenvalue solver (d = 4).

    Every eigenvalue mu of G = a_bar^-1 a has Re mu > ratio iff the roots -(mu - ratio) of
    det(s I + G - ratio I) = s^4 + c1 s^3 + c2 s^2 + c3 s + c4 are Hurwitz: c_k the elementary
    symmetric functions of the eigenvalues of M = G - ratio I (from the traces of M, M^2, M^3,
    M^4 by Newton's identities), tested by Routh-Hurwitz for a quartic. A 4 x 4 solve and three
    4 x 4 products: ~1 us where the eigenvalue route costs ~7 us. ``ratio = -inf``: always True.
    """
    if ratio == -np.inf:
        return True
    if a.shape[0] != 4 or not (np.all(np.isfinite(a_bar)) and np.all(np.isfinite(a))):
        return False
    # M = a_bar^-1 a - ratio I by Gaussian elimination with partial pivoting on [a_bar | a]
    lu = a_bar.copy()
    m = a.copy()
    for k in range(4):
        p = k
        for i in range(k + 1, 4):
            if abs(lu[i, k]) > abs(lu[p, k]):
                p = i
        if lu[p, k] == 0.0:
            return False  # singular nominal gain: no reference to compare with
        if p != k:
            for j in range(4):
                lu[k, j], lu[p, j] = lu[p, j], lu[k, j]
                m[k, j], m[p, j] = m[p, j], m[k, j]
        for i in range(k + 1, 4):
            f = lu[i, k] / lu[k, k]
            for j in range(k, 4):
                lu[i, j] -= f * lu[k, j]
            for j in range(4):
                m[i, j] -= f * m[k, j]
    for k in range(3, -1, -1):
        for j in range(4):
            acc = m[k, j]
            for i in range(k + 1, 4):
                acc -= lu[k, i] * m[i, j]
            m[k, j] = acc / lu[k, k]
    for i in range(4):
        m[i, i] -= ratio
    p1 = p2 = p3 = p4 = 0.0
    for i in range(4):
        p1 += m[i, i]
        for j in range(4):
            m2_ij = 0.0
            for k in range(4):
                m2_ij += m[i, k] * m[k, j]
            p2 += m[i, j] * m[j, i]
            p3 += m2_ij * m[j, i]  # trace(M^2 M)
            m2_ji = 0.0
            for k in range(4):
                m2_ji += m[j, k] * m[k, i]
            p4 += m2_ij * m2_ji  # trace(M^2 M^2)
    c1 = p1
    c2 = (c1 * p1 - p2) / 2.0
    c3 = (c2 * p1 - c1 * p2 + p3) / 3.0
    c4 = (c3 * p1 - c2 * p2 + c1 * p3 - p4) / 4.0
    return bool(c1 > 0.0 and c2 > 0.0 and c3 > 0.0 and c4 > 0.0 and c1 * c2 > c3
                and c1 * c2 * c3 > c3 * c3 + c1 * c1 * c4)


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

