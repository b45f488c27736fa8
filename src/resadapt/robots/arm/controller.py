"""Computed-torque control of the arm, with an optional online residual.

The output is the joint vector itself (y = q - q_ref, so ydd = qdd - qdd_ref and the residual of
ydd is the residual of qdd). The law is input-output linearisation with PD on the error:

    v = qdd_ref - Kp (q - q_ref) - Kd (qd - qd_ref),    u = a^-1 (v - b)

with (a, b) the nominal terms, or the nominal plus learned residual (paper eqs. 3 and 18).

The residual is one :class:`~resadapt.learning.step.ResidualStep`: each step it learns the last
step's sample from the finite-difference joint acceleration, corrects the nominal terms and
checks the corrected gain. a = M^-1 is symmetric positive definite for any real arm, and
u = a^-1 (...) blows up as the corrected gain nears singularity (a window whose torques barely
vary pins the weight poorly), so the gain check is :class:`SymmetricGainCheck`
(``min_gain_ratio``, default 0; ``-inf`` turns it off): when it fails, the step uses the nominal
gain with the corrected model's value at the last input as offset (counted in the step's
``fallbacks``).
"""

from __future__ import annotations

import numpy as np

from resadapt.control.mujoco_nominal import MujocoJointSpaceModel
from resadapt.learning.step import ResidualStep


class ComputedTorqueController:
    """Torques [N m] from joint readings; learns its residual when given a ``ResidualStep``."""

    def __init__(
        self,
        nominal: MujocoJointSpaceModel,
        kp: float,
        kd: float,
        torque_limit: float,
        dt: float,
        residual: ResidualStep | None = None,
    ):
        self.nominal = nominal
        self.kp, self.kd = kp, kd
        self.torque_limit = torque_limit
        self.dt = float(dt)
        self.residual = residual
        self._qd_prev: np.ndarray | None = None

    @property
    def model_fallback(self) -> bool:
        """This step's corrected gain failed the gain check."""
        return self.residual is not None and self.residual.fallback

    def learn_and_correct(self, qd: np.ndarray, fresh: bool, a_bar: np.ndarray,
                          b_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Label the last step's sample with qdd = (qd - qd_prev) / dt, learn it, and return
        this step's corrected, gain-checked model."""
        ydd = None if self._qd_prev is None else (qd - self._qd_prev) / self.dt
        self._qd_prev = qd
        return self.residual.update(ydd, a_bar, b_bar, fresh)

    def torque(self, q, qd, q_ref, qd_ref, qdd_ref, fresh: bool = True) -> np.ndarray:
        """Torque [N m] for this step (``fresh`` False: the reading is a held one)."""
        a_bar, b_bar = self.nominal.terms(q, qd)
        if self.residual is None:
            a, b = a_bar, b_bar
        else:
            a, b = self.learn_and_correct(qd, fresh, a_bar, b_bar)
        v = qdd_ref - self.kp * (q - q_ref) - self.kd * (qd - qd_ref)
        try:
            u = np.linalg.solve(a, v - b)
        except np.linalg.LinAlgError:
            u = np.linalg.solve(a_bar, v - b_bar)
        if not np.all(np.isfinite(u)):
            u = np.linalg.solve(a_bar, v - b_bar)
        u = np.clip(u, -self.torque_limit, self.torque_limit)
        if self.residual is not None:
            self.residual.hold(u)
        return u
