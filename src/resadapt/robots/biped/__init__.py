"""RABBIT, a planar five-link biped, with HZD virtual constraints and a CLF-QP (SPEC 3.2)."""

from resadapt.robots.biped.robot import build
from resadapt.robots.biped.scenarios import SCENARIOS, default_config
from resadapt.robots.spec import RobotSpec, imported_later

SPEC = RobotSpec(
    name="biped",
    description="RABBIT planar biped, HZD virtual constraints + CLF-QP, 1 kHz",
    default_config=default_config,
    scenarios=SCENARIOS,
    default_scenario="nominal",
    default_duration_s=20.0,
    build=build,
    metric_names=("steps", "rms_output_error", "rms_torque", "peak_torque",
                  "mean_forward_speed", "model_fallback_fraction"),
    paper_figure=imported_later("resadapt.robots.biped.plots", "plot_comparison"),
)
