"""The A1 plant as MJCF, written from Unitree's URDF numbers (see ``constants.py``).

Primitive geoms only (no meshes), torque motors with ``ctrlrange = +-torque_limit``, spherical
feet, and a ``payload`` body fixed to the trunk whose mass the run changes over time through
``model.body_mass`` / ``model.body_inertia`` (MuJoCo reads both every step in ``mj_comPos``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from resadapt.robots.mjcf import floor_geom, grid_asset

from . import constants as c

PAYLOAD_BOX_HALF_M = (0.06, 0.05, 0.03)  # the payload is a box of these half-sizes


def _vec(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _mirror(com, inertia, side: float):
    """URDF left-leg com / inertia mirrored to the right side (y -> -y)."""
    x, y, z = com
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    if side > 0:
        return (x, y, z), inertia
    return (x, -y, z), (ixx, iyy, izz, -ixy, ixz, -iyz)


def payload_inertia_diag(mass_kg: float) -> np.ndarray:
    """Inertia [kg m^2] of the solid payload box about its centre."""
    a, b, h = (2 * s for s in PAYLOAD_BOX_HALF_M)
    return mass_kg / 12.0 * np.array([b * b + h * h, a * a + h * h, a * a + b * b])


def _leg_xml(i: int) -> str:
    name = c.LEG_NAMES[i]
    side = c.LEG_SIDE[i]
    hip = c.HIP_OFFSETS_BODY[i]
    hip_com, hip_inertia = _mirror(c.HIP_COM_M, c.HIP_INERTIA, side)
    if hip[0] < 0:  # rear hips are mirrored front to back in the URDF
        hip_com = (-hip_com[0], hip_com[1], hip_com[2])
    thigh_com, thigh_inertia = _mirror(c.THIGH_COM_M, c.THIGH_INERTIA, side)
    l0 = side * c.THIGH_OFFSET_M
    return f"""
      <body name="{name}_hip" pos="{_vec(hip)}">
        <inertial mass="{c.HIP_MASS_KG}" pos="{_vec(hip_com)}" fullinertia="{_vec(hip_inertia)}"/>
        <joint name="{name}_hip_joint" class="abduction"/>
        <geom class="link" type="cylinder" size="0.046 0.02" pos="0 {0.045 * side:.3f} 0"
              quat="0.7071068 0.7071068 0 0"/>
        <body name="{name}_thigh" pos="0 {l0:.6f} 0">
          <inertial mass="{c.THIGH_MASS_KG}" pos="{_vec(thigh_com)}"
                    fullinertia="{_vec(thigh_inertia)}"/>
          <joint name="{name}_thigh_joint" class="thigh"/>
          <geom class="link" type="capsule" size="0.015" fromto="0 0 0 0 0 -{c.THIGH_LENGTH_M}"/>
          <body name="{name}_calf" pos="0 0 -{c.THIGH_LENGTH_M}">
            <inertial mass="{c.CALF_MASS_KG}" pos="{_vec(c.CALF_COM_M)}"
                      fullinertia="{_vec(c.CALF_INERTIA)}"/>
            <joint name="{name}_calf_joint" class="calf"/>
            <geom class="link" type="capsule" size="0.01"
                  fromto="0 0 0 0 0 -{c.CALF_LENGTH_M - 0.02:.3f}"/>
            <body name="{name}_foot" pos="0 0 -{c.CALF_LENGTH_M}">
              <inertial mass="{c.FOOT_MASS_KG}" pos="0 0 0" diaginertia="{_vec([c.FOOT_INERTIA] * 3)}"/>
              <geom name="{name}_foot" class="foot"/>
              <site name="{name}_foot" size="0.005"/>
            </body>
          </body>
        </body>
      </body>"""


def model_xml(friction: float = 0.8, torque_limit: float = c.TORQUE_LIMIT_NM,
              timestep: float = 0.001, payload_offset=(0.0, 0.0, 0.09)) -> str:
    """MJCF text of the A1 plant. ``torque_limit=inf`` leaves the motors unlimited."""
    limited = math.isfinite(torque_limit)
    ctrl = f'ctrlrange="{-torque_limit} {torque_limit}"' if limited else 'ctrllimited="false"'
    legs = "".join(_leg_xml(i) for i in range(4))
    actuators = "\n".join(
        f'    <motor name="{j.removesuffix("_joint")}" joint="{j}" gear="1" {ctrl}/>'
        for j in c.JOINT_NAMES
    )
    trunk_inertia = c.TRUNK_INERTIA
    box = PAYLOAD_BOX_HALF_M
    floor = floor_geom(f'friction="{friction} 0.02 0.01" contype="1" conaffinity="1" condim="3"')
    return f"""<mujoco model="a1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast"/>
  <size memory="2M"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <default>
    <joint damping="0.05" armature="0.005" frictionloss="0.0"/>
    <default class="abduction"><joint axis="1 0 0" range="{c.HIP_RANGE[0]} {c.HIP_RANGE[1]}"/></default>
    <default class="thigh"><joint axis="0 1 0" range="{c.THIGH_RANGE[0]} {c.THIGH_RANGE[1]}"/></default>
    <default class="calf"><joint axis="0 1 0" range="{c.CALF_RANGE[0]} {c.CALF_RANGE[1]}"/></default>
    <default class="link"><geom contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1" mass="0"/></default>
    <default class="foot">
      <geom type="sphere" size="{c.FOOT_RADIUS_M}" friction="{friction} 0.02 0.01" condim="3"
            contype="1" conaffinity="0" rgba="0.1 0.1 0.1 1" mass="0"/>
    </default>
  </default>
  {grid_asset("0.25 0.3 0.35", "0.35 0.4 0.45", 300)}
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    {floor}
    <body name="trunk" pos="0 0 0.3">
      <freejoint name="root"/>
      <inertial mass="{c.TRUNK_MASS_KG}" pos="{_vec(c.TRUNK_COM_M)}" fullinertia="{_vec(trunk_inertia)}"/>
      <geom name="trunk" type="box" size="0.1335 0.097 0.057" contype="1" conaffinity="0"
            rgba="0.55 0.55 0.6 1" mass="0"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <body name="payload" pos="{_vec(payload_offset)}">
        <inertial mass="1e-6" pos="0 0 0" diaginertia="1e-9 1e-9 1e-9"/>
        <geom name="payload" type="box" size="{_vec(box)}" contype="0" conaffinity="0"
              rgba="0.8 0.3 0.2 1" mass="0"/>
      </body>{legs}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
  <sensor>
    <accelerometer name="imu_acc" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
  </sensor>
</mujoco>
"""


def load_plant(friction: float = 0.8, torque_limit: float = c.TORQUE_LIMIT_NM,
               timestep: float = 0.001, payload_offset=(0.0, 0.0, 0.09)):
    """Compiled ``(MjModel, MjData)`` of the A1."""
    model = mujoco.MjModel.from_xml_string(
        model_xml(friction, torque_limit, timestep, payload_offset)
    )
    return model, mujoco.MjData(model)


def set_payload_mass(model, body_id: int, mass_kg: float) -> None:
    """Set the payload's mass and (box) inertia in place; takes effect at the next step."""
    model.body_mass[body_id] = mass_kg
    model.body_inertia[body_id] = payload_inertia_diag(mass_kg) + 1e-9
