"""Analytic A1 leg kinematics in the trunk frame: foot position, Jacobian, inverse kinematics.

This is the controller's own kinematic model (tests check it against the MuJoCo plant and
finite differences). A leg is hip abduction about x at ``HIP_OFFSETS_BODY[leg]``, a lateral
offset ``side * THIGH_OFFSET_M``, then thigh and calf pitch joints about y with links of
``THIGH_LENGTH_M`` and ``CALF_LENGTH_M``. In the abduction frame the foot is

    x = -l1 sin(q2) - l2 sin(q2 + q3),   y = side l0,   z = -l1 cos(q2) - l2 cos(q2 + q3)

and the trunk-frame foot position is ``hip + Rx(q1) [x, y, z]``. Positions are of the foot
centre (the sphere's centre, ``FOOT_RADIUS_M`` above the ground in contact).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .constants import CALF_LENGTH_M, HIP_OFFSETS_BODY, LEG_SIDE, THIGH_LENGTH_M, THIGH_OFFSET_M

_HIPS = np.ascontiguousarray(HIP_OFFSETS_BODY)
_SIDES = np.ascontiguousarray(LEG_SIDE)
_L0, _L1, _L2 = THIGH_OFFSET_M, THIGH_LENGTH_M, CALF_LENGTH_M


@njit(cache=True)
def _leg_fk_jac(q1, q2, q3, leg, hips, sides, out_p, out_j):
    """Foot position (3,) and Jacobian (3, 3) of one leg into ``out_p`` / ``out_j``."""
    l0 = sides[leg] * _L0
    s2, c2 = math.sin(q2), math.cos(q2)
    s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
    x = -_L1 * s2 - _L2 * s23
    z = -_L1 * c2 - _L2 * c23
    dx2 = -_L1 * c2 - _L2 * c23
    dx3 = -_L2 * c23
    dz2 = _L1 * s2 + _L2 * s23
    dz3 = _L2 * s23
    s1, c1 = math.sin(q1), math.cos(q1)
    out_p[0] = hips[leg, 0] + x
    out_p[1] = hips[leg, 1] + c1 * l0 - s1 * z
    out_p[2] = hips[leg, 2] + s1 * l0 + c1 * z
    out_j[0, 0] = 0.0
    out_j[0, 1] = dx2
    out_j[0, 2] = dx3
    out_j[1, 0] = -s1 * l0 - c1 * z
    out_j[1, 1] = -s1 * dz2
    out_j[1, 2] = -s1 * dz3
    out_j[2, 0] = c1 * l0 - s1 * z
    out_j[2, 1] = c1 * dz2
    out_j[2, 2] = c1 * dz3


@njit(cache=True)
def legs_fk_jac(q, out_p, out_j):
    """All four legs: ``q`` (12,) -> foot positions (4, 3) and Jacobians (4, 3, 3), trunk frame."""
    for leg in range(4):
        _leg_fk_jac(q[3 * leg], q[3 * leg + 1], q[3 * leg + 2], leg, _HIPS, _SIDES,
                    out_p[leg], out_j[leg])


@njit(cache=True)
def leg_ik(p, leg, out_q):
    """Joint angles (3,) putting the foot of ``leg`` at trunk-frame ``p``; knee bent backwards.

    Unreachable targets are projected onto the workspace (the knee saturates straight/folded).
    """
    l0 = _SIDES[leg] * _L0
    px = p[0] - _HIPS[leg, 0]
    py = p[1] - _HIPS[leg, 1]
    pz = p[2] - _HIPS[leg, 2]
    r_yz2 = py * py + pz * pz
    zz2 = r_yz2 - l0 * l0
    if zz2 < 1e-6:
        zz2 = 1e-6
    z = -math.sqrt(zz2)
    d2 = px * px + zz2
    cos3 = (d2 - _L1 * _L1 - _L2 * _L2) / (2.0 * _L1 * _L2)
    if cos3 > 1.0:
        cos3 = 1.0
    elif cos3 < -1.0:
        cos3 = -1.0
    q3 = -math.acos(cos3)
    q1 = math.atan2(pz, py) - math.atan2(z, l0)
    if q1 > math.pi:
        q1 -= 2.0 * math.pi
    elif q1 < -math.pi:
        q1 += 2.0 * math.pi
    a = _L1 + _L2 * math.cos(q3)
    b = _L2 * math.sin(q3)
    q2 = math.atan2(-px, -z) - math.atan2(b, a)
    out_q[0] = q1
    out_q[1] = q2
    out_q[2] = q3


def foot_positions(q: np.ndarray) -> np.ndarray:
    """Trunk-frame foot positions (4, 3) [m] for joint angles ``q`` (12,) [rad]."""
    p = np.empty((4, 3))
    j = np.empty((4, 3, 3))
    legs_fk_jac(np.ascontiguousarray(q, dtype=float), p, j)
    return p


def foot_jacobians(q: np.ndarray) -> np.ndarray:
    """Trunk-frame foot Jacobians d p_foot / d q_leg (4, 3, 3) for ``q`` (12,) [rad]."""
    p = np.empty((4, 3))
    j = np.empty((4, 3, 3))
    legs_fk_jac(np.ascontiguousarray(q, dtype=float), p, j)
    return j


def inverse_kinematics(p_body: np.ndarray) -> np.ndarray:
    """Joint angles (12,) placing the feet at trunk-frame positions ``p_body`` (4, 3)."""
    q = np.empty(12)
    p_body = np.ascontiguousarray(p_body, dtype=float)
    for leg in range(4):
        leg_ik(p_body[leg], leg, q[3 * leg: 3 * leg + 3])
    return q
