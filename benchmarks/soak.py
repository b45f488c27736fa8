"""Soak: 10^7 sliding-window ridge updates against an exact refit.

    python benchmarks/soak.py [--steps N] [--checkpoints C]

Prints the JSON of ``resadapt.experiments.bench.soak_learner``: the largest parameter
difference relative to the exact window fit over all checkpoints, per tenth of the run, and
the runtime. The same check runs as ``pytest -m slow tests/robustness/test_soak.py``.
"""

from __future__ import annotations

import argparse
import json

from resadapt.experiments.bench import soak_learner


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=10_000_000)
    p.add_argument("--checkpoints", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    print(json.dumps(soak_learner(args.steps, args.checkpoints, seed=args.seed)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
