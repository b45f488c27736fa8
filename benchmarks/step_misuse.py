"""The residual step misused, each way the stepcheck brief lists: what the call raises, and
whether the step changed (counters, held input, model, pending hold, lag history).

    PYTHONPATH=TREE/src python benchmarks/step_misuse.py     # one markdown row per call

A list or float32 ydd is a valid call (it learns: "changed"); every other row is a misuse.
"""

from __future__ import annotations

import numpy as np

from resadapt.learning import SlidingWindowRidge
from resadapt.learning.split import SplitResidualStep
from resadapt.learning.step import ResidualStep

A_BAR, B_BAR = np.eye(2), np.zeros(2)


def driven(backend="auto", lag=0.0):
    """m = d = 2, three control steps done, a hold pending."""
    r = ResidualStep(SlidingWindowRidge(2, 2, window=10, backend=backend), 2, 2,
                     backend=backend, input_lag=lag)
    for i in range(3):
        r.update(np.ones(2) * i, A_BAR, B_BAR)
        r.hold(np.ones(2) * (i + 1))
    return r


def split(backend="auto"):
    groups = [(0,), (1,)]
    s = SplitResidualStep([ResidualStep(SlidingWindowRidge(2, 1, window=10, backend=backend),
                                        2, 2, learned_rows=1, backend=backend)
                           for _ in groups], groups, backend=backend)
    for i in range(3):
        s.update(np.ones(2) * i, A_BAR, B_BAR)
        s.hold(np.ones(2) * (i + 1))
    return s


def state(r):
    s = r.steps[0] if hasattr(r, "steps") else r
    lag = s._lag[2].tolist() if s._lag else None
    return (r.learned, r.refused, r.skipped, r.u_held.tolist(), r.a_res().tolist(),
            s._pending, lag)


CASES = [
    ("update(list ydd)", driven, lambda r: r.update([1.0, 2.0], A_BAR, B_BAR)),
    ("update(ydd (3,))", driven, lambda r: r.update(np.ones(3), A_BAR, B_BAR)),
    ("update(ydd (1,))", driven, lambda r: r.update(np.ones(1), A_BAR, B_BAR)),
    ("update(a_bar (2,3))", driven, lambda r: r.update(np.ones(2), np.ones((2, 3)), B_BAR)),
    ("update(float32 ydd)", driven, lambda r: r.update(np.ones(2, np.float32), A_BAR, B_BAR)),
    ("learn(ydd (3,))", driven, lambda r: r.learn(np.ones(3))),
    ("correct(b_bar (3,))", driven, lambda r: r.correct(A_BAR, np.zeros(3))),
    ("begin_update(ydd (3,))", driven, lambda r: r.begin_update(np.ones(3))),
    ("hold(u (1,))", driven, lambda r: r.hold(np.ones(1))),
    ("hold(u (3,))", driven, lambda r: r.hold(np.ones(3))),
    ("hold(u (3,)), input_lag 1", lambda: driven(lag=1.0), lambda r: r.hold(np.ones(3))),
    ("numpy: update(ydd (3,))", lambda: driven("numpy"),
     lambda r: r.update(np.ones(3), A_BAR, B_BAR)),
    ("numpy: update(a_bar (2,3))", lambda: driven("numpy"),
     lambda r: r.update(np.ones(2), np.ones((2, 3)), B_BAR)),
    ("split: update(ydd (3,))", split, lambda r: r.update(np.ones(3), A_BAR, B_BAR)),
    ("split: update(b_bar (3,))", split, lambda r: r.update(np.ones(2), A_BAR, np.zeros(3))),
    ("split: hold(u (1,))", split, lambda r: r.hold(np.ones(1))),
]


def main() -> None:
    print("| call | raises | step |\n|---|---|---|")
    for name, make, call in CASES:
        r = make()
        before = state(r)
        try:
            call(r)
            out = "no error"
        except Exception as exc:  # the row records whatever it is
            out = f"{type(exc).__name__}: {str(exc).splitlines()[0][:70]}"
        print(f"| {name} | {out} | {'unchanged' if state(r) == before else 'changed'} |")


if __name__ == "__main__":
    main()
