"""Stamp overhead on the biped: closed-loop step medians [us] of four variants, alternating
(bench.control_step.alternating_step_medians), residual controller, bench scenario (nominal):
plain (unprofiled), stamps (the kernel writes its stamps into an array, no Python profiler),
true (profile=true: stamps + StampProfiler around control), phases (profile=phases)."""
import json
import sys

import numpy as np

from resadapt._compiled import clock_cost_ns
from resadapt.config import apply_overrides
from resadapt.experiments.bench.control_step import alternating_step_medians
from resadapt.robots.biped import SPEC
from resadapt.robots.biped.robot import BipedRobot


def make(variant):
    profile = {"plain": "false", "stamps": "false", "true": "true", "phases": "phases"}[variant]
    robot = BipedRobot(apply_overrides(SPEC.default_config(), {"profile": profile}),
                       "residual", 0)
    if variant == "stamps":
        robot.controller.stamp_into(np.zeros(7, dtype=np.int64))
    return robot


rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 5
medians = alternating_step_medians(make, ("plain", "stamps", "true", "phases"), rounds=rounds,
                                   duration_s=2.0, warm_s=1.0)
print(json.dumps({"clock_cost_ns": round(clock_cost_ns(), 2), "rounds": rounds,
                  "medians_us": medians}))
