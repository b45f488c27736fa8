"""RABBIT's published parameters and the MuJoCo joint conventions used here.

Masses, lengths, centres of mass and inertias are those of Chevallereau et al. 2003 / the
Westervelt et al. 2007 book as shipped with the public FROST ``five_link_walker`` example
(``data/rabbit_reference_gait.json``, key ``rabbit_parameters``).

Joint conventions (MuJoCo model, ``qpos`` order)::

    x [m], z [m]        hip position (slide joints; z is the hip height)
    torso_pitch [rad]   torso angle from vertical, positive leaning forward (+x), hinge +y
    right_hip, right_knee, left_hip, left_knee [rad]

A hip angle of 0 means the femur hangs straight down; a knee angle of 0 means a straight leg.
FROST's convention (the reference gait's) has links pointing along +z, so its hip angle is
ours plus pi; knees and torso are the same. :func:`from_frost` converts.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np

TORSO_MASS_KG = 12.0
TORSO_LENGTH_M = 0.63
TORSO_COM_FROM_HIP_M = 0.24
TORSO_INERTIA_KGM2 = 1.33  # about the COM, pitch axis

FEMUR_MASS_KG = 6.8
FEMUR_LENGTH_M = 0.4
FEMUR_COM_FROM_HIP_M = 0.11
FEMUR_INERTIA_KGM2 = 0.47

TIBIA_MASS_KG = 3.2
TIBIA_LENGTH_M = 0.4
TIBIA_COM_FROM_KNEE_M = 0.24
TIBIA_INERTIA_KGM2 = 0.20

FOOT_RADIUS_M = 0.01  # small sphere: a point foot with a contact patch MuJoCo can handle

PHYSICS_TIMESTEP_S = 0.0005
CONTROL_PERIOD_S = 0.001

BODIES = ("torso", "right_femur", "right_tibia", "left_femur", "left_tibia")
ACTUATED_JOINTS = ("right_hip", "right_knee", "left_hip", "left_knee")
NQ = 7

# qpos indices (named accessors are on BipedState; these are for the kernels).
IX, IZ, IPITCH = 0, 1, 2
RIGHT, LEFT = 0, 1  # stance labels, as recorded in the ``stance`` channel

REFERENCE_GAIT_FILE = "rabbit_reference_gait.json"


def load_json(name: str) -> dict:
    """A JSON file shipped in ``resadapt/robots/biped/data``."""
    text = resources.files("resadapt.robots.biped").joinpath("data").joinpath(name).read_text()
    return json.loads(text)


def from_frost(q_frost) -> np.ndarray:
    """FROST coordinates [x, z, torso, q1R, q2R, q1L, q2L] -> our qpos (hips minus pi)."""
    q = np.array(q_frost, dtype=float)
    q[3] -= math.pi
    q[5] -= math.pi
    return q
