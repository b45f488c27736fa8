"""Gain check on RABBIT's corrected output model: is a_bar + a_res still a plausible input gain?

The residual's weight a_res changes the input gain the CLF-QP inverts. Relative to the nominal
gain, G = a_bar^-1 (a_bar + a_res) is I where the residual adds nothing and 1/s along an input
direction that is s times heavier or weaker. The plants' own models on the shipped scenarios
give eigenvalues of G with real parts 0.5 (mass2x, input-half), >= 0.27 (torso4x) and >= 0.24
(right-leg4x) (each plant's own parameters in the controller's model): a heavier or weaker
plant scales directions down, never reverses them. An eigenvalue near or below 0 means a
window the torques did not excite, and a QP that then pushes an input the wrong way
(``docs/biped.md``).
:func:`gain_passes` is the test the control loop runs each step (``min_gain_ratio``), handed
to the residual step as :class:`RelativeGainCheck`.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def gain_passes(a_bar: np.ndarray, a: np.ndarray, ratio: float) -> bool:
    """True iff every eigenvalue of G = a_bar^-1 a has real part > ``ratio`` (4 x 4 only).

    Without an eigenvalue solver: the eigenvalues mu of G all have Re mu > ratio iff the roots
    -(mu - ratio) of det(s I + M) = s^4 + c1 s^3 + c2 s^2 + c3 s + c4, M = G - ratio I, have
    negative real parts. The c_k are the elementary symmetric functions of M's eigenvalues,
    from the traces of M, M^2, M^3, M^4 by Newton's identities; the quartic is tested by
    Routh-Hurwitz (all c_k > 0, c1 c2 > c3, c1 c2 c3 > c3^2 + c1^2 c4). A pivoted 4 x 4 solve
    and one 4 x 4 product: ~1 us against ~7 us through numba's complex eigenvalue solver.
    ``ratio = -inf`` (check off): True. Non-finite entries or a singular ``a_bar``: False.
    """
    if ratio == -np.inf:
        return True
    if a_bar.shape != (4, 4) or a.shape != (4, 4):
        raise ValueError("gain_passes: a_bar and a must be 4 x 4")
    if not (np.all(np.isfinite(a_bar)) and np.all(np.isfinite(a))):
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
            return False  # singular nominal gain: nothing to compare with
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
    m2 = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += m[i, k] * m[k, j]
            m2[i, j] = acc
    p1 = p2 = p3 = p4 = 0.0
    for i in range(4):
        p1 += m[i, i]
        for j in range(4):
            p2 += m[i, j] * m[j, i]  # trace(M^2)
            p3 += m2[i, j] * m[j, i]  # trace(M^3)
            p4 += m2[i, j] * m2[j, i]  # trace(M^4)
    c1 = p1
    c2 = (c1 * p1 - p2) / 2.0
    c3 = (c2 * p1 - c1 * p2 + p3) / 3.0
    c4 = (c3 * p1 - c2 * p2 + c1 * p3 - p4) / 4.0
    return bool(c1 > 0.0 and c2 > 0.0 and c3 > 0.0 and c4 > 0.0 and c1 * c2 > c3
                and c1 * c2 * c3 > c3 * c3 + c1 * c1 * c4)


class RelativeGainCheck:
    """``gain_passes`` with a fixed ``min_ratio``: the residual step's gain check
    (``check(a_bar, a) -> bool``, see :class:`resadapt.learning.step.ResidualStep`)."""

    def __init__(self, min_ratio: float):
        self.min_ratio = float(min_ratio)

    def __call__(self, a_bar: np.ndarray, a: np.ndarray) -> bool:
        return gain_passes(a_bar, a, self.min_ratio)

    def __repr__(self) -> str:
        return f"RelativeGainCheck(min_ratio={self.min_ratio!r})"
