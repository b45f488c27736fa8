"""RABBIT's control step, fused vs unfused, measured in one process.

    python benchmarks/biped_step.py [--rounds N] [--duration S] [--controller NAME]

Two figures, each an interleaved comparison so that a busy machine slows both sides alike:

- ``step``: the closed-loop control step median [us] of the bench scenario (nominal plant,
  residual controller by default) fused (the outputs-and-model call
  ``BipedController.model_terms`` -> ``controller.model_kernel``, and the QP's build and
  solve in one call, ``ClfQp.solve`` -> ``clf_qp.build_and_solve_kernel``) and unfused, the
  same controller told to take the separate calls (``nominal.table = None``:
  ``outputs.update``, then ``mj_forward`` + ``mj_solveM`` through the Python bindings between
  the numba kernels; and ``ClfQp.build`` then ``InPlaceQP.solve``), as before the fusion.
  ``rounds`` fresh robot pairs, alternating; medians over rounds.
- ``model``: the outputs-and-model part alone at one recorded state, each side called in a
  tight loop: the fused call, and the unfused sequence (outputs kernel, bindings path).

Both sides compute the same numbers bit for bit (tests/robots/biped/test_biped_fused.py).
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from resadapt.experiments.bench.control_step import alternating_step_medians
from resadapt.robots.biped import SPEC
from resadapt.sim.loop import run_loop


def _robot(controller: str, fused: bool):
    robot = SPEC.build(SPEC.default_config(), controller, 0)
    if not fused:
        c = robot.controller
        c.nominal.table = None
        c.qp.build = c.qp.build  # an instance attribute: ClfQp.solve takes the separate calls
    return robot


def _loop_us(fn, n: int, repeats: int = 5) -> float:
    """Best of ``repeats`` mean times [us] of ``n`` calls."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return float(best * 1e6)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--duration", type=float, default=2.0)
    p.add_argument("--controller", default="residual")
    args = p.parse_args(argv)

    steps = alternating_step_medians(lambda fused: _robot(args.controller, fused),
                                     (True, False), args.rounds, args.duration, warm_s=0.5)

    robot = _robot(args.controller, True)
    run_loop(robot, 0.5)  # a state mid-walk
    c = robot.controller
    q, qd, stance = robot.data.qpos.copy(), robot.data.qvel.copy(), c.stance
    out, nominal = c.outputs, c.nominal
    table = nominal.table

    def fused_call():
        c.model_terms(q, qd, True)

    def unfused_call():
        out.update(q, qd, stance, True)
        nominal.terms_bindings(q, qd, stance, out.jac_y, out.jy_dqd)

    model = {}
    for _ in range(3):  # interleaved blocks
        for name, fn in (("fused", fused_call), ("bindings", unfused_call)):
            nominal.table = table
            model.setdefault(name, []).append(_loop_us(fn, 5000))

    fused_us = float(np.median(steps[True]))
    plain_us = float(np.median(steps[False]))
    m_fused, m_plain = float(np.median(model["fused"])), float(np.median(model["bindings"]))
    print(json.dumps({
        "controller": args.controller,
        "step_us_median": {"fused": round(fused_us, 2), "unfused": round(plain_us, 2),
                           "fused_per_round": [round(x, 2) for x in steps[True]],
                           "unfused_per_round": [round(x, 2) for x in steps[False]]},
        "step_ratio_fused_over_unfused": round(fused_us / plain_us, 3),
        "model_us": {"fused": round(m_fused, 3), "bindings": round(m_plain, 3)},
        "model_ratio_fused_over_bindings": round(m_fused / m_plain, 3),
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
