"""Scratch driver: run RABBIT for one config and print a summary (until ``resadapt run``).

    python scripts/biped_run.py --controller residual --scenario mass2x --set learner.window=10
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from resadapt.experiments.config import apply_overrides, parse_set_arguments
from resadapt.robots.biped import SPEC
from resadapt.sim.loop import run_loop


def run(controller="nominal", scenario=None, sets=None, duration=None, seed=0):
    sc = SPEC.scenario(scenario)
    config = apply_overrides(SPEC.default_config(), {**sc.overrides, **(sets or {})})
    robot = SPEC.build(config, controller, seed)
    result = run_loop(robot, duration or sc.duration_s or SPEC.default_duration_s)
    summary = {
        "controller": controller, "scenario": sc.name, "overrides": sets or {},
        "survived_s": result.survived_s, "fell": result.fell, "fall_reason": result.fall_reason,
        "metrics": robot.metrics(result.series),
        "control_step_us_median": float(np.median(result.control_step_us)),
        "control_step_us_p99": float(np.percentile(result.control_step_us, 99)),
        "realtime_factor": result.realtime_factor,
        "qp_failures": robot.qp_failures, "rejected_samples": robot.rejected_samples,
    }
    return summary, result, robot


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--controller", default="nominal")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default=None, help="write the series to this .npz")
    args = ap.parse_args()
    summary, result, _ = run(args.controller, args.scenario, parse_set_arguments(args.set),
                             args.duration, args.seed)
    if args.save:
        np.savez_compressed(args.save, **result.series)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
