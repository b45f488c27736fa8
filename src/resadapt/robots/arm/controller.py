"""Computed-torque control of the arm, with an optional online residual.

The output is the joint vector itself (y = q - q_ref, so ydd = qdd - qdd_ref and the residual of
ydd is the residual of qdd). The law is input-output linearisation with PD on the error:

    v = qdd_ref - Kp (q - q_ref) - Kd (qd - qd_ref),    u = a^-1 (v - b)

with (a, b) the nominal terms, or the nominal plus learned residual (paper eqs. 3 and 18).
"""

from __future__ import annotations

import numpy as np

from resadapt.control.mujoco_nominal import MujocoJointSpaceModel
from resadapt.learning import ResidualModel


class ComputedTorqueController:
    def __init__(
        self,
        nominal: MujocoJointSpaceModel,
        kp: float,
        kd: float,
        torque_limit: float,
        residual: ResidualModel | None = None,
    ):
        self.nominal = nominal
        self.kp, self.kd = kp, kd
        self.torque_limit = torque_limit
        self.residual = residual
        self.a = self.b = None

    def torque(self, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """Torque [N m] for this step; also leaves the (nominal) terms used in ``a_bar``..."""
        a_bar, b_bar = self.nominal.terms(q, qd)
        self.a_bar, self.b_bar = a_bar, b_bar
        a, b = (a_bar, b_bar) if self.residual is None else self.residual.correct(a_bar, b_bar)
        v = qdd_ref - self.kp * (q - q_ref) - self.kd * (qd - qd_ref)
        try:
            u = np.linalg.solve(a, v - b)
        except np.linalg.LinAlgError:
            u = np.linalg.solve(a_bar, v - b_bar)
        if not np.all(np.isfinite(u)):
            u = np.linalg.solve(a_bar, v - b_bar)
        return np.clip(u, -self.torque_limit, self.torque_limit)
