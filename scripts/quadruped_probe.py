"""Diagnostic driver: one run with the learner's internals recorded every step.

    python scripts/quadruped_probe.py CONTROLLER SCENARIO OUT.npz [KEY=VALUE ...] [--duration S]

Saves the run's series plus, for the residual: weight (d x 6, in the learner's units), bias,
covariate and label of the last learned sample, and the smallest eigenvalue of the symmetric
part of a_bar^-1/2 (D_bar + D_res) a_bar^-1/2 (1 for the nominal model).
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
    ap.add_argument("controller")
    ap.add_argument("scenario")
    ap.add_argument("out")
    ap.add_argument("sets", nargs="*")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    scenario = SPEC.scenario(args.scenario)
    overrides = {**scenario.overrides, **parse_set_arguments(args.sets)}
    config = apply_overrides(SPEC.default_config(), overrides)
    duration = args.duration or scenario.duration_s or SPEC.default_duration_s
    robot = SPEC.build(config, args.controller, args.seed)
    ctrl = robot.controller
    extra: dict[str, list] = {"W": [], "b": [], "u": [], "label": [], "min_eig": [],
                              "a_used": [], "b_used": []}

    extra.update({"wrench": [], "a_bar": [], "b_bar": [], "vel6": []})

    def on_step(i):
        extra["wrench"].append(ctrl.wrench.copy())
        extra["a_bar"].append(ctrl.a_bar.copy())
        extra["b_bar"].append(ctrl.b_bar.copy())
        # velocity after the step (ground truth): world linear and world angular
        rot = robot.data.xmat[robot.trunk_id].reshape(3, 3)
        extra["vel6"].append(np.concatenate([robot.data.qvel[:3],
                                             rot @ robot.data.qvel[3:6]]))
        if robot.residual is None:
            return
        extra["W"].append(robot.residual.weight.copy())
        extra["b"].append(robot.residual.bias.copy())
        extra["a_used"].append(ctrl.a.copy())
        extra["b_used"].append(ctrl.b.copy())
        extra["min_eig"].append(getattr(ctrl, "last_min_eig", np.nan))
        lw = getattr(ctrl, "last_label", None)
        extra["label"].append(np.full(6, np.nan) if lw is None else lw.copy())
        lu = getattr(ctrl, "last_covariate", None)
        extra["u"].append(np.full(6, np.nan) if lu is None else lu.copy())

    res = run_loop(robot, duration, on_step=on_step)
    metrics = robot.metrics(res.series)
    out = {
        "survived_s": round(res.survived_s, 3), "fell": res.fell, "fall_reason": res.fall_reason,
        "metrics": {k: round(v, 4) for k, v in metrics.items()},
        "step_us_median": round(float(np.median(res.control_step_us)), 1),
        "qp_failures": robot.qp_failures,
        "fallbacks": ctrl.model_fallbacks,
    }
    print(json.dumps(out))
    arrays = dict(res.series)
    for k, v in extra.items():
        if v:
            arrays["probe_" + k] = np.array(v)
    np.savez_compressed(args.out, **arrays)


if __name__ == "__main__":
    main()
