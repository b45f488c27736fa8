"""Closed-loop control-step timing and its phase breakdown for one robot (SPEC 6).

    python benchmarks/control_step.py biped|quadruped|arm [--duration S] [--repeats N]
                                      [--scenario NAME] [--set KEY=VALUE ...]

Headline figures (median, p99 [us], realtime factor) come from unprofiled runs; the breakdown
from one more run with the phase timers on (``profile=true`` for the arm and the quadruped,
wrappers from outside for the biped).
"""

from __future__ import annotations

import argparse
import json

from resadapt.experiments.bench import BENCH_SCENARIOS, bench_robot


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("robot", choices=["arm", "biped", "quadruped"])
    p.add_argument("--duration", type=float, default=4.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--scenario", default=None)
    p.add_argument("--set", dest="sets", action="append", default=[])
    args = p.parse_args(argv)
    overrides = dict(s.split("=", 1) for s in args.sets)
    scenario = args.scenario or BENCH_SCENARIOS.get(args.robot, "payload")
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
