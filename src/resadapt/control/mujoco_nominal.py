"""A MuJoCo model as the controller's black-box nominal model (paper Sec. V).

For a fully actuated system with joint-space outputs, the control-affine terms are

    qdd = a(q, qd) u + b(q, qd),   a = M^-1 B,   b = -M^-1 (c(q, qd) + g(q))

with M the joint-space inertia and ``qfrc_bias`` = c + g from MuJoCo. The model holds its own
MjData, so evaluating it never touches the plant.
"""

from __future__ import annotations

import mujoco
import numpy as np


class MujocoJointSpaceModel:
    """Nominal ``a`` (nv x nu) and ``b`` (nv) of a MuJoCo model at a given state."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.data = mujoco.MjData(model)
        nv, nu = model.nv, model.nu
        self._M = np.zeros((nv, nv))
        # Actuation matrix B (nv x nu), constant for joint motors with gear.
        self._B = np.zeros((nv, nu))
        for i in range(nu):
            dof = model.jnt_dofadr[model.actuator_trnid[i, 0]]
            self._B[dof, i] = model.actuator_gear[i, 0]

    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a, b) such that qdd = a u + b under this model [1/(kg m^2)], [rad/s^2]."""
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        mujoco.mj_fullM(self.model, d, self._M)
        m_inv = np.linalg.inv(self._M)
        passive = d.qfrc_passive
        return m_inv @ self._B, m_inv @ (passive - d.qfrc_bias)
