"""MJCF of the arm, generated so the plant and the nominal model differ only where we say.

The plant carries an unknown point-like payload at the tip of link 2; the nominal model (the
controller's "black box") is the same arm without it.
"""

from __future__ import annotations

import mujoco

from resadapt.robots.arm.constants import (
    JOINT_DAMPING_NMS,
    LINK_LENGTH_M,
    LINK_MASS_KG,
    PHYSICS_TIMESTEP_S,
)


def _link_inertia(mass_kg: float, length_m: float) -> float:
    """Slender rod about its centre [kg m^2]."""
    return mass_kg * length_m**2 / 12.0


def arm_xml(payload_mass_kg: float = 0.0, mass_scale: float = 1.0) -> str:
    l1, l2 = LINK_LENGTH_M
    m1, m2 = (m * mass_scale for m in LINK_MASS_KG)
    i1, i2 = _link_inertia(m1, l1), _link_inertia(m2, l2)
    payload = max(payload_mass_kg, 0.0)
    payload_body = ""
    if payload > 0.0:
        ip = max(payload * 0.03**2 * 0.4, 1e-9)  # 3 cm solid sphere
        payload_body = f"""
          <body name="payload" pos="{l2} 0 0">
            <inertial pos="0 0 0" mass="{payload}" diaginertia="{ip} {ip} {ip}"/>
            <geom type="sphere" size="0.04" rgba="0.9 0.5 0.1 1" contype="0" conaffinity="0"/>
          </body>"""
    return f"""
<mujoco model="arm2">
  <option timestep="{PHYSICS_TIMESTEP_S}" gravity="0 0 -9.81" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 -2 2" dir="0 1 -1"/>
    <camera name="side" pos="0 -2.2 0" xyaxes="1 0 0 0 0 1"/>
    <body name="link1" pos="0 0 0">
      <joint name="shoulder" type="hinge" axis="0 -1 0" damping="{JOINT_DAMPING_NMS}"/>
      <inertial pos="{l1 / 2} 0 0" mass="{m1}" diaginertia="1e-4 {i1} {i1}"/>
      <geom type="capsule" fromto="0 0 0 {l1} 0 0" size="0.03" rgba="0.3 0.4 0.8 1"
            contype="0" conaffinity="0"/>
      <body name="link2" pos="{l1} 0 0">
        <joint name="elbow" type="hinge" axis="0 -1 0" damping="{JOINT_DAMPING_NMS}"/>
        <inertial pos="{l2 / 2} 0 0" mass="{m2}" diaginertia="1e-4 {i2} {i2}"/>
        <geom type="capsule" fromto="0 0 0 {l2} 0 0" size="0.025" rgba="0.3 0.7 0.5 1"
              contype="0" conaffinity="0"/>{payload_body}
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder" gear="1"/>
    <motor name="elbow" joint="elbow" gear="1"/>
  </actuator>
</mujoco>
"""


def build_model(payload_mass_kg: float = 0.0, mass_scale: float = 1.0) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(arm_xml(payload_mass_kg, mass_scale))
