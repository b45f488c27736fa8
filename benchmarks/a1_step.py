"""The A1's control step, fused vs phase by phase, measured in one process.

    python benchmarks/a1_step.py [--steps N] [--rounds R] [--set KEY=VALUE ...]

Two robots of the same configuration (residual controller, the bench scenario's settings plus
``--set``) are stepped alternately, one control step each in turn, so that a busy machine
slows both alike: one runs the fused step (``TrotController.phase_by_phase = False``: the
whole step in one compiled call, ``whole_step_at``, or where that does not apply the two-call
step), the other the same kernels one call per phase (what ``profile=phases`` times). Both
compute the same numbers bit for bit (tests/robots/quadruped/test_quadruped_fused.py).
Figures: the median control step [us] of each, and the median of the per-step differences, per
round; medians over rounds. Prints one JSON object. The comparison with an older tree is a
separate process each (docs/results/speed-a1.md).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from resadapt.config import apply_overrides, parse_set_arguments
from resadapt.robots.quadruped import SPEC


def _robot(overrides: dict, phase_by_phase: bool):
    robot = SPEC.build(apply_overrides(SPEC.default_config(), overrides), "residual", 0)
    robot.controller.phase_by_phase = phase_by_phase
    return robot


def paired_steps_us(overrides: dict, steps: int, warm: int = 300) -> tuple[np.ndarray, ...]:
    """Control-step times [us] of a fused and a phase-by-phase robot stepped alternately."""
    robots = (_robot(overrides, False), _robot(overrides, True))
    times = (np.empty(steps), np.empty(steps))
    clock = time.perf_counter
    for i in range(warm + steps):
        for robot, out in zip(robots, times, strict=True):
            t0 = clock()
            robot.control()
            dt = clock() - t0
            robot.record()
            robot.advance()
            if i >= warm:
                out[i - warm] = dt * 1e6
    return times


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    overrides = parse_set_arguments(args.sets)
    rounds = [paired_steps_us(overrides, args.steps) for _ in range(args.rounds)]
    fused = [float(np.median(f)) for f, _ in rounds]
    phased = [float(np.median(ph)) for _, ph in rounds]
    saved = [float(np.median(ph - f)) for f, ph in rounds]
    print(json.dumps({
        "overrides": overrides, "steps": args.steps, "rounds": args.rounds,
        "fused_us_median": round(float(np.median(fused)), 2),
        "phase_by_phase_us_median": round(float(np.median(phased)), 2),
        "paired_saving_us_median": round(float(np.median(saved)), 2),
        "per_round": {"fused": [round(x, 2) for x in fused],
                      "phase_by_phase": [round(x, 2) for x in phased]},
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
