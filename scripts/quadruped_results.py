"""Re-measure the quadruped's results table (docs/quadruped.md) with the installed CLI.

    python scripts/quadruped_results.py [--jobs 2] [--resadapt PATH]

Runs every command of the table (``resadapt run quadruped ... --json --no-plots``), at most
``--jobs`` at a time, and prints one markdown row per command.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# (controller, scenario, extra --set overrides)
RUNS = [
    ("nominal", "no-payload", ()),
    ("residual", "no-payload", ()),
    ("nominal", "payload-6kg", ()),
    ("nominal", "no-payload", ("payload.mass=6.5",)),
    ("nominal", "payload-7kg", ()),
    ("nominal", "payload-12kg", ()),
    ("residual", "payload-12kg", ()),
    ("residual", "payload-12kg", ("gains.torque_in_qp=false",)),
    ("nominal", "payload-ramp", ()),
    ("residual", "payload-ramp", ()),
    ("nominal", "hardware-schedule", ()),
    ("residual", "hardware-schedule", ()),
    ("nominal", "hardware-schedule-forward", ()),
    ("residual", "hardware-schedule-forward", ()),
    ("residual", "no-payload", ("payload.mass=12.5",)),
    ("residual", "payload-15kg", ()),
    ("residual", "no-payload", ("payload.mass=19",)),
    ("residual", "no-payload", ("payload.mass=20",)),
]


def command(exe: str, controller: str, scenario: str, sets) -> list[str]:
    cmd = [exe, "run", "quadruped", "--controller", controller, "--scenario", scenario,
           "--json", "--no-plots"]
    for kv in sets:
        cmd += ["--set", kv]
    return cmd


def run_one(exe: str, spec) -> str:
    controller, scenario, sets = spec
    cmd = command(exe, controller, scenario, sets)
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    shown = " ".join(["resadapt"] + cmd[1:])
    try:
        s = json.loads(proc.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return f"| `{shown}` | failed: {proc.stderr.strip()[-200:]} |"
    m = s["metrics"]

    def f(key, fmt):
        v = m.get(key)
        return "nan" if v is None else format(v, fmt)

    outcome = f"fell {s['survived_s']:.2f} s" if s["fell"] else f"walked {s['survived_s']:.0f} s"
    return (f"| `{shown}` | {outcome} | {f('mean_abs_vx_error', '.4f')} | "
            f"{f('mean_abs_height_error', '.4f')} | {f('peak_torque', '.1f')} / "
            f"{f('peak_torque_applied', '.1f')} | {f('model_fallback_fraction', '.4f')} | "
            f"{s['timing']['control_step_us_median']:.0f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=2)
    default = Path(__file__).resolve().parents[1] / ".venv" / "bin" / "resadapt"
    ap.add_argument("--resadapt", default=str(default) if default.exists()
                    else shutil.which("resadapt"))
    args = ap.parse_args()
    print("| command | outcome | vx err [m/s] | height err [m] | peak torque cmd / applied "
          "[N m] | fallback rate | step [us] |")
    print("|---|---|---|---|---|---|---|")
    with ThreadPoolExecutor(args.jobs) as pool:
        for row in pool.map(lambda spec: run_one(args.resadapt, spec), RUNS):
            print(row, flush=True)


if __name__ == "__main__":
    main()
