"""Diagnostic driver: one quadruped run with the residual's internals recorded every step.

    python scripts/quadruped_probe.py CONTROLLER SCENARIO [KEY=VALUE ...] [--duration S]
        [--save OUT.npz] [--plot OUT.png] [--window T0,T1]

Records, besides the run's series: the wrench u = G f, a_bar, b_bar and the simulator's
(linear, angular) world velocity after each step (so labels can be recomputed offline), and
for the residual its weight and bias (learner units) and the smallest eigenvalue of the
symmetric part of S (D_bar + D_res) S, S = a_bar^(-1/2) (1 for the nominal model, <= 0 when
the gain check falls back). Prints a JSON line with the metrics, fallbacks and the median
normalized corrected gain.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from resadapt.experiments.config import apply_overrides, parse_set_arguments
from resadapt.robots.quadruped import SPEC
from resadapt.sim.loop import run_loop

AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def normalized_gains(a_bar: np.ndarray, weight: np.ndarray, u_scale: np.ndarray):
    """(S (a_bar + D_res) S per step, min eigenvalue of its symmetric part per step)."""
    rows = weight.shape[1]
    out = np.empty_like(a_bar)
    lam = np.empty(a_bar.shape[0])
    for i in range(a_bar.shape[0]):
        a = a_bar[i].copy()
        a[:rows] += weight[i] * u_scale
        ev, vec = np.linalg.eigh(0.5 * (a_bar[i] + a_bar[i].T))
        s = vec @ np.diag(ev ** -0.5) @ vec.T
        out[i] = s @ a @ s
        lam[i] = np.linalg.eigvalsh(0.5 * (out[i] + out[i].T))[0]
    return out, lam


def plot(series: dict, extra: dict, path: str, window) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = series["t"]
    sel = (t >= window[0]) & (t <= window[1])
    dt = float(t[1] - t[0])
    vel = extra["vel6"]
    acc = np.vstack([np.zeros((1, 6)), np.diff(vel, axis=0) / dt])
    label = acc - (np.einsum("tij,tj->ti", extra["a_bar"], extra["wrench"]) + extra["b_bar"])
    have_res = "weight" in extra
    fig, ax = plt.subplots(8 if have_res else 5, 1, figsize=(11, 20 if have_res else 12),
                           sharex=True)
    ax[0].plot(t[sel], series["vx"][sel], label="vx")
    ax[0].plot(t[sel], series["vx_cmd"][sel], "k--", label="command")
    ax[0].set_ylabel("vx [m/s]")
    ax[1].plot(t[sel], series["height"][sel])
    ax[1].plot(t[sel], series["height_cmd"][sel], "k--")
    ax[1].set_ylabel("height [m]")
    ax[2].plot(t[sel], series["roll"][sel], label="roll")
    ax[2].plot(t[sel], series["pitch"][sel], label="pitch")
    ax[2].set_ylabel("[rad]")
    ax[3].plot(t[sel], np.abs(series["torque_cmd"][sel]).max(axis=1), label="commanded")
    ax[3].plot(t[sel], np.abs(series["torque"][sel]).max(axis=1), label="applied")
    ax[3].set_ylabel("max |tau| [N m]")
    for i in range(3):
        ax[4].plot(t[sel], label[sel, i], lw=0.7, label=f"label {AXES[i]}")
    ax[4].set_ylabel("linear labels [m/s^2]")
    if have_res:
        ax[5].plot(t[sel], extra["min_eig"][sel])
        ax[5].axhline(0.0, color="k", lw=0.8)
        ax[5].set_ylabel("min eig sym(S a S)")
        ax[5].set_ylim(-1.0, 1.5)
        m = extra["normalized_gain"]
        for i in range(6):
            ax[6].plot(t[sel], m[sel, i, i] - 1.0, label=f"{AXES[i]}")
        ax[6].set_ylabel("S D_res S diagonal")
        ax[6].set_ylim(-1.5, 1.0)
        for i in range(extra["bias"].shape[1]):
            ax[7].plot(t[sel], extra["bias"][sel, i], label=f"b {AXES[i]}")
        ax[7].set_ylabel("bias")
    for a in ax:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, ncol=6, loc="upper right")
    ax[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=70)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("controller", choices=["nominal", "residual"])
    ap.add_argument("scenario")
    ap.add_argument("sets", nargs="*")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default=None)
    ap.add_argument("--plot", default=None)
    ap.add_argument("--window", default="0,1e9", help="time window of the plot [s]: T0,T1")
    args = ap.parse_args()
    scenario = SPEC.scenario(args.scenario)
    overrides = {**scenario.overrides, **parse_set_arguments(args.sets)}
    config = apply_overrides(SPEC.default_config(), overrides)
    duration = args.duration or scenario.duration_s or SPEC.default_duration_s
    robot = SPEC.build(config, args.controller, args.seed)
    ctrl = robot.controller
    extra: dict[str, list] = {"wrench": [], "a_bar": [], "b_bar": [], "vel6": []}
    if robot.residual is not None:
        extra.update({"weight": [], "bias": []})

    def on_step(_i):
        extra["wrench"].append(ctrl.wrench.copy())
        extra["a_bar"].append(ctrl.a_bar.copy())
        extra["b_bar"].append(ctrl.b_bar.copy())
        rot = robot.data.xmat[robot.trunk_id].reshape(3, 3)
        extra["vel6"].append(np.concatenate([robot.data.qvel[:3], rot @ robot.data.qvel[3:6]]))
        if robot.residual is not None:
            extra["weight"].append(robot.residual.weight)
            extra["bias"].append(robot.residual.bias)

    res = run_loop(robot, duration, on_step=on_step)
    arrays = {k: np.array(v) for k, v in extra.items()}
    out = {
        "survived_s": round(res.survived_s, 3), "fell": res.fell, "fall_reason": res.fall_reason,
        "metrics": {k: round(v, 4) for k, v in robot.metrics(res.series).items()},
        "step_us_median": round(float(np.median(res.control_step_us)), 1),
        "qp_failures": robot.qp_failures, "model_fallbacks": ctrl.model_fallbacks,
    }
    if robot.residual is not None:
        gains, lam = normalized_gains(arrays["a_bar"], arrays["weight"], ctrl.u_scale)
        arrays["normalized_gain"], arrays["min_eig"] = gains, lam
        late = res.series["t"] >= 1.0
        if late.any():
            out["median_normalized_gain_diag"] = np.round(
                np.median(gains[late], axis=0).diagonal(), 3).tolist()
            out["min_eig_p1_p50"] = np.round(np.percentile(lam[late], [1, 50]), 3).tolist()
    print(json.dumps(out))
    if args.save:
        np.savez_compressed(args.save, **res.series, **{"probe_" + k: v for k, v in arrays.items()})
    if args.plot:
        plot(res.series, arrays, args.plot, [float(x) for x in args.window.split(",")])


if __name__ == "__main__":
    main()
