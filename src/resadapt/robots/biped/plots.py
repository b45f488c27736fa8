"""Baseline vs residual figure for RABBIT, like the paper's Fig. 3: outputs and torques."""

from __future__ import annotations

from pathlib import Path

import numpy as np

OUTPUT_LABELS = ("stance hip", "stance knee", "swing hip", "swing knee")
MOTOR_LABELS = ("right hip", "right knee", "left hip", "left knee")


def plot_comparison(series_by_label: dict[str, dict[str, np.ndarray]], path) -> Path:
    """Write a figure of output errors y [rad] and torques [N m] vs time, one line per label.

    ``series_by_label`` maps a legend label (e.g. "nominal", "residual") to a run's recorded
    series (needs ``t``, ``y`` (T x 4), ``torque`` (T x 4); ``V`` is drawn if present).
    """
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - matplotlib is a core dependency
        raise ImportError("plotting needs matplotlib: pip install matplotlib") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    has_v = any("V" in s for s in series_by_label.values())
    n_rows = 5 if has_v else 4
    fig, axes = plt.subplots(n_rows, 2, figsize=(12, 2.0 * n_rows + 1), sharex=True,
                             squeeze=False)
    for label, s in series_by_label.items():
        t = np.asarray(s["t"])
        y = np.asarray(s["y"])
        tau = np.asarray(s["torque"])
        for i in range(4):
            axes[i, 0].plot(t, y[:, i], lw=0.8, label=label)
            axes[i, 1].plot(t, tau[:, i], lw=0.8, label=label)
        if has_v and "V" in s:
            axes[4, 0].semilogy(t, np.maximum(np.asarray(s["V"]), 1e-9), lw=0.8, label=label)
            if "residual_weight_norm" in s:
                axes[4, 1].plot(t, s["residual_weight_norm"], lw=0.8, label=f"{label} |W|")
    for i in range(4):
        axes[i, 0].set_ylabel(f"y {OUTPUT_LABELS[i]} [rad]")
        axes[i, 1].set_ylabel(f"{MOTOR_LABELS[i]} [N m]")
    if has_v:
        axes[4, 0].set_ylabel("V")
        axes[4, 1].set_ylabel("residual |weight|")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 1].legend(loc="upper right", fontsize=8)
    fig.suptitle("RABBIT: output errors (stance-relative) and motor torques")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
