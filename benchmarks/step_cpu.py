"""The residual step and the in-place QP solve of each benched robot, in CPU time.

    PYTHONPATH=TREE/src python benchmarks/step_cpu.py [--repeats 7]

Records a 1 s closed-loop run of each robot with a bench scenario (residual controller), then
replays the last 400 ``ResidualStep.update`` / ``hold`` calls of that run 20 times and solves
the last in-place QP 2000 times, and times ``SlidingWindowRidge.learn_one`` plus reading its
weight and bias (d = m = 6, k = 100, as ``resadapt bench``'s ``learner.update_us``). Times are
the best of ``--repeats`` blocks in the thread's CPU time (``time.thread_time``), hot caches:
on a machine shared with other work, CPU time moves much less than wall time, so running it
against two source trees one after the other compares them (``resadapt bench`` measures the
loop itself, in wall time). Prints one JSON line [us].
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np


def _record(robot: str):
    from resadapt.experiments.run import RunRequest, execute
    from resadapt.robots import get_robot

    got: dict = {}

    def hook(built) -> None:
        step = getattr(built, "residual", None) or built.controller.residual
        calls: list = []
        update, hold = step.update, step.hold

        def recording_update(ydd, a_bar, b_bar, fresh=True, usable=True):
            calls.append((None if ydd is None else np.array(ydd), np.array(a_bar),
                          np.array(b_bar), fresh, usable))
            return update(ydd, a_bar, b_bar, fresh, usable)

        def recording_hold(u):
            calls.append((np.array(u),))
            return hold(u)

        step.update, step.hold = recording_update, recording_hold
        qp = built.controller.qp
        # the in-place QP every solve goes through (older trees: under its private name)
        got.update(step=step, calls=calls,
                   qp=getattr(qp, "in_place", None) or getattr(qp, "_qp", None))

    execute(RunRequest(robot=robot, controller="residual",
                       scenario=get_robot(robot).bench_scenario, duration_s=1.0), on_build=hook)
    step = got["step"]
    del step.update, step.hold  # the instance's own methods again
    return step, got["calls"][-400:], got["qp"]


def _best(fn, repeats: int) -> float:
    """Best of ``repeats`` calls of ``fn`` (which returns how many operations it did) [us per
    operation, CPU time]."""
    clock = time.thread_time
    best = float("inf")
    for _ in range(repeats):
        t0 = clock()
        n = fn()
        best = min(best, (clock() - t0) / n)
    return round(best * 1e6, 3)


def main(argv: list[str] | None = None) -> int:
    from resadapt.experiments.bench import benched_robots
    from resadapt.learning import SlidingWindowRidge

    args = sys.argv[1:] if argv is None else argv
    repeats = int(args[args.index("--repeats") + 1]) if "--repeats" in args else 7
    out: dict = {}
    for robot, _scenario in benched_robots():
        step, calls, qp = _record(robot)
        n_updates = sum(len(c) == 5 for c in calls)

        def replay(step=step, calls=calls, n_updates=n_updates) -> int:
            update, hold = step.update, step.hold
            for _ in range(20):
                for c in calls:
                    if len(c) == 5:
                        update(*c)
                    else:
                        hold(c[0])
            return 20 * n_updates

        out[f"{robot}.update_and_hold_us"] = _best(replay, repeats)
        if qp is not None:
            def solves(qp=qp) -> int:
                solve = qp.solve
                for _ in range(2000):
                    solve()
                return 2000

            out[f"{robot}.in_place_qp_solve_us"] = _best(solves, repeats)
    rng = np.random.default_rng(0)
    learner = SlidingWindowRidge(6, 6, window=100)
    u, y = rng.normal(size=(4096, 6)), rng.normal(size=(4096, 6))
    for t in range(200):
        learner.learn_one(u[t], y[t])

    def updates() -> int:
        for t in range(5000):
            learner.learn_one(u[t % 4096], y[t % 4096])
            _ = learner.weight, learner.bias
        return 5000

    out["learner.update_us"] = _best(updates, repeats)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
