"""The figures of docs/results/roll.md: the A1's roll loop at 12 kg, default vs opt-in roll unit.

    PYTHONPATH=src MUJOCO_GL=egl python docs/results/roll/figure.py [OUT_DIR]

Runs the residual on the A1 with 12 kg (ground truth, 6 s) twice, with the defaults and with
the roll row in its own window (``roll_unit=0.2``, opt-in), records per step the QP's
model (``controller.a``, ``controller.b``), the desired and measured roll accelerations and the
stance legs, and plots 3-5 s of each: trunk roll, the roll-moment gain the QP used against the
plant's true 1 / I_xx, the roll row's offset, desired vs measured roll acceleration.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from resadapt.experiments.run import RunRequest, execute  # noqa: E402
from resadapt.robots.quadruped.baselines.oracle import OracleModel  # noqa: E402

CASES = {"default (roll unit 1.5 N m)": {},
         "roll_unit=0.2 (opt-in)": {"roll_unit": "0.2"}}
LEGS = ("FR", "FL", "RR", "RL")


def record(sets: dict[str, str], mass: float = 12.0,
           duration: float = 6.0) -> dict[str, np.ndarray]:
    """One run's per-step QP model, accelerations and the plant's true roll inertia."""
    rows: dict[str, list] = {"a_roll_mx": [], "b_roll": [], "b_bar_roll": [], "acc_roll": [],
                             "inv_ixx": []}
    held = {}

    def on_build(robot):
        held["robot"] = robot
        held["oracle"] = OracleModel(robot.model, robot.data, robot.trunk_id)

    def on_step(_):
        ctrl = held["robot"].controller
        rows["a_roll_mx"].append(ctrl.a[3, 3])
        rows["b_roll"].append(ctrl.b[3])
        rows["b_bar_roll"].append(ctrl.b_bar[3])
        rows["acc_roll"].append(ctrl.last_accel[3])
        _, _, inertia = held["oracle"].composite()
        rows["inv_ixx"].append(np.linalg.inv(inertia)[0, 0])

    request = RunRequest(robot="quadruped", controller="residual", duration_s=duration,
                         overrides={"payload.mass": str(mass), **sets})
    outcome = execute(request, on_step=on_step, on_build=on_build)
    out = {k: np.asarray(v) for k, v in rows.items()}
    for key in ("t", "roll", "pdd_des", "contact"):
        out[key] = outcome.series[key]
    out["rms_roll"] = outcome.summary["metrics"]["rms_roll"]
    return out


def smooth(x: np.ndarray, n: int = 10) -> np.ndarray:
    """Centred moving average over n steps (20 ms): the measured acceleration's touchdown
    spikes hide its gait-rate part otherwise."""
    return np.convolve(np.nan_to_num(x), np.ones(n) / n, mode="same")


def plot(runs: dict[str, dict], path: Path, t0: float = 3.0, t1: float = 5.0) -> None:
    fig, axes = plt.subplots(4, len(runs), figsize=(13, 10), sharex=True, sharey="row")
    for col, (title, r) in enumerate(runs.items()):
        t = r["t"]
        m = (t >= t0) & (t <= t1)
        ax = axes[:, col]
        ax[0].plot(t[m], r["roll"][m], "k")
        for leg in range(4):
            on = r["contact"][m, leg] > 0
            ax[0].fill_between(t[m], -0.14 + 0.012 * leg, -0.14 + 0.012 * leg + 0.009 * on,
                               step="mid", label=LEGS[leg] if col == 0 else None)
        ax[0].set_title(f"{title}: rms roll {r['rms_roll']:.4f} rad")
        ax[1].plot(t[m], r["a_roll_mx"][m], label="QP model a[roll, mx]")
        ax[1].plot(t[m], r["inv_ixx"][m], "--", label="plant 1 / I_xx")
        ax[1].axhline(1.0 / 0.068, color="grey", lw=0.8, label="nominal 1 / 0.068")
        ax[2].plot(t[m], (r["b_roll"] - r["b_bar_roll"])[m], label="roll offset b - b_bar")
        ax[3].plot(t[m], r["pdd_des"][m, 3], label="desired (PD)")
        ax[3].plot(t[m], smooth(r["acc_roll"])[m], label="measured (20 ms mean)")
    axes[0, 0].set_ylabel("roll [rad]; stance")
    axes[0, 0].legend(loc="upper right", ncol=4, fontsize=7)
    axes[1, 0].set_ylabel("[rad/s^2 per N m]")
    axes[1, 0].legend(fontsize=7)
    axes[2, 0].set_ylabel("[rad/s^2]")
    axes[2, 0].legend(fontsize=7)
    axes[3, 0].set_ylabel("roll accel [rad/s^2]")
    axes[3, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent
    runs = {title: record(sets) for title, sets in CASES.items()}
    plot(runs, out / "roll_12kg.png")


if __name__ == "__main__":
    main()
