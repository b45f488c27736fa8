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

A step made in one compiled call has no Python methods to wrap: :class:`StampProfiler` (a
StepProfiler) gives it an array of clock stamps that the compiled code writes itself, at its
phase boundaries (the convention is in that class's docstring).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numba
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
            self._begin_step()
            t0 = clock()
            out = timed(*args, **kwargs)
            self._close_step(clock() - t0)
            return out

        step.__wrapped__ = fn  # type: ignore[attr-defined]
        setattr(robot, method, step)

    def _begin_step(self) -> None:
        self._acc[:] = 0.0
        self._inner = 0.0

    def _close_step(self, total: float) -> None:
        """Keep this step's phases and its whole time ``total`` [s] (up to ``capacity``)."""
        if len(self._steps) < self.capacity:
            self._steps.append(np.append(self._acc, total))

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


def profile_robot(robot, phases: Iterable[tuple[object | None, str, str]],
                  stamped: Iterable[str] = (), within: str = OTHER) -> StepProfiler:
    """Give ``robot`` its profiler (``robot.profiler``): every ``(owner, method, phase)`` of
    ``phases`` timed in that order, then ``robot.control`` attached. An owner of None is a part
    this robot does not have (no sensor guard, no residual step) and is passed over. With
    ``stamped`` phase names the profiler is a :class:`StampProfiler` of those phases, run
    inside the Python phase ``within`` (the robot hands ``robot.profiler.address`` to its
    compiled step). Once per robot: a robot already profiled keeps its profiler."""
    if robot.profiler is not None:
        return robot.profiler
    stamped = tuple(stamped)
    p = robot.profiler = StampProfiler(stamped, within) if stamped else StepProfiler()
    for owner, method, phase in phases:
        if owner is not None:
            p.wrap(owner, method, phase)
    p.attach(robot)
    return p


class StampProfiler(StepProfiler):
    """A :class:`StepProfiler` whose step is (partly) one compiled call that stamps the
    boundaries of its own phases.

    The convention, for a robot whose compiled step times its phases:

    * **Stamps.** The profiler owns ``stamps``, an int64 array of ``len(phases) + 1`` entries.
      The compiled step writes :func:`resadapt._compiled.clock_ns` into ``stamps[0]`` where the
      first phase begins and into ``stamps[i + 1]`` where phase ``i`` ends (and phase ``i + 1``
      begins), in the order of ``phases``; phase ``i`` is ``stamps[i + 1] - stamps[i]``. A
      phase the step skips this time (no learning on the nominal controller) is stamped anyway,
      with an empty interval (the previous stamp copied: exactly 0): all ``len(phases) + 1``
      stamps or none, in nondecreasing order (else :meth:`collect` raises).
    * **Table entry.** The step takes ``address`` (the stamps' address, an int64) through its
      address table, in an entry the robot's table layout names (the biped's
      ``controller.R_STAMPS``). Address 0 means not profiling: the kernel then makes no clock
      call, so an unprofiled robot's table holds 0 there and runs the same machine code,
      untimed. In the kernel, ``stamp(address, i)`` (:func:`resadapt._compiled.stamp`: one
      branch on the address, then the clock into entry ``i``) at each boundary::

          stamps = table[FIRST + R_STAMPS]
          stamp(stamps, 0)
          ...phase 0...
          stamp(stamps, 1)
          ...

      A cached kernel that compiles these in keys its cache on ``_compiled.py`` too (its
      module's ``SOURCES``, :func:`resadapt._compiled.keyed_njit`).
    * **Declaring it.** ``profile_robot(robot, python_phases, stamped=phases)`` (or
      ``StampProfiler(phases)`` and :meth:`attach`) builds the profiler; the robot then puts
      ``profiler.address`` into its step's table. Python-side phases (a sensor guard, an
      estimator) are wrapped as for a StepProfiler and compose with the stamped ones.
    * **Closing.** After each ``control`` call the attached wrapper folds the stamps into the
      step's phases (:meth:`collect`) and clears them. A step that makes several stamped calls
      calls :meth:`collect` after each (their phases add up); a step that made none (a
      phase-by-phase step, or the first steps before the compiled path binds) is left out of
      :meth:`samples_us` and :meth:`medians_us`, which describe the stamped path (how many
      steps it ran: ``n_stamped`` of ``n_steps``).

    The stamped call runs inside the Python phase ``within`` (``other``: the exclusive time of
    ``control`` itself, unless the call is made in a wrapped method): its stamped time is moved
    from there to the stamped phases, so ``other`` is the step's total minus every timed phase,
    stamps included. Each interval between two stamps holds about one clock call (the end of
    the call that opened it, the start of the call that closes it) and the step one more
    around the first and last stamps: these, ``stamp_cost_ns`` each (:func:`clock_cost_ns`,
    measured once per profiler on warm caches), are charged to ``profiler`` instead (a phase
    is never made negative by it).
    """

    def __init__(self, phases: Iterable[str], within: str = OTHER, capacity: int = 1 << 16,
                 clock: Callable[[], float] = time.perf_counter,
                 stamp_cost_ns: float | None = None):
        super().__init__(capacity, clock)
        self.stamp_phases = tuple(phases)
        if not self.stamp_phases or len(set(self.stamp_phases)) != len(self.stamp_phases):
            raise ValueError(f"stamped phases must be distinct names, got {self.stamp_phases!r}")
        if OTHER in self.stamp_phases or PROFILER in self.stamp_phases or (
                TOTAL in self.stamp_phases):
            raise ValueError(f"{OTHER!r}, {PROFILER!r} and {TOTAL!r} are the profiler's own")
        self.stamps = np.zeros(len(self.stamp_phases) + 1, dtype=np.int64)
        self._stamped_idx = np.array([self._phase(name) for name in self.stamp_phases],
                                     dtype=np.int64)
        self._within = self._phase(within)
        self._own = self._phase(PROFILER)
        if stamp_cost_ns is None:
            from resadapt._compiled import clock_cost_ns

            stamp_cost_ns = clock_cost_ns()
        self.stamp_cost_ns = float(stamp_cost_ns)
        self._collected = False  # collect() found stamps during this step
        self._rows = np.zeros((self.capacity, 2))  # widened as phases are added
        self._n = 0

    @property
    def address(self) -> int:
        """The stamps' address, the compiled step's table entry (0 there: not profiling)."""
        return self.stamps.ctypes.data

    def collect(self) -> bool:
        """Fold the stamps the compiled step wrote into this step's phases and clear them;
        False if it wrote none since the last collection."""
        found = _fold_stamps(self.stamps, self._acc, self._stamped_idx, self._within,
                             self._own, self.stamp_cost_ns * 1e-9)
        self._check(found)
        self._collected |= found > 0
        return found > 0

    def _check(self, found: int) -> None:
        if found < 0:
            raise RuntimeError(f"the compiled step left incomplete or unordered stamps "
                               f"{self.stamps}: it must write all of them, in order, or none")

    # One compiled call closes a step (folds the stamps, keeps the row, clears the phases):
    # numpy's per-step bookkeeping, on the caches the plant's step left cold, would cost the
    # loop's step ~10 us more (measured on the biped), which the step median then shows.
    def _begin_step(self) -> None:
        self._inner = 0.0  # the phases were cleared when the last step closed

    def _close_step(self, total: float) -> None:
        width = self._acc.shape[0] + 2  # the phases, the total, whether stamped
        if self._rows.shape[1] != width:  # phases were added (before the first step, mostly)
            rows = np.zeros((self.capacity, width))
            old, n = self._rows.shape[1] - 2, self._n
            rows[:n, :old] = self._rows[:n, :old]  # a new phase reads 0 in earlier steps
            rows[:n, -2:] = self._rows[:n, -2:]
            self._rows = rows
        found = _close_stamped(self.stamps, self._acc, self._stamped_idx, self._within,
                               self._own, self.stamp_cost_ns * 1e-9, self._rows, self._n,
                               total, self._collected)
        self._collected = False
        self._check(found)
        if self._n < self.capacity:
            self._n += 1

    @property
    def n_steps(self) -> int:
        return self._n

    @property
    def n_stamped(self) -> int:
        """The profiled steps whose compiled call wrote stamps."""
        return int(np.count_nonzero(self._rows[:self._n, -1]))

    def samples_us(self) -> dict[str, np.ndarray]:
        """Per-step times [us] of the stamped steps (see the class doc): every phase and the
        whole ``control`` call."""
        rows = self._rows[:self._n]
        rows = rows[rows[:, -1] != 0.0]
        if not rows.shape[0]:
            return {}
        names = [*self.phases, TOTAL]
        return {name: rows[:, i] * 1e6 for i, name in enumerate(names)}


@numba.njit(cache=True)
def _close_stamped(stamps, acc, phases, within, own, cost_s, rows, n, total, collected):
    """:meth:`StampProfiler._close_step`: the stamps folded (:func:`_fold_stamps`), then, while
    ``n`` is below the rows' capacity, this step's phases, ``total`` and whether it was stamped
    into ``rows[n]``, and the phases cleared. Returns what :func:`_fold_stamps` returned."""
    found = _fold_stamps(stamps, acc, phases, within, own, cost_s)
    if found < 0:
        return found
    k = acc.shape[0]
    if n < rows.shape[0]:
        for i in range(k):
            rows[n, i] = acc[i]
        rows[n, k] = total
        rows[n, k + 1] = 1.0 if (found > 0 or collected) else 0.0
    for i in range(k):
        acc[i] = 0.0
    return found


@numba.njit(cache=True)
def _fold_stamps(stamps, acc, phases, within, own, cost_s):
    """:meth:`StampProfiler.collect` on its arrays: 1 when folded (stamps cleared), 0 when
    there were none, -1 when some are missing or out of order (left as they are)."""
    n = stamps.shape[0]
    if stamps[0] == 0:
        return 0
    for i in range(1, n):
        if stamps[i] == 0 or stamps[i] < stamps[i - 1]:
            return -1
    charged = cost_s
    for i in range(n - 1):
        raw = (stamps[i + 1] - stamps[i]) * 1e-9
        net = max(raw - cost_s, 0.0)
        acc[phases[i]] += net
        charged += raw - net
    acc[within] -= (stamps[n - 1] - stamps[0]) * 1e-9 + cost_s
    acc[own] += charged
    for i in range(n):
        stamps[i] = 0
    return 1


def breakdown_source(profiler: StepProfiler | None) -> str | None:
    """How ``profiler``'s breakdown was measured: ``"stamps"`` (a compiled step's own clock
    stamps, :class:`StampProfiler`, for at least one step), ``"phases"`` (Python timers around
    the parts' calls), None without a profiler."""
    if profiler is None:
        return None
    if isinstance(profiler, StampProfiler) and profiler.n_stamped > 0:
        return "stamps"
    return "phases"
