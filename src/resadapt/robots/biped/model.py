"""RABBIT as MJCF, generated so the plant and the nominal model differ only where we say.

Planar five-link robot, 7 DoF: slide x, slide z and a pitch hinge at the hip give the floating
base; hips and knees are hinges about +y. All motion stays exactly in the x-z plane. Point feet
are small spheres; every other geom also collides with the floor so a fall can be detected.

Contact is tuned towards a rigid, plastic impact and a quiet stance: direct stiffness and
damping (``solref`` = -2e5, -1e3, about critically damped, impact settled in ~20 ms), impedance
0.9-0.95 so the stance foot sits a few tenths of a millimetre into the floor instead of
micro-bouncing (with a near-rigid 0.95-0.99 impedance the foot lost and regained contact every
~15 ms, each time a 20-50 rad/s^2 spike in the output acceleration the learner would see),
high friction with elliptic cones and ``impratio`` so the stance foot does not slip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from resadapt.robots.biped import constants as C
from resadapt.robots.mjcf import floor_geom, grid_asset

SOLREF = "0.004 1"
SOLIMP = "0.9 0.95 0.001"


@dataclass(frozen=True)
class PlantParameters:
    """What the plant changes relative to the nominal model (all 1 = nominal)."""

    body_scale: tuple[float, float, float, float, float] = (1.0,) * 5  # mass & inertia, BODIES
    input_scale: float = 1.0  # delivered torque = input_scale * commanded
    friction: float = 1.0
    torque_limit: float = 150.0  # |commanded| [N m]; inf = unlimited


def _inertial(mass: float, com_z: float, inertia: float) -> str:
    # Only the pitch (y) inertia matters in the plane; the others are small but valid.
    small = 1e-3 * inertia
    return (
        f'<inertial pos="0 0 {com_z:.6g}" mass="{mass:.6g}" '
        f'diaginertia="{inertia:.6g} {inertia:.6g} {small:.6g}"/>'
    )


def _leg(side: str, femur_scale: float, tibia_scale: float, friction: float, rgba: str) -> str:
    lf, lt, r = C.FEMUR_LENGTH_M, C.TIBIA_LENGTH_M, C.FOOT_RADIUS_M
    femur = _inertial(
        C.FEMUR_MASS_KG * femur_scale, -C.FEMUR_COM_FROM_HIP_M, C.FEMUR_INERTIA_KGM2 * femur_scale
    )
    tibia = _inertial(
        C.TIBIA_MASS_KG * tibia_scale, -C.TIBIA_COM_FROM_KNEE_M, C.TIBIA_INERTIA_KGM2 * tibia_scale
    )
    return f"""
      <body name="{side}_femur">
        <joint name="{side}_hip" type="hinge" axis="0 1 0"/>
        {femur}
        <geom name="{side}_femur" type="capsule" fromto="0 0 0 0 0 {-lf + 0.04}" size="0.025"
              rgba="{rgba}"/>
        <body name="{side}_tibia" pos="0 0 {-lf}">
          <joint name="{side}_knee" type="hinge" axis="0 1 0"/>
          {tibia}
          <geom name="{side}_tibia" type="capsule" fromto="0 0 -0.02 0 0 {-lt + 0.04}"
                size="0.02" rgba="{rgba}"/>
          <geom name="{side}_foot" type="sphere" pos="0 0 {-lt + r}" size="{r}"
                friction="{friction} 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
          <site name="{side}_toe" pos="0 0 {-lt + r}" size="0.005"/>
        </body>
      </body>"""


def rabbit_xml(params: PlantParameters | None = None, contact: bool = True) -> str:
    """MJCF text of RABBIT with ``params``; ``contact=False`` for a floating nominal model."""
    p = params or PlantParameters()
    st, sfr, sft, slf, slt = p.body_scale
    torso = _inertial(
        C.TORSO_MASS_KG * st, C.TORSO_COM_FROM_HIP_M, C.TORSO_INERTIA_KGM2 * st
    )
    if math.isfinite(p.torque_limit):
        lim = f'ctrllimited="true" ctrlrange="{-p.torque_limit} {p.torque_limit}"'
    else:
        lim = 'ctrllimited="false"'
    motors = "\n".join(
        f'    <motor name="{j}" joint="{j}" gear="{p.input_scale:.6g}" {lim}/>'
        for j in C.ACTUATED_JOINTS
    )
    right_leg = _leg("right", sfr, sft, p.friction, "0.8 0.3 0.3 1")
    left_leg = _leg("left", slf, slt, p.friction, "0.3 0.5 0.8 1")
    flags = "" if contact else '<flag contact="disable"/>'
    floor = floor_geom('contype="1" conaffinity="2"')
    return f"""
<mujoco model="rabbit">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{C.PHYSICS_TIMESTEP_S}" gravity="0 0 -9.81" integrator="implicitfast"
          cone="elliptic" impratio="10">{flags}</option>
  <visual><global offwidth="960" offheight="540"/></visual>
  <default>
    <geom contype="2" conaffinity="1" condim="3" solref="{SOLREF}" solimp="{SOLIMP}"
          friction="{p.friction} 0.005 0.0001"/>
  </default>
  {grid_asset("0.2 0.3 0.4", "0.3 0.4 0.5", 512)}
  <worldbody>
    <light pos="0 -3 4" dir="0 1 -1" directional="true"/>
    {floor}
    <body name="torso">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="torso_pitch" type="hinge" axis="0 1 0"/>
      {torso}
      <geom name="torso" type="capsule" fromto="0 0 0.05 0 0 {C.TORSO_LENGTH_M}" size="0.04"
            rgba="0.75 0.75 0.8 1"/>
      <site name="hip" pos="0 0 0" size="0.01"/>{right_leg}{left_leg}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


def build_model(params: PlantParameters | None = None, contact: bool = True) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(rabbit_xml(params, contact))


def build_controller_model(params: PlantParameters | None = None) -> mujoco.MjModel:
    """The controller's model of RABBIT: :func:`build_model` without contact, and without the
    geoms, sites and light, which only collide and render. Every body's inertia is its
    ``<inertial>`` element, so the masses, M and h are those of the full model bit for bit
    (tested); its kinematics has 6 bodies to place instead of 6 bodies, 8 geoms and 3 sites."""
    spec = mujoco.MjSpec.from_string(rabbit_xml(params, contact=False))
    for element in (*spec.geoms, *spec.sites, *spec.lights):
        spec.delete(element)
    return spec.compile()
