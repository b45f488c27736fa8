"""Batched learner, one tree against another in the same sitting, alternating processes.

    python benchmarks/batched_ab.py --ref /path/to/other/src [--rounds 3] [--kernel]

Each round runs ``bench_learner()`` (the bench's learner section) once with the other tree's
``src`` first on the path, then once with this tree's, each in a fresh process, and prints
one JSON line per run; the summary gives, per figure, each side's median and range over the
rounds and the median of the per-round ratios (this tree over the other). ``--kernel`` times
only ``BatchedSlidingWindowRidge.learn`` at N = 1000 (serial and parallel, 150 blocks of 10
steps each, 10th percentile and median; quicker and less exposed to other processes'
bursts than the bench's 7 blocks).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1] / "src"

BENCH = """
import json
from resadapt.experiments.bench.learner import bench_learner
r = bench_learner()
mem = r["batched_memory"]
print(json.dumps({k: r[k] for k in ("update_us", "batched_per_robot_us", "batched_speedup",
                  "batched_serial_per_robot_us", "batched_serial_speedup",
                  "batched_thread_scaling")}
                 | {"measured_over_memory_min": mem["measured_over_min"],
                    "compute": mem.get("compute")}))
"""

KERNEL = """
import json, time
import numpy as np
from resadapt.learning import BatchedSlidingWindowRidge
rng = np.random.default_rng(0)
n = 1000
u = rng.normal(size=(64, n, 6))
y = rng.normal(size=(64, n, 6))
out = {}
for parallel in (False, True):
    learner = BatchedSlidingWindowRidge(n, 6, 6, window=100, parallel=parallel)
    for t in range(200):
        learner.learn(u[t % 64], y[t % 64])
    blocks = []
    for _ in range(150):
        t0 = time.perf_counter()
        for t in range(10):
            learner.learn(u[t % 64], y[t % 64])
        blocks.append((time.perf_counter() - t0) / 10 / n * 1e6)
    key = "parallel" if parallel else "serial"
    out[key + "_p10_us"] = round(float(np.percentile(blocks, 10)), 4)
    out[key + "_median_us"] = round(float(np.median(blocks)), 4)
print(json.dumps(out))
"""


def run(src: str, code: str) -> dict:
    env = dict(os.environ, PYTHONPATH=src, OPENBLAS_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", required=True, help="the other tree's src folder")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--kernel", action="store_true", help="time learn() only")
    args = parser.parse_args(argv)
    code = KERNEL if args.kernel else BENCH
    rows = {"ref": [], "new": []}
    for i in range(args.rounds):
        for side, src in (("ref", args.ref), ("new", str(HERE))):
            out = run(src, code)
            rows[side].append(out)
            print(json.dumps({"round": i, "side": side, "load": os.getloadavg()[0], **out}),
                  flush=True)
    keys = [k for k, v in rows["new"][0].items() if isinstance(v, (int, float))]
    print(f"{'figure':32s} {'ref median [range]':>26s} {'new median [range]':>26s}  new/ref")
    for k in keys:
        ref = np.array([r[k] for r in rows["ref"]], float)
        new = np.array([r[k] for r in rows["new"]], float)
        ratio = np.median(new / ref)
        print(f"{k:32s} {np.median(ref):9.4g} [{ref.min():.4g}-{ref.max():.4g}]"
              f"{'':4s} {np.median(new):9.4g} [{new.min():.4g}-{new.max():.4g}]    {ratio:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
