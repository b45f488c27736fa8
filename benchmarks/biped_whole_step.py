"""RABBIT's control step: the whole step in one compiled call against the parts one by one.

    python benchmarks/biped_whole_step.py [--rounds N] [--duration S] [--controller NAME]

Two figures, on the bench scenario (nominal plant, residual controller by default):

- ``step_us_median``: the closed-loop control step median [us] with ``BipedController.update``
  (the whole step in one compiled call, ``controller.residual_step_kernel``) and with
  ``update_by_phase`` (outputs and model, the residual step's update, the QP's one-call
  ``solve_and_take``, ``hold``: three compiled calls and the Python between them, the path of
  b0899ee). ``rounds`` fresh robot pairs, alternating; medians over rounds.
- ``in_loop_us`` (whole-step path): where one step's time goes, timed in the loop with clock
  readings around the kernel call, the controller's ``update`` and the robot's ``control``
  (each wrapper adds ~0.1-0.3 us to the part around it): the compiled call, the controller's
  Python around it (guard, record, window collection), the robot's (reading, touchdown test).
- ``in_loop_parts_us`` (the parts' path): the same for ``model_terms``, ``learn_and_correct``,
  the QP's ``solve_and_take``, the residual step's ``hold``, the rest of ``update`` and of
  ``control``.

Both paths compute the same numbers bit for bit (tests/robots/biped/test_biped_fused.py).
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from resadapt.experiments.bench.control_step import alternating_step_medians
from resadapt.robots.biped import SPEC
from resadapt.robots.biped import controller as biped_controller
from resadapt.sim.loop import run_loop


def _robot(controller: str, whole: bool):
    robot = SPEC.build(SPEC.default_config(), controller, 0)
    if not whole:
        robot.controller.update = robot.controller.update_by_phase
    return robot


def _in_loop(controller: str, duration: float) -> dict:
    """Medians [us] of the kernel call, the rest of ``update`` and the rest of ``control``."""
    clock = time.perf_counter
    robot = _robot(controller, True)
    c = robot.controller
    name = "nominal_step_kernel" if c.residual is None else "residual_step_kernel"
    kernel = getattr(biped_controller, name)
    kernel_s, update_s, control_s = [], [], []

    def timed_kernel(*args):
        t0 = clock()
        out = kernel(*args)
        kernel_s.append(clock() - t0)
        return out

    update, control = c.update, robot.control

    def timed_update(*args):
        t0 = clock()
        out = update(*args)
        update_s.append(clock() - t0)
        return out

    def timed_control():
        t0 = clock()
        control()
        control_s.append(clock() - t0)

    c.update, robot.control = timed_update, timed_control
    setattr(biped_controller, name, timed_kernel)
    try:
        run_loop(robot, duration)
    finally:
        setattr(biped_controller, name, kernel)
    n = len(kernel_s)  # the first steps take the parts (binding, the first held sample)
    k = np.array(kernel_s) * 1e6
    u = np.array(update_s[-n:]) * 1e6
    s = np.array(control_s[-n:]) * 1e6
    return {"kernel": round(float(np.median(k)), 2),
            "update_python": round(float(np.median(u - k)), 2),
            "robot_python": round(float(np.median(s - u)), 2),
            "control": round(float(np.median(s)), 2), "steps": n}


def _in_loop_parts(controller: str, duration: float) -> dict:
    """Medians [us] of each part of ``update_by_phase`` timed in the loop, and the rest."""
    clock = time.perf_counter
    robot = _robot(controller, False)
    c = robot.controller
    owners = {"model_terms": c, "learn_and_correct": c, "solve_and_take": c.qp,
              "hold": c.residual}
    times: dict[str, list[float]] = {name: [] for name in (*owners, "update", "control")}
    for name, owner in owners.items():
        if owner is None:
            continue
        fn = getattr(owner, name)

        def timed(*args, fn=fn, name=name):
            t0 = clock()
            out = fn(*args)
            times[name].append(clock() - t0)
            return out

        setattr(owner, name, timed)
    update, control = c.update, robot.control

    def timed_update(*args):
        t0 = clock()
        out = update(*args)
        times["update"].append(clock() - t0)
        return out

    def timed_control():
        t0 = clock()
        control()
        times["control"].append(clock() - t0)

    c.update, robot.control = timed_update, timed_control
    run_loop(robot, duration)
    arrays = {k: np.array(v) * 1e6 for k, v in times.items() if v}
    out = {k: round(float(np.median(v)), 2) for k, v in arrays.items()
           if k not in ("update", "control")}
    parts = sum(v for k, v in arrays.items() if k not in ("update", "control"))
    out["update_python"] = round(float(np.median(arrays["update"] - parts)), 2)
    out["robot_python"] = round(float(np.median(arrays["control"] - arrays["update"])), 2)
    out["control"] = round(float(np.median(arrays["control"])), 2)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--duration", type=float, default=4.0)
    p.add_argument("--controller", default="residual")
    args = p.parse_args(argv)

    steps = alternating_step_medians(lambda whole: _robot(args.controller, whole),
                                     (True, False), args.rounds, args.duration, warm_s=1.0)
    whole_us, parts_us = float(np.median(steps[True])), float(np.median(steps[False]))
    print(json.dumps({
        "controller": args.controller,
        "step_us_median": {"whole": round(whole_us, 2), "parts": round(parts_us, 2),
                           "whole_per_round": [round(x, 2) for x in steps[True]],
                           "parts_per_round": [round(x, 2) for x in steps[False]]},
        "step_ratio_whole_over_parts": round(whole_us / parts_us, 3),
        "in_loop_us": _in_loop(args.controller, args.duration),
        "in_loop_parts_us": _in_loop_parts(args.controller, args.duration),
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
