"""Diagnostics for RABBIT runs: the learner's labels and parameters against the plant's own terms.

    python scripts/biped_diag.py --controller residual --scenario mass2x --save /tmp/r.npz
    python scripts/biped_diag.py --oracle ...   # controller uses the PLANT's model (upper bound)

Records, every control step, a_bar/b_bar (nominal), a_true/b_true (the plant's model with the
stance foot pinned, at the same state), the learned weight/bias and each learned label.
"""

from __future__ import annotations

import argparse
import json

import mujoco
import numpy as np

from resadapt.experiments.config import apply_overrides, parse_set_arguments
from resadapt.robots.biped import SPEC
from resadapt.robots.biped.dynamics import NominalDynamics
from resadapt.robots.biped.model import PlantParameters, build_model
from resadapt.sim.loop import run_loop


def plant_dynamics(config) -> NominalDynamics:
    p = PlantParameters(body_scale=config.mass_scale.body_scale(),
                        input_scale=config.input_scale)
    return NominalDynamics(build_model(p, contact=False))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--controller", default="residual")
    ap.add_argument("--scenario", default="nominal")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--oracle", action="store_true")
    ap.add_argument("--save", default=None)
    ap.add_argument("--solref", default=None, help="override the contact solref (experiments)")
    ap.add_argument("--solimp", default=None, help="override the contact solimp (experiments)")
    args = ap.parse_args()
    import resadapt.robots.biped.model as model_mod

    if args.solref:
        model_mod.SOLREF = args.solref
    if args.solimp:
        model_mod.SOLIMP = args.solimp
    sc = SPEC.scenario(args.scenario)
    config = apply_overrides(SPEC.default_config(),
                             {**sc.overrides, **parse_set_arguments(args.set)})
    robot = SPEC.build(config, args.controller, 0)
    true_dyn = plant_dynamics(config)
    if args.oracle:
        robot.nominal = plant_dynamics(config)
    extra = {k: [] for k in ("a_bar", "b_bar", "a_true", "b_true", "W", "bias", "u", "label",
                             "learned", "contact")}
    labels = []
    if robot.residual is not None:
        orig = robot.residual.learn

        def learn(stance, u, ydd, a_bar, b_bar):
            labels.append(np.asarray(ydd) - a_bar @ u - b_bar)
            return orig(stance, u, ydd, a_bar, b_bar)

        robot.residual.learn = learn
    orig_record = robot.record

    count = [0]

    def record():
        learned = len(labels) > count[0]
        count[0] = len(labels)
        rec = orig_record()
        d = robot.data
        a_t, b_t = true_dyn.terms(d.qpos, d.qvel, robot.stance, robot._jac_y, robot._jy_dqd)
        extra["a_true"].append(a_t.copy())
        extra["b_true"].append(b_t.copy())
        extra["a_bar"].append(robot._prev_a.copy())
        extra["b_bar"].append(robot._prev_b.copy())
        if robot.residual is not None:
            extra["W"].append(robot.residual.weight)
            extra["bias"].append(robot.residual.bias)
        extra["u"].append(robot._u.copy())
        feet = robot._foot_geom
        touch = [0.0, 0.0]
        f6 = np.zeros(6)
        for i in range(d.ncon):
            g = d.contact.geom1[i], d.contact.geom2[i]
            for side in (0, 1):
                if feet[side] in g:
                    mujoco.mj_contactForce(robot.model, d, i, f6)
                    touch[side] += f6[0]
        st = robot.stance
        extra["contact"].append([touch[st], touch[1 - st]])
        extra["learned"].append(float(learned))
        extra["label"].append(labels[-1].copy() if labels else np.full(4, np.nan))
        return rec

    robot.record = record
    result = run_loop(robot, args.duration)
    m = robot.metrics(result.series)
    print(json.dumps({"survived_s": result.survived_s, "fall": result.fall_reason,
                      "qp_failures": robot.qp_failures, **m,
                      "step_us_median": float(np.median(result.control_step_us))}))
    if args.save:
        out = dict(result.series)
        for k, v in extra.items():
            if v:
                out[k] = np.array(v)
        np.savez_compressed(args.save, **out)


if __name__ == "__main__":
    main()
