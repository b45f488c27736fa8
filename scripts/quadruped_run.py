"""Scratch driver for the quadruped until `resadapt run` lands.

    python scripts/quadruped_run.py CONTROLLER [SCENARIO] [KEY=VALUE ...] [--duration S]
        [--plot PATH] [--save PATH.npz]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from resadapt.experiments.config import apply_overrides, parse_set_arguments
from resadapt.robots.quadruped import SPEC
from resadapt.sim.loop import run_loop


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("controller", choices=["nominal", "residual"])
    ap.add_argument("scenario", nargs="?", default=None)
    ap.add_argument("sets", nargs="*")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", default=None)
    ap.add_argument("--save", default=None)
    args = ap.parse_args()
    scenario = SPEC.scenario(args.scenario)
    overrides = {**scenario.overrides, **parse_set_arguments(args.sets)}
    config = apply_overrides(SPEC.default_config(), overrides)
    duration = args.duration or scenario.duration_s or SPEC.default_duration_s
    robot = SPEC.build(config, args.controller, args.seed)
    res = run_loop(robot, duration)
    metrics = robot.metrics(res.series)
    out = {
        "controller": args.controller, "scenario": scenario.name, "overrides": overrides,
        "survived_s": round(res.survived_s, 3), "fell": res.fell, "fall_reason": res.fall_reason,
        "metrics": {k: round(v, 4) for k, v in metrics.items()},
        "step_us_median": round(float(np.median(res.control_step_us)), 1),
        "step_us_p99": round(float(np.percentile(res.control_step_us, 99)), 1),
        "realtime_factor": round(res.realtime_factor, 2),
        "qp_failures": robot.qp_failures, "rejected_samples": robot.rejected_samples,
        "model_fallbacks": robot.controller.model_fallbacks,
    }
    print(json.dumps(out))
    if args.save:
        np.savez_compressed(args.save, **res.series)
    if args.plot:
        from resadapt.robots.quadruped.plots import plot_comparison

        plot_comparison({args.controller: res.series}, args.plot)


if __name__ == "__main__":
    main()
