"""Run the biped issue's "done means" set with ``resadapt run`` and print a markdown table.

    python scripts/biped_matrix.py                       # defaults, 2 runs at a time
    python scripts/biped_matrix.py --set clf.smooth_weight=3 --jobs 1

Every row carries the exact command that produced it (extra ``--set`` apply to every row).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROWS = [
    ("nominal", "nominal", []),
    ("residual", "nominal", []),
    ("nominal", "mass2x", []),
    ("residual", "mass2x", []),
    ("nominal", "input-half", []),
    ("residual", "input-half", []),
    ("nominal", "torso4x", []),
    ("residual", "torso4x", []),
    ("nominal", "right-leg4x", []),
    ("residual", "right-leg4x", []),
    ("residual", "mass2x", ["learner.window=10"]),
    ("residual", "mass2x", ["learner.window=1000"]),
    ("residual", "mass2x", ["learner.window=1000", "learner.min_samples=1000"]),
]


def command(controller: str, scenario: str, sets: list[str]) -> list[str]:
    cmd = ["resadapt", "run", "biped", "--controller", controller, "--scenario", scenario]
    for s in sets:
        cmd += ["--set", s]
    return cmd + ["--json", "--no-plots"]


def run(cmd: list[str], out: Path) -> dict:
    exe = str(Path(sys.executable).with_name("resadapt"))
    res = subprocess.run([exe, *cmd[1:], "--out", str(out), "--quiet"], capture_output=True,
                         text=True, check=False)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"{shlex.join(cmd)} failed:\n{res.stderr[-2000:]}")
    return json.loads(lines[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default=None, help="comma-separated row numbers (1-based)")
    args = ap.parse_args()
    rows = list(enumerate(ROWS, 1))
    if args.only:
        keep = {int(i) for i in args.only.split(",")}
        rows = [r for r in rows if r[0] in keep]
    tmp = Path(tempfile.mkdtemp(prefix="biped_matrix_"))
    cmds = [command(c, s, [*args.set, *extra]) for _, (c, s, extra) in rows]
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda ic: run(ic[1], tmp / str(ic[0])), enumerate(cmds)))
    print("| # | command | survived [s] | steps | speed [m/s] | rms_output_error [rad] "
          "| rms_torque [N m] | peak [N m] | step [us] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (i, _), cmd, r in zip(rows, cmds, results, strict=True):
        m = r["metrics"]
        fell = f" (fell: {r['fall_reason']})" if r["fell"] else ""
        print(f"| {i} | `{shlex.join(cmd)}` | {r['survived_s']:.2f}{fell} | {m['steps']} "
              f"| {m['mean_forward_speed']:.3f} | {m['rms_output_error']:.5f} "
              f"| {m['rms_torque']:.1f} | {m['peak_torque']:.0f} "
              f"| {r['timing']['control_step_us_median']:.0f} |")


if __name__ == "__main__":
    main()
