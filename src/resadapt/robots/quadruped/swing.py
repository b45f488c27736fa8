"""Swing legs: Raibert foot placement, a lift-off-to-landing trajectory, joint PD through IK.

Positions are in the *heading frame*: origin at the trunk, axes of the world rotated by the
trunk's yaw, so roll and pitch of the trunk do not tilt the swing targets. They are rotated
into the trunk frame for the leg IK.

Foot placement (motion_imitation's Raibert controller), per leg with hip position ``h``::

    v_hip     = v + w_z (-h_y, h_x)            v_hip_cmd = v_cmd + w_z_cmd (-h_y, h_x)
    target_xy = h_xy + v_hip T_stance / 2 - k (v_hip_cmd - v_hip)
    target_z  = -(height_cmd - foot_radius) - 0.01     (1 cm into the ground: firm landing)

The trajectory warps the phase s so the foot covers 80 % of the way in the first half of the
swing, then eases in: s' = 0.8 sin(pi s) for s <= 1/2, else 0.8 + 0.2 sin(pi (s - 1/2)); x, y
interpolate linearly in s' and z follows the parabola through the lift-off height, the apex
(max(start, end) + swing_height) at s' = 1/2 and the landing height.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel
from .body import K_HIP, K_LATERAL
from .kinematics import leg_ik


@kernel
def _parabola(s, y0, ymid, y1):
    """The parabola through (0, y0), (1/2, ymid), (1, y1), evaluated at s."""
    a = 2.0 * (y0 - 2.0 * ymid + y1)
    b = -3.0 * y0 + 4.0 * ymid - y1
    return a * s * s + b * s + y0


@kernel
def swing_point(phase, start, end, height, out):
    """Foot position along the swing trajectory at ``phase`` in [0, 1]."""
    if phase <= 0.5:
        s = 0.8 * math.sin(phase * math.pi)
    else:
        s = 0.8 + 0.2 * math.sin((phase - 0.5) * math.pi)
    out[0] = (1.0 - s) * start[0] + s * end[0]
    out[1] = (1.0 - s) * start[1] + s * end[1]
    mid = max(end[2], start[2]) + height
    out[2] = _parabola(s, start[2], mid, end[2])


# The swing legs' settings, in one array for the compiled kernels: stance duration [s], Raibert
# gain [s], landing height in the heading frame [m], apex height [m], commanded heading-frame
# velocity (vx, vy [m/s], wz [rad/s]), joint stiffness (3) [N m/rad] and damping (3) [N m s/rad].
S_STANCE_S, S_RAIBERT, S_TARGET_Z, S_APEX, S_VX, S_VY, S_WZ, S_KP, S_KD = 0, 1, 2, 3, 4, 5, 6, 7, 10
N_SWING_SETTINGS = 13


def swing_settings(stance_s, raibert_gain, target_z, swing_height, v_cmd, wz_cmd, kp,
                   kd) -> np.ndarray:
    """The settings array the kernels read (see the ``S_*`` indices)."""
    out = np.zeros(N_SWING_SETTINGS)
    out[S_STANCE_S], out[S_RAIBERT] = stance_s, raibert_gain
    out[S_TARGET_Z], out[S_APEX] = target_z, swing_height
    out[S_VX], out[S_VY], out[S_WZ] = v_cmd[0], v_cmd[1], wz_cmd
    out[S_KP:S_KP + 3] = kp
    out[S_KD:S_KD + 3] = kd
    return out


@kernel
def swing_leg_torques(leg, phase, start_h, vh_x, vh_y, wz, settings, kin, heading, q, qd,
                      out_tau, out_q_des):
    """Joint PD torques of swing leg ``leg`` toward its trajectory point at ``phase``.

    ``start_h`` (3,): the lift-off foot position, (vh_x, vh_y) the trunk's heading-frame
    velocity, ``wz`` its yaw rate; ``kin`` the body's packed leg geometry; ``heading`` (3, 3)
    maps trunk-frame vectors into the heading frame (its transpose takes the target back into
    the trunk frame for the IK). The Raibert targets are about the foot's neutral point under
    the hip (hip plus the lateral thigh offset, ``QuadrupedBody.neutral_feet``).
    """
    end = np.empty(3)
    p_h = np.empty(3)
    p_b = np.empty(3)
    q_leg = np.empty(3)
    hx, hy = kin[leg, K_HIP], kin[leg, K_HIP + 1] + kin[leg, K_LATERAL]
    vhx = vh_x - wz * hy
    vhy = vh_y + wz * hx
    wz_cmd = settings[S_WZ]
    chx = settings[S_VX] - wz_cmd * hy
    chy = settings[S_VY] + wz_cmd * hx
    stance_s, raibert_gain = settings[S_STANCE_S], settings[S_RAIBERT]
    end[0] = hx + vhx * stance_s * 0.5 - raibert_gain * (chx - vhx)
    end[1] = hy + vhy * stance_s * 0.5 - raibert_gain * (chy - vhy)
    end[2] = settings[S_TARGET_Z]
    swing_point(phase, start_h, end, settings[S_APEX], p_h)
    for i in range(3):
        p_b[i] = heading[0, i] * p_h[0] + heading[1, i] * p_h[1] + heading[2, i] * p_h[2]
    leg_ik(p_b, leg, kin, q_leg)
    for j in range(3):
        k = 3 * leg + j
        out_q_des[k] = q_leg[j]
        out_tau[k] = settings[S_KP + j] * (q_leg[j] - q[k]) - settings[S_KD + j] * qd[k]
