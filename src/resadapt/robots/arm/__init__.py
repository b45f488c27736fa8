"""A 2-DoF planar arm under computed-torque control with an unknown payload: the smallest
plant on which the residual learner can be seen to work."""

from resadapt.robots.arm.robot import build
from resadapt.robots.arm.scenarios import SCENARIOS, default_config
from resadapt.robots.spec import (
    PAYLOAD_PANEL,
    RESIDUAL_PANEL,
    Camera,
    Panel,
    RobotSpec,
    TableColumn,
)

# The arm's motors have no limit, so the commanded torque is the applied one.
SPEC = RobotSpec(
    name="arm",
    description="2-DoF planar arm, computed-torque control, unknown payload on the end link",
    default_config=default_config,
    scenarios=SCENARIOS,
    default_scenario="payload",
    default_duration_s=10.0,
    build=build,
    metric_names=("rms_tracking_error", "rms_torque"),
    panels=(
        Panel("tracking error", ("tracking_error",), "rad"),
        Panel("commanded torque", ("torque",), "N m", "maxabs"),
        RESIDUAL_PANEL, PAYLOAD_PANEL,
    ),
    table_columns=(TableColumn("tracking error", "rms_tracking_error", "rad"),
                   TableColumn("rms commanded torque", "rms_torque", "N m")),
    units={"tracking_error": "rad", "torque": "N m", "q": "rad", "q_ref": "rad",
           "payload_mass": "kg", "rms_tracking_error": "rad", "rms_torque": "N m"},
    # the arm is fixed at the origin: a still camera sees its whole workspace
    camera=Camera(body=None, lookat=(0.0, 0.0, 0.0), distance=2.6, azimuth=90.0,
                  elevation=-5.0),
    bench_scenario=None,
    verdict="tracked",
)
