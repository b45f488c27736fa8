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
from numba import njit

from .constants import HIP_OFFSETS_BODY, LEG_SIDE, THIGH_OFFSET_M
from .kinematics import leg_ik

# Hip positions including the lateral thigh offset: where the foot sits under a straight leg.
NEUTRAL_FEET_BODY = HIP_OFFSETS_BODY + np.outer(LEG_SIDE, [0.0, THIGH_OFFSET_M, 0.0])


@njit(cache=True)
def _parabola(s, y0, ymid, y1):
    """The parabola through (0, y0), (1/2, ymid), (1, y1), evaluated at s."""
    a = 2.0 * (y0 - 2.0 * ymid + y1)
    b = -3.0 * y0 + 4.0 * ymid - y1
    return a * s * s + b * s + y0


@njit(cache=True)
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


@njit(cache=True)
def swing_torques(swing, phase, start_h, v_h, wz, v_cmd, wz_cmd, stance_s, raibert_gain,
                  target_z, swing_height, rot_body_from_h, q, qd, kp, kd, neutral,
                  out_tau, out_q_des):
    """Joint PD torques for swing legs (other legs untouched) toward their trajectory points.

    ``rot_body_from_h`` (3, 3) maps heading-frame vectors into the trunk frame.
    """
    end = np.empty(3)
    p_h = np.empty(3)
    p_b = np.empty(3)
    q_leg = np.empty(3)
    for leg in range(4):
        if not swing[leg]:
            continue
        hx, hy = neutral[leg, 0], neutral[leg, 1]
        vhx = v_h[0] - wz * hy
        vhy = v_h[1] + wz * hx
        chx = v_cmd[0] - wz_cmd * hy
        chy = v_cmd[1] + wz_cmd * hx
        end[0] = hx + vhx * stance_s * 0.5 - raibert_gain * (chx - vhx)
        end[1] = hy + vhy * stance_s * 0.5 - raibert_gain * (chy - vhy)
        end[2] = target_z
        swing_point(phase[leg], start_h[leg], end, swing_height, p_h)
        for i in range(3):
            p_b[i] = (rot_body_from_h[i, 0] * p_h[0] + rot_body_from_h[i, 1] * p_h[1]
                      + rot_body_from_h[i, 2] * p_h[2])
        leg_ik(p_b, leg, q_leg)
        for j in range(3):
            k = 3 * leg + j
            out_q_des[k] = q_leg[j]
            out_tau[k] = kp[j] * (q_leg[j] - q[k]) - kd[j] * qd[k]
