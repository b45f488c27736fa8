"""Do sweeps scale with workers? The same sweep with 1 and with N workers, in one run.

    python benchmarks/sweep_scaling.py [--workers N] [--executor local|ray]
        [--cells K] [--duration S] [--quick]

Runs a residual-controller quadruped sweep over K payloads from 0 to 12 kg (default 16
cells, each a 10 s trot, the cell length of experiments/quadruped_payload.toml; ``--quick``:
4 cells of 1 s) once with one worker and once with N (default: the core count), each into a
fresh folder, and prints one JSON line: the wall time of each, ``speedup`` = wall(1) / wall(N)
and ``efficiency`` = speedup / N (1 = perfect), plus whether both tables agree (timing
columns aside). The ratio is the figure: both sides run on the same machine within seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from resadapt.experiments.sweep import TIMING_COLUMNS, parse_spec, run_sweep
from resadapt.experiments.table import read_table


def spec_for(cells: int, duration_s: float):
    masses = [round(12.0 * i / max(cells - 1, 1), 3) for i in range(cells)]
    return parse_spec({"name": "scaling", "robot": "quadruped", "controllers": ["residual"],
                       "seeds": [0], "duration": duration_s,
                       "grid": {"payload.mass": masses}}, source="sweep_scaling")


def timed_sweep(spec, out: Path, executor: str, workers: int) -> tuple[float, list[dict]]:
    with open(os.devnull, "w") as quiet:
        start = time.perf_counter()
        result = run_sweep(spec, out, executor=executor, workers=workers, quiet=True,
                           stream=quiet)
        wall = time.perf_counter() - start
    _, rows, _ = read_table(result.table)
    return wall, [{k: v for k, v in r.items() if k not in (*TIMING_COLUMNS, "run_dir")}
                  for r in rows]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--cells", type=int, default=None)
    p.add_argument("--duration", type=float, default=None, help="[s] per cell")
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    cells = args.cells or (4 if args.quick else 16)
    spec = spec_for(cells, args.duration or (1.0 if args.quick else 10.0))
    with tempfile.TemporaryDirectory(prefix="resadapt-scaling-") as tmp:
        # warm-up: imports, numba caches and (for Ray) its first start are not the figure
        timed_sweep(spec_for(1, 0.2), Path(tmp) / "warm", args.executor, 1)
        one, rows_one = timed_sweep(spec, Path(tmp) / "one", args.executor, 1)
        many, rows_many = timed_sweep(spec, Path(tmp) / "many", args.executor, args.workers)
    speedup = one / many
    print(json.dumps({
        "executor": args.executor, "cells": cells, "workers": args.workers,
        "cpus": os.cpu_count(), "wall_s_1_worker": round(one, 3),
        "wall_s_n_workers": round(many, 3), "speedup": round(speedup, 3),
        "efficiency": round(speedup / args.workers, 3), "tables_agree": rows_one == rows_many,
        "python": sys.version.split()[0],
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
