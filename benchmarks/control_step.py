"""Closed-loop control-step timing and its phase breakdown for one robot.

    python benchmarks/control_step.py ROBOT [--duration S] [--repeats N]
                                      [--scenario NAME] [--set KEY=VALUE ...]

Headline figures (median, p99 [us], realtime factor) come from unprofiled runs; the breakdown
from one more run with ``profile=true`` (the step's own clock stamps, or its phase timers:
``breakdown_source``, see ``resadapt.experiments.bench.control_step``). The scenario defaults
to the robot's bench scenario, or its default scenario if it has none (the arm). For example
the A1 with the Kalman estimator, noisy sensors and the linear-only residual::

    python benchmarks/control_step.py quadruped --set estimator=kalman --set learn=linear
"""

from __future__ import annotations

import argparse
import json

from resadapt.experiments.bench import bench_robot
from resadapt.robots import ROBOT_NAMES, get_robot


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("robot", choices=ROBOT_NAMES)
    p.add_argument("--duration", type=float, default=4.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--scenario", default=None)
    p.add_argument("--set", dest="sets", action="append", default=[])
    args = p.parse_args(argv)
    overrides = dict(s.split("=", 1) for s in args.sets)
    spec = get_robot(args.robot)
    scenario = args.scenario or spec.bench_scenario or spec.default_scenario
    result = bench_robot(args.robot, args.duration, args.repeats, scenario=scenario,
                         overrides=overrides)
    print(f"{args.robot} {scenario}: median {result['control_step_us_median']} us, "
          f"p99 {result['control_step_us_p99']} us, realtime x{result['realtime_factor']}")
    for phase, us in (result.get("breakdown_us") or {}).items():
        print(f"  {phase:<14} {us:8.2f} us")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
