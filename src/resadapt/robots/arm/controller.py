"""Computed-torque control of the arm, with an optional online residual.

The output is the joint vector itself (y = q - q_ref, so ydd = qdd - qdd_ref and the residual of
ydd is the residual of qdd). The law is input-output linearisation with PD on the error:

    v = qdd_ref - Kp (q - q_ref) - Kd (qd - qd_ref),    u = a^-1 (v - b)

with (a, b) the nominal terms, or the nominal plus learned residual (paper eqs. 3 and 18).

Gain check: a = M^-1 is symmetric positive definite for any real arm, and u = a^-1 (...) blows
up as the corrected gain nears singularity (a window whose torques barely vary pins the weight
poorly: with the 2 kg payload about 17 % of the steps have an indefinite corrected gain, and
one of them near singular is enough to make a torque of 1e5 N m). When the symmetric part of
``a - min_gain_ratio a_bar`` (default ratio 0; ``-inf`` turns the check off) is not positive
definite, the
step uses the nominal gain with the corrected model's value at the last input as offset,
``b = b_bar + W u_prev + bias`` (as the quadruped does), and counts it in ``model_fallbacks``.
"""

from __future__ import annotations

import numpy as np

from resadapt.control.mujoco_nominal import MujocoJointSpaceModel
from resadapt.learning import ResidualModel


def gain_is_positive(a: np.ndarray, a_bar: np.ndarray, min_ratio: float) -> bool:
    """Is x' a x > min_ratio x' a_bar x for every x != 0?  (sym(a - r a_bar) PD.)"""
    s = a - min_ratio * a_bar
    s = 0.5 * (s + s.T)
    try:
        np.linalg.cholesky(s)
    except np.linalg.LinAlgError:
        return False
    return bool(np.isfinite(s).all())


class ComputedTorqueController:
    def __init__(
        self,
        nominal: MujocoJointSpaceModel,
        kp: float,
        kd: float,
        torque_limit: float,
        residual: ResidualModel | None = None,
        min_gain_ratio: float = 0.0,
    ):
        self.nominal = nominal
        self.kp, self.kd = kp, kd
        self.torque_limit = torque_limit
        self.residual = residual
        self.min_gain_ratio = min_gain_ratio
        self.model_fallbacks = 0
        self.model_fallback = False
        self.a = self.b = None
        self._u_prev = None

    def torque(self, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """Torque [N m] for this step; also leaves the (nominal) terms used in ``a_bar``..."""
        a_bar, b_bar = self.nominal.terms(q, qd)
        self.a_bar, self.b_bar = a_bar, b_bar
        a, b = (a_bar, b_bar) if self.residual is None else self.residual.correct(a_bar, b_bar)
        self.model_fallback = False
        check = self.residual is not None and self.min_gain_ratio != -np.inf
        if check and not gain_is_positive(a, a_bar, self.min_gain_ratio):
            self.model_fallback = True
            self.model_fallbacks += 1
            if self._u_prev is not None:
                b = b + (a - a_bar) @ self._u_prev
            a = a_bar
        v = qdd_ref - self.kp * (q - q_ref) - self.kd * (qd - qd_ref)
        try:
            u = np.linalg.solve(a, v - b)
        except np.linalg.LinAlgError:
            u = np.linalg.solve(a_bar, v - b_bar)
        if not np.all(np.isfinite(u)):
            u = np.linalg.solve(a_bar, v - b_bar)
        u = np.clip(u, -self.torque_limit, self.torque_limit)
        self._u_prev = u
        return u
