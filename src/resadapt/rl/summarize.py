"""``python -m resadapt.rl.summarize DIR``: the tables of docs/results/rl.md from the
training folders ``DIR/seed*/`` of ``make rl-baseline``.

1. Learning curve per seed: the first checkpoint whose deterministic policy walks the
   evaluation run (20 s of mass2x), and the last checkpoint's result.
2. Overfitting (paper IV-A): the first seed's policy on every biped scenario, 20 s: its
   first checkpoint that walked mass2x (the policy the paper's claims are about: "after
   20,000 samples it walks"), or its final policy if none did.
3. Fig. 3's metrics on mass2x, 20 s: nominal, residual, rl (that policy), oracle
   (:mod:`resadapt.robots.biped.fig3`).

Written to ``DIR/summary.md`` (and printed), with ``DIR/fig3/`` (table, JSON, figure).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from resadapt.robots.biped import SPEC
from resadapt.robots.biped.fig3 import compare, markdown_table, plot_comparison_to


def learning_table(root: Path) -> tuple[str, Path | None]:
    lines = ["| seed | samples trained | first checkpoint walking 20 s [samples] | "
             "eval of the last checkpoint | mean training return, first / last rollout |",
             "|---|---|---|---|---|"]
    first_policy = None
    for d in sorted(root.glob("seed*")):
        curve = d / "curve.csv"
        if not curve.is_file():
            continue
        rows = list(csv.DictReader(curve.open()))
        if not rows:
            continue
        walked = next((r["samples"] for r in rows if int(r["walked"])), "none")
        if first_policy is None and (d / "policy.zip").is_file():
            ckpt = d / "checkpoints" / f"ckpt_{walked}.zip"
            first_policy = ckpt if ckpt.is_file() else d / "policy.zip"
        last = rows[-1]
        result = ("walked" if int(last["walked"]) else
                  f"fell at {float(last['eval_survived_s']):.2f} s ({last['eval_fall_reason']})")
        returns = [r["mean_return"] for r in rows[1:]] or ["nan"]
        seed = json.loads((d / "config.json").read_text())["seed"]
        lines.append(f"| {seed} | {last['samples']} | {walked} | {result} | "
                     f"{float(returns[0]):.0f} / {float(returns[-1]):.0f} |")
    return "\n".join(lines), first_policy


def survival_table(root: Path) -> str:
    """Each checkpoint's deterministic survival [s] on the training plant, one row per seed
    (W: walked the evaluation run; S: upright but stalled)."""
    curves = {}
    for d in sorted(root.glob("seed*")):
        path = d / "curve.csv"
        if path.is_file():
            curves[d.name] = {int(r["samples"]): r for r in csv.DictReader(path.open())}
    columns = sorted({n for rows in curves.values() for n in rows})
    if not columns:
        return ""
    lines = ["| samples | " + " | ".join(str(n) for n in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for name, rows in curves.items():
        cells = []
        for n in columns:
            r = rows.get(n)
            if r is None:
                cells.append("")
            elif int(r["walked"]):
                cells.append("W")
            else:
                t = float(r["eval_survived_s"])
                cells.append("S" if not r["eval_fall_reason"] else f"{t:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def overfitting_table(policy: Path) -> str:
    from resadapt.experiments.run import RunRequest, execute

    lines = [f"`{policy}` (trained on mass2x), 20 s each:", "",
             "| scenario | rl | nominal |", "|---|---|---|"]
    for sc in SPEC.scenarios:
        cells = []
        for c, sets in (("rl", {"rl.policy": str(policy)}), ("nominal", {})):
            s = execute(RunRequest("biped", c, sc, sets, 20.0, 0)).summary
            cells.append(f"fell at {s['survived_s']:.2f} s ({s['fall_reason']})" if s["fell"]
                         else f"stalled at {s['stalled_at_s']:.2f} s" if s["stalled"]
                         else f"walked 20 s ({s['metrics']['steps']} steps, "
                              f"{s['metrics']['rms_output_error']:.4f} rad)")
        lines.append(f"| {sc} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m resadapt.rl.summarize DIR", file=sys.stderr)
        return 2
    root = Path(argv[0])
    learning, policy = learning_table(root)
    parts = ["## Learning curve (mass2x)", "", learning, "",
             "Survival of each checkpoint's deterministic policy [s] (W: walked 20 s; "
             "S: upright 20 s but stalled):", "", survival_table(root), ""]
    if policy is None:
        print(f"summarize: no trained policy under {root}/seed*/", file=sys.stderr)
        return 2
    parts += ["## Overfitting", "", overfitting_table(policy), ""]
    print(f"summarize: the rl policy of sections 2-3: {policy}", file=sys.stderr)
    rows, series, skipped = compare("mass2x", 20.0, sets={"rl.policy": str(policy)})
    parts += ["## Fig. 3 metrics (mass2x, 20 s)", "", markdown_table(rows), ""]
    parts += [f"{c} left out: {why}" for c, why in skipped.items()]
    plot_comparison_to(root / "fig3", rows, series)
    text = "\n".join(parts) + "\n"
    (root / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
