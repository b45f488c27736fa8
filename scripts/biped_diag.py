"""Diagnostics for RABBIT runs: the learner's labels and parameters against the plant's own terms.

    python scripts/biped_diag.py --controller residual --scenario mass2x --save /tmp/r.npz
    python scripts/biped_diag.py --scenario mass2x --plot /tmp/fall.png --window 8.8,9.9 \
        --set impact_window=keep --set clf.smooth_weight=0 ...   # the earlier settings
    python scripts/biped_diag.py --oracle ...   # controller uses the PLANT's model (upper bound)

Records, every control step, a_bar/b_bar (nominal), a_true/b_true (the plant's model with the
stance foot pinned, at the same state), the learned weight/bias, each learned label (before the
sample filter) and the feet's normal forces [N] (stance, swing). ``label_error`` in the plot is
the label minus what the plant's pinned model says it should be.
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
    ap.add_argument("--plot", default=None, help="write a diagnostic figure (png)")
    ap.add_argument("--window", default=None, help="t0,t1 [s] of the figure (default: all)")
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
                             "learned", "foot_force")}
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
        extra["foot_force"].append([touch[st], touch[1 - st]])
        extra["learned"].append(float(learned))
        extra["label"].append(labels[-1].copy() if labels else np.full(4, np.nan))
        return rec

    robot.record = record
    result = run_loop(robot, args.duration)
    m = robot.metrics(result.series)
    print(json.dumps({"survived_s": result.survived_s, "fall": result.fall_reason,
                      "qp_failures": robot.qp_failures, **m,
                      "step_us_median": float(np.median(result.control_step_us))}))
    out = dict(result.series)
    for k, v in extra.items():
        if v:
            out[k] = np.array(v)
    if args.save:
        np.savez_compressed(args.save, **out)
    if args.plot:
        window = tuple(float(x) for x in args.window.split(",")) if args.window else None
        plot(out, args.plot, window, title=f"{args.controller} / {args.scenario} {args.set}")


def label_error(s: dict) -> np.ndarray:
    """|label - plant-model label| per step [rad/s^2] (NaN where nothing was learned)."""
    err = np.full(len(s["t"]), np.nan)
    if "label" not in s:
        return err
    k = np.flatnonzero(s["learned"] > 0)
    k = k[k > 0]
    d_w = s["a_true"][k - 1] - s["a_bar"][k - 1]
    d_b = s["b_true"][k - 1] - s["b_bar"][k - 1]
    truth = np.einsum("tij,tj->ti", d_w, s["u"][k - 1]) + d_b
    err[k] = np.linalg.norm(s["label"][k] - truth, axis=1)
    return err


def plot(s: dict, path: str, window=None, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = s["t"]
    m = np.ones(len(t), bool) if window is None else (t >= window[0]) & (t <= window[1])
    fig, ax = plt.subplots(6, 1, figsize=(11, 13), sharex=True)
    names = ("stance hip", "stance knee", "swing hip", "swing knee")
    for i in range(4):
        ax[0].plot(t[m], s["y"][m, i], lw=0.8, label=names[i])
        ax[1].plot(t[m], s["torque"][m, i], lw=0.6, label=("R hip", "R knee", "L hip", "L knee")[i])
    ax[0].set_ylabel("y [rad]")
    ax[1].set_ylabel("torque [N m]")
    ax[2].semilogy(t[m], np.maximum(s["V"][m], 1e-6), lw=0.8, label="V")
    ax[2].semilogy(t[m], np.maximum(np.nan_to_num(s["slack"][m]), 1e-9), lw=0.6, label="slack")
    ax[2].set_ylabel("V, slack")
    ax[3].plot(t[m], s["residual_weight_norm"][m], lw=0.8, label="|W|")
    ax[3].plot(t[m], s["residual_bias_norm"][m] / 10.0, lw=0.8, label="|b| / 10")
    ax[3].set_ylabel("residual")
    ax[4].semilogy(t[m], label_error(s)[m], ".", ms=1.5)
    ax[4].set_ylabel("|label error|\n[rad/s^2]")
    ax[5].plot(t[m], s["foot_force"][m, 0], lw=0.6)
    ax[5].set_ylabel("stance foot\nnormal force [N]")
    ax[5].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper left", fontsize=7, ncol=4)
    stance = s["stance"]
    for i in np.flatnonzero(np.diff(stance) != 0) + 1:
        if m[i]:
            for a in ax:
                a.axvline(t[i], color="k", lw=0.3, alpha=0.4)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
