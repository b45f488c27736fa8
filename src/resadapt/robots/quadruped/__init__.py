"""Unitree A1 trotting with a stance force QP, carrying payloads (SPEC 3.3, paper III-B)."""

from resadapt.robots.quadruped.config import default_config
from resadapt.robots.quadruped.robot import METRIC_NAMES, build
from resadapt.robots.quadruped.scenarios import SCENARIOS
from resadapt.robots.spec import RobotSpec, imported_later

SPEC = RobotSpec(
    name="quadruped",
    description="Unitree A1 trot, stance force QP at 500 Hz, unknown payload on the trunk",
    default_config=default_config,
    scenarios=SCENARIOS,
    default_scenario="no-payload",
    default_duration_s=10.0,
    build=build,
    metric_names=METRIC_NAMES,
    paper_figure=imported_later("resadapt.robots.quadruped.plots", "plot_comparison"),
)
