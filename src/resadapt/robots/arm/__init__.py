"""A 2-DoF planar arm under computed-torque control with an unknown payload (SPEC 3.1)."""

from resadapt.robots.arm.robot import build
from resadapt.robots.arm.scenarios import SCENARIOS, default_config
from resadapt.robots.spec import RobotSpec

SPEC = RobotSpec(
    name="arm",
    description="2-DoF planar arm, computed-torque control, unknown payload on the end link",
    default_config=default_config,
    scenarios=SCENARIOS,
    default_scenario="payload",
    default_duration_s=10.0,
    build=build,
    metric_names=("rms_tracking_error", "rms_torque"),
)
