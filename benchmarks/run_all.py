"""Every figure of ``resadapt bench``, saved with the machine description.

    python benchmarks/run_all.py [--quick] [--out FILE.json]

Same as ``resadapt bench --json`` (last line of standard output), and also written to
``FILE.json`` (default ``benchmarks/results/bench-<date>-<time>.json``) for comparison across
machines and commits.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from resadapt.experiments.artifacts import dumps, write_json
from resadapt.experiments.bench import run_bench


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    report = run_bench(quick=args.quick)
    out = args.out or (Path(__file__).parent / "results"
                       / time.strftime("bench-%Y%m%d-%H%M%S.json"))
    write_json(out, report)
    print(f"written {out}")
    print(dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
