"""Plots of one run's time series (matplotlib, imported here only, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Channels worth a panel, per robot, in order; others are left to `resadapt report`.
RUN_PANELS = {
    "arm": ("tracking_error", "torque", "residual_weight_norm", "residual_bias_norm"),
    "biped": ("y", "torque", "V", "torso_pitch", "residual_weight_norm", "residual_bias_norm"),
    "quadruped": ("vx", "height", "torque", "payload_mass", "residual_weight_norm",
                  "residual_bias_norm"),
}

UNITS = {
    "tracking_error": "rad", "torque": "N m", "y": "rad", "V": "-", "torso_pitch": "rad",
    "vx": "m/s", "height": "m", "payload_mass": "kg",
}


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - matplotlib is a core dependency
        raise ImportError("plots need matplotlib: pip install matplotlib") from exc
    return plt


def plot_run(out_dir: Path, series: dict[str, np.ndarray], summary: dict) -> Path | None:
    """Write ``timeseries.png`` into ``out_dir``; returns its path (None if nothing to plot)."""
    panels = [c for c in RUN_PANELS.get(summary.get("robot"), ()) if c in series]
    if not panels or "t" not in series or series["t"].size == 0:
        return None
    plt = _pyplot()
    t = series["t"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 1.9 * len(panels)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, panels):
        values = series[name].reshape(len(t), -1)
        ax.plot(t, values, lw=0.8)
        cmd = name + "_cmd"
        if cmd in series:
            ax.plot(t, series[cmd], "k--", lw=0.8, label="command")
        ax.set_ylabel(f"{name}\n[{UNITS.get(name, '-')}]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    status = "fell" if summary.get("fell") else "ok"
    fig.suptitle(f"{summary.get('robot')} {summary.get('controller')} "
                 f"{summary.get('scenario')} ({status})", fontsize=10)
    fig.tight_layout()
    path = Path(out_dir) / "timeseries.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
