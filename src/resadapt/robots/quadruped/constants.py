"""Unitree A1 numbers: the plant (from Unitree's URDF) and the controller's nominal model.

Legs are ordered FR, FL, RR, RL (the URDF's and motion_imitation's order); each leg's joints are
(hip abduction, thigh, calf). ``side`` is -1 for right legs and +1 for left legs.
"""

from __future__ import annotations

import numpy as np

LEG_NAMES = ("FR", "FL", "RR", "RL")
JOINT_NAMES = tuple(f"{leg}_{j}_joint" for leg in LEG_NAMES for j in ("hip", "thigh", "calf"))
N_LEGS = 4
N_JOINTS = 12

# --- the plant's MuJoCo state: a free joint, then the 12 leg joints in LEG_NAMES order -------
# qpos: trunk position [m] (3, world), trunk orientation (unit quaternion w, x, y, z), joints
QPOS_TRUNK_POS = slice(0, 3)
QPOS_TRUNK_QUAT = slice(3, 7)
QPOS_JOINTS = slice(7, 19)  # [rad]
IZ = 2  # qpos index of the trunk height
# qvel: trunk linear velocity [m/s] (world), angular velocity [rad/s] (trunk frame), joints
QVEL_TRUNK_LINEAR = slice(0, 3)
QVEL_TRUNK_ANGULAR = slice(3, 6)
QVEL_JOINTS = slice(6, 18)  # [rad/s]
# the same as start indices, for compiled kernels that read qpos / qvel whole
IQUAT, IJOINT_POS, IJOINT_VEL, IOMEGA = 3, 7, 6, 3

# --- kinematics [m] -----------------------------------------------------------------------
HIP_OFFSETS_BODY = np.array(
    [[0.183, -0.047, 0.0], [0.183, 0.047, 0.0], [-0.183, -0.047, 0.0], [-0.183, 0.047, 0.0]]
)
LEG_SIDE = np.array([-1.0, 1.0, -1.0, 1.0])
THIGH_OFFSET_M = 0.08505  # hip abduction axis to thigh, lateral
THIGH_LENGTH_M = 0.2
CALF_LENGTH_M = 0.2
FOOT_RADIUS_M = 0.02

# --- joint limits [rad] (URDF) ------------------------------------------------------------
HIP_RANGE = (-0.802851, 0.802851)
THIGH_RANGE = (-1.0472, 4.18879)
CALF_RANGE = (-2.69653, -0.916298)
STANDING_POSE = np.array([0.0, 0.9, -1.8])

# --- plant inertial parameters (URDF, a1_description) -------------------------------------
TRUNK_MASS_KG = 4.713
TRUNK_COM_M = (0.012731, 0.002186, 0.000515)
TRUNK_INERTIA = (0.01683993, 0.056579028, 0.064713601, 8.3902e-05, 0.000597679, 2.5134e-05)
HIP_MASS_KG = 0.696
HIP_COM_M = (-0.003311, 0.000635, 3.1e-05)  # left legs; y mirrored for right legs
HIP_INERTIA = (0.000469246, 0.00080749, 0.000552929, 9.409e-06, -3.42e-07, 4.66e-07)
THIGH_MASS_KG = 1.013
THIGH_COM_M = (-0.003237, -0.022327, -0.027326)  # left legs; y mirrored for right legs
THIGH_INERTIA = (0.005529065, 0.005139339, 0.001367788, -4.825e-06, 0.000343869, -2.2448e-05)
CALF_MASS_KG = 0.166
CALF_COM_M = (0.006435, 0.0, -0.107388)
CALF_INERTIA = (0.002997972, 0.003014022, 3.2426e-05, 0.0, -0.000141163, 0.0)
FOOT_MASS_KG = 0.06
FOOT_INERTIA = 9.6e-06
PLANT_MASS_KG = TRUNK_MASS_KG + N_LEGS * (HIP_MASS_KG + THIGH_MASS_KG + CALF_MASS_KG + FOOT_MASS_KG)

TORQUE_LIMIT_NM = 33.5

# --- the controller's nominal single-rigid-body model (motion_imitation's A1 values) -------
NOMINAL_MASS_KG = 108.0 / 9.8  # 11.02 kg: the whole robot lumped into the trunk, a bit light
NOMINAL_INERTIA_BODY = np.diag([0.068, 0.228, 0.256])
GRAVITY = 9.81
