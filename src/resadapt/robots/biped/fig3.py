"""The paper's Fig. 3 claim in numbers: control-input impulses and tracking, per controller.

Sec. IV-A says the online residual "enjoys smaller impulses of control inputs and better
tracking performance" than the RL method of its ref. [30]. :func:`fig3_metrics` turns a run's
recorded series into figures that say so or not:

- ``peak_abs_u`` per motor [N m] and ``p999_abs_u`` (99.9th percentile of |u| over motors and
  time) [N m];
- ``max_abs_du`` [N m]: the largest change of one motor's torque from one control period to
  the next;
- ``impact_impulse_mean`` / ``_max`` [N m s]: sum over motors of the integral of |u| over the
  ``IMPACT_WINDOW_S`` after each touchdown (mean and max over touchdowns);
- ``rms_output_error`` / ``max_output_error`` [rad] of y (all four outputs).

Figures cover the span the run survived (``survived_s``). The command runs the controllers on
one scenario and prints the table (Markdown), writes it as JSON and draws the Fig. 3 figure::

    python -m resadapt.robots.biped.fig3 --scenario mass2x --duration 20 --out DIR \\
        [--controllers nominal,residual,rl,oracle] [--set rl.policy=PATH]

``rl`` is left out, with the reason, when it cannot be built (the rl extra missing).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

IMPACT_WINDOW_S = 0.05
FIG3_CONTROLLERS = ("nominal", "residual", "rl", "oracle")


def fig3_metrics(series: dict[str, np.ndarray], dt: float = 1e-3) -> dict[str, object]:
    """See module; ``series`` as recorded by the biped (t, y, torque, stance)."""
    t = np.asarray(series["t"])
    u = np.asarray(series["torque"])
    y = np.asarray(series["y"])
    stance = np.asarray(series["stance"])
    abs_u = np.abs(u)
    touchdowns = np.flatnonzero(np.diff(stance) != 0) + 1
    window = int(round(IMPACT_WINDOW_S / dt))
    impulses = [float(abs_u[i:i + window].sum() * dt) for i in touchdowns
                if i + window <= len(t)]
    return {
        "survived_s": float(len(t) * dt),
        "peak_abs_u": [float(v) for v in abs_u.max(axis=0)],
        "p999_abs_u": float(np.percentile(abs_u, 99.9)),
        "max_abs_du": float(np.abs(np.diff(u, axis=0)).max()) if len(t) > 1 else float("nan"),
        "impact_impulse_mean": float(np.mean(impulses)) if impulses else float("nan"),
        "impact_impulse_max": float(np.max(impulses)) if impulses else float("nan"),
        "touchdowns": int(len(touchdowns)),
        "rms_output_error": float(np.sqrt(np.mean(y ** 2))),
        "max_output_error": float(np.abs(y).max()),
    }


def markdown_table(rows: dict[str, dict]) -> str:
    head = ("| controller | result | peak \\|u\\| per motor (RH, RK, LH, LK) [N m] | "
            "p99.9 \\|u\\| [N m] | max \\|du\\| per period [N m] | impact impulse mean / max "
            "[N m s] | rms / max output error [rad] |")
    lines = [head, "|" + "---|" * 7]
    for c, r in rows.items():
        m = r["fig3"]
        result = (f"fell at {r['survived_s']:.2f} s" if r["fell"] else
                  f"stalled at {r['stalled_at_s']:.2f} s" if r["stalled"] else
                  f"walked {r['survived_s']:.2f} s")
        peaks = ", ".join(f"{v:.0f}" for v in m["peak_abs_u"])
        lines.append(f"| {c} | {result} | {peaks} | {m['p999_abs_u']:.1f} | "
                     f"{m['max_abs_du']:.1f} | {m['impact_impulse_mean']:.2f} / "
                     f"{m['impact_impulse_max']:.2f} | {m['rms_output_error']:.4f} / "
                     f"{m['max_output_error']:.3f} |")
    return "\n".join(lines)


def compare(scenario: str, duration_s: float, controllers=FIG3_CONTROLLERS,
            sets: dict[str, str] | None = None, log=None):
    """Run each controller on ``scenario``; (rows by controller, series, skipped reasons)."""
    from resadapt.errors import ResadaptError
    from resadapt.experiments.run import RunRequest, execute

    rows, series, skipped = {}, {}, {}
    for c in controllers:
        overrides = {k: v for k, v in (sets or {}).items() if c == "rl" or not k.startswith("rl.")}
        try:
            outcome = execute(RunRequest("biped", c, scenario, overrides, duration_s, 0))
        except ResadaptError as exc:
            if c != "rl":
                raise
            skipped[c] = str(exc)
            continue
        s = outcome.summary
        rows[c] = {"fell": s["fell"], "fall_reason": s["fall_reason"],
                   "survived_s": s["survived_s"], "stalled": s["stalled"],
                   "stalled_at_s": s["stalled_at_s"], "fig3": fig3_metrics(outcome.series)}
        series[c] = outcome.series
        if log is not None:
            log(f"fig3: {c} {scenario}: "
                + (f"fell at {s['survived_s']:.2f} s" if s["fell"] else "walked"))
    return rows, series, skipped


def main(argv: list[str] | None = None) -> int:
    from resadapt.config import parse_set_arguments
    from resadapt.errors import ResadaptError

    p = argparse.ArgumentParser(prog="python -m resadapt.robots.biped.fig3",
                                description="Fig. 3's metrics for each controller")
    p.add_argument("--scenario", default="mass2x")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--controllers", default=",".join(FIG3_CONTROLLERS))
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", type=Path, default=None, help="write fig3.json, fig3.md, "
                                                          "paper_figure.png here")
    args = p.parse_args(argv)
    try:
        rows, series, skipped = compare(
            args.scenario, args.duration, tuple(args.controllers.split(",")),
            parse_set_arguments(args.sets),
            log=lambda m: print(m, file=sys.stderr, flush=True))
    except ResadaptError as exc:
        print(f"fig3: error: {exc}", file=sys.stderr)
        return 2
    table = markdown_table(rows)
    notes = "".join(f"\n{c} left out: {why}" for c, why in skipped.items())
    print(table + notes)
    if args.out is not None:
        plot_comparison_to(args.out, rows, series, skipped,
                           {"scenario": args.scenario, "duration_s": args.duration})
    return 0


def plot_comparison_to(out: Path, rows, series, skipped=None, about=None) -> None:
    """Write ``fig3.json``, ``fig3.md`` and ``paper_figure.png`` into ``out``."""
    from resadapt.robots.biped.plots import plot_comparison

    out.mkdir(parents=True, exist_ok=True)
    skipped = skipped or {}
    (out / "fig3.json").write_text(json.dumps(
        {**(about or {}), "rows": rows, "skipped": skipped}, indent=1))
    notes = "".join(f"\n{c} left out: {why}" for c, why in skipped.items())
    (out / "fig3.md").write_text(markdown_table(rows) + notes + "\n")
    plot_comparison(series, out / "paper_figure.png")


if __name__ == "__main__":
    raise SystemExit(main())
