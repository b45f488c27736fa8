"""What the residual step's argument check costs: update + hold per control step, two trees.

    python benchmarks/step_arguments.py                      # this tree's figures [us]
    python benchmarks/step_arguments.py --compare REF/src --rounds 3

``--compare``: runs this script under ``PYTHONPATH=REF/src`` and under this tree's ``src`` in
turn, ``rounds`` times each (one sitting, so a busy machine slows both alike), and prints each
case's ratio this tree / REF of the rounds' medians. Cases (6 x 6 model, window 100, the
symmetric gain check, 3000 steps, the best of 5 passes after a warm pass, the loop's own
array fills subtracted):

- ``bound``: the caller's arrays filled in place (the step binds them: one call);
- ``fresh``: new arrays every call (the arm's pattern: each call is checked);
- ``numpy``: the numpy backend, bound pattern;
- ``split``: a two-group SplitResidualStep (5 + 1 rows), compiled, bound pattern;
- ``update_call``, ``hold_call``: one bound ``update`` and one ``hold`` alone (timeit, the same
  arrays every call, best of 7).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import timeit
from pathlib import Path

import numpy as np

M = D = 6
N = 3000


def _cases():
    from resadapt.learning import SlidingWindowRidge
    from resadapt.learning.split import SplitResidualStep
    from resadapt.learning.step import ResidualStep, SymmetricGainCheck

    def single(backend="auto"):
        return ResidualStep(SlidingWindowRidge(M, D, window=100, backend=backend), M, D,
                            gain_check=SymmetricGainCheck(0.0), backend=backend)

    def split():
        steps = [ResidualStep(SlidingWindowRidge(M, 5, window=100), M, D, learned_rows=5),
                 ResidualStep(SlidingWindowRidge(M, 1, window=100), M, D, learned_rows=1)]
        return SplitResidualStep(steps, [(0, 1, 2, 4, 5), (3,)],
                                 gain_check=SymmetricGainCheck(0.0))

    return {"bound": (single, _in_place), "fresh": (single, _fresh),
            "numpy": (lambda: single("numpy"), _in_place), "split": (split, _in_place)}


def _data():
    rng = np.random.default_rng(0)
    return (rng.normal(size=(N, D)), np.eye(D) + 0.1 * rng.normal(size=(N, D, M)),
            rng.normal(size=(N, D)), rng.normal(size=(N, M)))


def _in_place(step, data):
    ys, as_, bs, us = data
    y, a, b, u = np.zeros(D), np.zeros((D, M)), np.zeros(D), np.zeros(M)
    t0 = time.perf_counter()
    for t in range(N):
        y[:] = ys[t]
        a[:] = as_[t]
        b[:] = bs[t]
        u[:] = us[t]
        step.update(y, a, b)
        step.hold(u)
    return time.perf_counter() - t0


def _fresh(step, data):
    ys, as_, bs, us = data
    t0 = time.perf_counter()
    for t in range(N):
        step.update(ys[t].copy(), as_[t].copy(), bs[t].copy())
        step.hold(us[t].copy())
    return time.perf_counter() - t0


def _loop_cost(data):
    """The fills and copies of the two loops without the step [s]."""
    ys, as_, bs, us = data
    y, a, b, u = np.zeros(D), np.zeros((D, M)), np.zeros(D), np.zeros(M)
    t0 = time.perf_counter()
    for t in range(N):
        y[:] = ys[t]
        a[:] = as_[t]
        b[:] = bs[t]
        u[:] = us[t]
    t1 = time.perf_counter()
    for t in range(N):
        ys[t].copy(), as_[t].copy(), bs[t].copy(), us[t].copy()
    return t1 - t0, time.perf_counter() - t1


def measure() -> dict[str, float]:
    """Each case's cost per control step [us] in this process's tree."""
    data = _data()
    out = {}
    for name, (make, run) in _cases().items():
        step = make()
        run(step, data)  # warm: compiled, window full
        out[name] = min(run(step, data) for _ in range(5))
    in_place, fresh = min(_loop_cost(data) for _ in range(5))
    out = {k: 1e6 * (v - (fresh if k == "fresh" else in_place)) / N for k, v in out.items()}
    out.update(_calls(_cases()["bound"][0](), data))
    return out


def _calls(step, data) -> dict[str, float]:
    """One bound ``update`` and one ``hold`` alone, the same arrays repeated [us]."""
    y, a, b, u = data[0][0].copy(), data[1][0].copy(), data[2][0].copy(), data[3][0].copy()
    for _ in range(300):
        step.update(y, a, b)
        step.hold(u)
    n = 100_000
    return {"update_call": 1e6 * min(timeit.repeat(lambda: step.update(y, a, b), number=n,
                                                   repeat=7)) / n,
            "hold_call": 1e6 * min(timeit.repeat(lambda: step.hold(u), number=n, repeat=7)) / n}


def compare(ref_src: str, rounds: int) -> dict:
    here = str(Path(__file__).resolve().parents[1] / "src")
    runs: dict[str, list[dict]] = {"ref": [], "this": []}
    for _ in range(rounds):
        for side, src in (("ref", ref_src), ("this", here)):
            env = dict(os.environ, PYTHONPATH=src)
            line = subprocess.run([sys.executable, __file__], env=env, check=True,
                                  capture_output=True, text=True).stdout.strip().splitlines()[-1]
            runs[side].append(json.loads(line))
    # the median over rounds: each round's figure is a best of 5 minus the loop's own cost,
    # and a slow measure of that cost makes one round's figure low
    mid = {side: {k: float(np.median([r[k] for r in rs])) for k in rs[0]}
           for side, rs in runs.items()}
    return {"rounds": runs, "median_us": mid,
            "ratio_this_over_ref": {k: round(mid["this"][k] / mid["ref"][k], 3)
                                    for k in mid["ref"]}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", metavar="REF_SRC", help="the other tree's src directory")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.compare:
        print(json.dumps(compare(args.compare, args.rounds)))
    else:
        print(json.dumps(measure()))


if __name__ == "__main__":
    main()
