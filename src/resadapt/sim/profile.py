"""Opt-in timing of a control step's phases, without touching the normal loop.

:class:`StepProfiler` replaces chosen methods *of one robot's objects* (instance attributes, so
other robots in the process are unaffected) by timed wrappers, and the robot's ``control`` by a
wrapper that closes one step. Times are *exclusive*: a wrapped call made inside another wrapped
call is charged to its own phase and subtracted from the caller's, so the phases of a step add
up to the whole ``control`` call, whose unattributed remainder is the phase ``other``. The
wrappers' own bookkeeping between their clock readings is the phase ``profiler`` (what is left
of their cost, the call into the wrapper and one clock reading, about 0.1 us per timed call,
stays in the caller's phase and in the timed one).

A robot that was never profiled runs its plain methods: profiling costs nothing until
:meth:`StepProfiler.attach` is called. Each wrapper adds about 0.2 us to the step it times.

    profiler = StepProfiler()
    profiler.wrap(robot.estimator, "update", "estimation")
    profiler.wrap(robot.controller.qp, "build", "qp_build")
    profiler.attach(robot)             # wraps robot.control; the total is "control"
    ...run...
    profiler.medians_us()              # {"estimation": ..., "qp_build": ..., "other": ...,
                                       #  "control": ...}
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numpy as np

OTHER = "other"
PROFILER = "profiler"  # the timers' own work between their clock readings
TOTAL = "control"


class StepProfiler:
    """Per-step exclusive time [s] of named phases; medians over steps in microseconds."""

    def __init__(self, capacity: int = 1 << 16, clock: Callable[[], float] = time.perf_counter):
        self.phases: list[str] = []
        self._index: dict[str, int] = {}
        self._acc = np.zeros(0)
        self._steps: list[np.ndarray] = []
        self.capacity = int(capacity)
        self._inner = 0.0  # time spent in wrapped callees of the call being timed
        self._clock = clock  # seconds; injectable so tests need not measure real time

    def _phase(self, name: str) -> int:
        if name not in self._index:
            self._index[name] = len(self.phases)
            self.phases.append(name)
            self._acc = np.append(self._acc, 0.0)
        return self._index[name]

    def _timed(self, fn: Callable, idx: int) -> Callable:
        clock = self._clock
        own = self._phase(PROFILER)

        def timed(*args, **kwargs):
            enter = clock()
            outer_inner = self._inner
            self._inner = 0.0
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                t1 = clock()
                acc = self._acc
                acc[idx] += (t1 - t0) - self._inner
                leave = clock()
                # the wrapper's own work around the timed call is the profiler's, not the
                # caller's: a nested timer (a QP's build inside its solve) would otherwise
                # charge it to the enclosing phase
                acc[own] += (leave - enter) - (t1 - t0)
                self._inner = outer_inner + (leave - enter)

        timed.__wrapped__ = fn  # type: ignore[attr-defined]
        return timed

    def wrap(self, owner: object, attr: str, phase: str) -> None:
        """Time every call of ``owner.attr`` (a bound method or callable) as ``phase``."""
        fn = getattr(owner, attr)
        idx = self._phase(phase)
        setattr(owner, attr, self._timed(fn, idx))

    def attach(self, robot: object, method: str = "control") -> None:
        """Wrap ``robot.control``: its exclusive time is ``other``, one call closes a step."""
        fn = getattr(robot, method)
        other = self._phase(OTHER)
        timed = self._timed(fn, other)
        clock = self._clock

        def step(*args, **kwargs):
            self._acc[:] = 0.0
            self._inner = 0.0
            t0 = clock()
            out = timed(*args, **kwargs)
            total = clock() - t0
            if len(self._steps) < self.capacity:
                self._steps.append(np.append(self._acc, total))
            return out

        step.__wrapped__ = fn  # type: ignore[attr-defined]
        setattr(robot, method, step)

    @property
    def n_steps(self) -> int:
        return len(self._steps)

    def samples_us(self) -> dict[str, np.ndarray]:
        """Per-step times [us] of every phase, and of the whole ``control`` call."""
        if not self._steps:
            return {}
        width = len(self.phases) + 1
        rows = np.zeros((len(self._steps), width))
        for i, step in enumerate(self._steps):  # phases added mid-run read 0 before
            rows[i, : step.size - 1] = step[:-1]
            rows[i, -1] = step[-1]
        rows *= 1e6
        names = [*self.phases, TOTAL]
        return {name: rows[:, i] for i, name in enumerate(names)}

    def medians_us(self, skip: int = 1) -> dict[str, float]:
        """Median time [us] per phase over the profiled steps (the first ``skip`` left out:
        they include one-off costs such as loading compiled kernels)."""
        out = {}
        for name, values in self.samples_us().items():
            values = values[skip:] if values.size > skip else values
            out[name] = round(float(np.median(values)), 3)
        return out


def profile_robot(robot, phases: Iterable[tuple[object | None, str, str]]) -> StepProfiler:
    """Give ``robot`` its profiler (``robot.profiler``): every ``(owner, method, phase)`` of
    ``phases`` timed in that order, then ``robot.control`` attached. An owner of None is a part
    this robot does not have (no sensor guard, no residual step) and is passed over. Once per
    robot: a robot already profiled keeps its profiler."""
    if robot.profiler is not None:
        return robot.profiler
    p = robot.profiler = StepProfiler()
    for owner, method, phase in phases:
        if owner is not None:
            p.wrap(owner, method, phase)
    p.attach(robot)
    return p
