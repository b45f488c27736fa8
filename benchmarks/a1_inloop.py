"""Where the A1's fused control step spends its time in the closed loop, call by call.

    python benchmarks/a1_inloop.py [--steps N] [--rounds R] [--set KEY=VALUE ...]

Two robots of the same configuration (residual controller, the bench scenario plus ``--set``)
are stepped alternately, as the run loop steps one (control, record, physics, fall check):
one plain, the other with a clock around each call its step makes (in a tree with the whole
step, its one compiled call ``whole_step_at`` and, on the steps a leg lifts off, ``rest_step_at``;
before it, the controller's two compiled calls ``plan_step_at`` and ``solve_and_drive_at``, the
residual's ``update`` and ``hold``, the QP object's ``step_table`` and ``record_step``; in a tree
before the address table, ``plan_step``, ``legs_at`` and the QP's ``solve``; a clock on the
residual's or the QP's methods would take the whole step's robot off its path, so a whole-step
tree times its kernels only). The plain robot gives the step's
median [us]; the timed one the median of each call, and ``glue``, the rest of its step (the
Python of ``QuadrupedRobot.control`` and ``TrotController.compute`` between the calls, with
the timers' own cost, about 0.1 us per call). In the loop every call costs 2-4x what it costs
repeated hot: MuJoCo's step in between evicts the caches (docs/results/speeda1.md). Which
robot steps first alternates by round (the second sees warmer caches, ~0.6 us). Prints one
JSON object: medians over rounds.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from resadapt.config import apply_overrides, parse_set_arguments
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped import controller as controller_module

# the controller's compiled calls its Python makes: the address-table step's, or (a tree
# before it) the ones of the step with array arguments, whose QP call is inside qp.solve
WHOLE = hasattr(controller_module, "whole_step_at")
KERNELS = (("whole_step_at", "rest_step_at") if WHOLE
           else ("plan_step_at", "solve_and_drive_at") if hasattr(controller_module, "plan_step_at")
           else ("plan_step", "legs_at"))
QP_METHODS = () if WHOLE else tuple(
    name for name in ("step_table", "record_step", "solve")
    if name != "solve" or not hasattr(controller_module, "plan_step_at"))
RESIDUAL_METHODS = () if WHOLE else ("update", "hold")


def _timed(f, out: list):
    clock = time.perf_counter_ns

    def call(*args):
        t0 = clock()
        result = f(*args)
        out.append(clock() - t0)
        return result

    return call


def _robot(overrides: dict):
    return SPEC.build(apply_overrides(SPEC.default_config(), overrides), "residual", 0)


def measure(overrides: dict, steps: int, timed_first: bool, warm: int = 300) -> dict[str, float]:
    """One round: the plain step's median and the timed robot's per-call medians [us]."""
    plain, timed = _robot(overrides), _robot(overrides)
    for robot in (plain, timed):  # load the kernels before any global is replaced
        robot.control()
    calls: dict[str, list] = {}
    residual, qp = timed.residual, timed.controller.qp
    for owner, label, name in (*((residual, "residual", m) for m in RESIDUAL_METHODS),
                               *((qp, "qp", m) for m in QP_METHODS)):
        if hasattr(owner, name):
            calls[f"{label}.{name}"] = []
            setattr(owner, name, _timed(getattr(owner, name), calls[f"{label}.{name}"]))
    # the controller's kernels are module globals: timed while the timed robot steps
    kernels = {name: getattr(controller_module, name) for name in KERNELS}
    for name in KERNELS:
        calls[name] = []
    wrapped = {name: _timed(f, calls[name]) for name, f in kernels.items()}
    order = ((timed, "timed", wrapped), (plain, "plain", kernels))
    if not timed_first:
        order = order[::-1]
    steps_us = {"plain": [], "timed": []}
    per_call = {name: [] for name in calls}  # each call's time per timed step (0: not made)
    clock = time.perf_counter_ns
    try:
        for i in range(warm + steps):
            for robot, key, functions in order:
                for name, f in functions.items():
                    setattr(controller_module, name, f)
                before = {name: len(values) for name, values in calls.items()}
                t0 = clock()
                robot.control()
                dt = clock() - t0
                robot.record()
                robot.advance()
                robot.fall_reason()
                if i >= warm:
                    steps_us[key].append(dt / 1e3)
                    if key == "timed":
                        for name, values in calls.items():
                            per_call[name].append(sum(values[before[name]:]) / 1e3)
    finally:
        for name, f in kernels.items():
            setattr(controller_module, name, f)
    if not np.array_equal(plain.controller.tau, timed.controller.tau):
        raise RuntimeError("the timed robot computed other torques than the plain one")
    out = {"step": float(np.median(steps_us["plain"])),
           "timed_step": float(np.median(steps_us["timed"]))}
    per_step = np.zeros(len(steps_us["timed"]))
    for name, values in per_call.items():
        values = np.array(values)
        out[name] = float(np.median(values))
        per_step += values
    out["glue"] = float(np.median(np.array(steps_us["timed"]) - per_step))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    overrides = parse_set_arguments(args.sets)
    rounds = [measure(overrides, args.steps, k % 2 == 1) for k in range(args.rounds)]
    print(json.dumps({"overrides": overrides, "steps": args.steps, "rounds": args.rounds,
                      **{k: round(float(np.median([r[k] for r in rounds])), 2)
                         for k in rounds[0]}}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
