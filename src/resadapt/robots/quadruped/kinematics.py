"""Analytic leg kinematics in the trunk frame: foot position, Jacobian, inverse kinematics.

This is the controller's own kinematic model of a :class:`~.body.QuadrupedBody` (tests check
it against the MuJoCo plant and finite differences). A leg is hip abduction about x at the
hip position ``h``, a lateral offset ``l0`` (signed, + left), then thigh and knee pitch
joints about y with links ``l1`` (thigh) and ``l2`` (knee to foot centre, at the angle ``k``
from the calf's -z axis). In the abduction frame the foot is

    x = -l1 sin(q2) - l2 sin(q2 + q3 + k),   y = l0,   z = -l1 cos(q2) - l2 cos(q2 + q3 + k)

and the trunk-frame foot position is ``h + Rx(q1) [x, y, z]``. Positions are of the foot
centre (the sphere's centre, ``foot_radius`` above the ground in contact). The kernels read
the geometry from the body's packed ``kinematics`` array (columns ``K_*`` of ``body.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel
from .body import K_CALF, K_HIP, K_KNEE, K_LATERAL, K_THIGH, QuadrupedBody


@kernel
def _leg_fk_jac(q1, q2, q3, leg, kin, out_p, out_j):
    """Foot position (3,) and Jacobian (3, 3) of one leg into ``out_p`` / ``out_j``."""
    l0, l1, l2 = kin[leg, K_LATERAL], kin[leg, K_THIGH], kin[leg, K_CALF]
    s2, c2 = math.sin(q2), math.cos(q2)
    q23 = q2 + q3 + kin[leg, K_KNEE]
    s23, c23 = math.sin(q23), math.cos(q23)
    x = -l1 * s2 - l2 * s23
    z = -l1 * c2 - l2 * c23
    dx2 = -l1 * c2 - l2 * c23
    dx3 = -l2 * c23
    dz2 = l1 * s2 + l2 * s23
    dz3 = l2 * s23
    s1, c1 = math.sin(q1), math.cos(q1)
    out_p[0] = kin[leg, K_HIP] + x
    out_p[1] = kin[leg, K_HIP + 1] + c1 * l0 - s1 * z
    out_p[2] = kin[leg, K_HIP + 2] + s1 * l0 + c1 * z
    out_j[0, 0] = 0.0
    out_j[0, 1] = dx2
    out_j[0, 2] = dx3
    out_j[1, 0] = -s1 * l0 - c1 * z
    out_j[1, 1] = -s1 * dz2
    out_j[1, 2] = -s1 * dz3
    out_j[2, 0] = c1 * l0 - s1 * z
    out_j[2, 1] = c1 * dz2
    out_j[2, 2] = c1 * dz3


@kernel
def legs_fk_jac(q, kin, out_p, out_j):
    """All four legs: ``q`` (12,) -> foot positions (4, 3) and Jacobians (4, 3, 3), trunk frame."""
    for leg in range(4):
        _leg_fk_jac(q[3 * leg], q[3 * leg + 1], q[3 * leg + 2], leg, kin, out_p[leg],
                    out_j[leg])


@kernel
def leg_ik(p, leg, kin, out_q):
    """Joint angles (3,) putting the foot of ``leg`` at trunk-frame ``p``; knee bent backwards.

    Unreachable targets are projected onto the workspace (the knee saturates straight/folded).
    """
    l0, l1, l2 = kin[leg, K_LATERAL], kin[leg, K_THIGH], kin[leg, K_CALF]
    px = p[0] - kin[leg, K_HIP]
    py = p[1] - kin[leg, K_HIP + 1]
    pz = p[2] - kin[leg, K_HIP + 2]
    r_yz2 = py * py + pz * pz
    zz2 = r_yz2 - l0 * l0
    if zz2 < 1e-6:
        zz2 = 1e-6
    z = -math.sqrt(zz2)
    d2 = px * px + zz2
    cos3 = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if cos3 > 1.0:
        cos3 = 1.0
    elif cos3 < -1.0:
        cos3 = -1.0
    q3 = -math.acos(cos3)  # the angle between thigh and knee-to-foot line
    q1 = math.atan2(pz, py) - math.atan2(z, l0)
    if q1 > math.pi:
        q1 -= 2.0 * math.pi
    elif q1 < -math.pi:
        q1 += 2.0 * math.pi
    a = l1 + l2 * math.cos(q3)
    b = l2 * math.sin(q3)
    q2 = math.atan2(-px, -z) - math.atan2(b, a)
    out_q[0] = q1
    out_q[1] = q2
    out_q[2] = q3 - kin[leg, K_KNEE]


def _fk(q: np.ndarray, body: QuadrupedBody) -> tuple[np.ndarray, np.ndarray]:
    p = np.empty((4, 3))
    j = np.empty((4, 3, 3))
    legs_fk_jac(np.ascontiguousarray(q, dtype=float), body.kinematics, p, j)
    return p, j


def foot_positions(q: np.ndarray, body: QuadrupedBody) -> np.ndarray:
    """Trunk-frame foot positions (4, 3) [m] of ``body`` for joint angles ``q`` (12,) [rad]."""
    return _fk(q, body)[0]


def foot_jacobians(q: np.ndarray, body: QuadrupedBody) -> np.ndarray:
    """Trunk-frame foot Jacobians d p_foot / d q_leg (4, 3, 3) of ``body`` at ``q`` (12,)."""
    return _fk(q, body)[1]


def inverse_kinematics(p_body: np.ndarray, body: QuadrupedBody) -> np.ndarray:
    """Joint angles (12,) placing the feet of ``body`` at trunk-frame positions (4, 3)."""
    q = np.empty(12)
    p_body = np.ascontiguousarray(p_body, dtype=float)
    for leg in range(4):
        leg_ik(p_body[leg], leg, body.kinematics, q[3 * leg: 3 * leg + 3])
    return q
