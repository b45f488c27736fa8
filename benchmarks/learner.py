"""Learner benchmark: ``python benchmarks/learner.py [--quick]`` prints one JSON line."""

from __future__ import annotations

import json
import sys

from resadapt.experiments.bench import bench_learner


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    print(json.dumps(bench_learner(quick="--quick" in args)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
