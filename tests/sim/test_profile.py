"""Opt-in phase timing: exclusive times that add up, and nothing changes until attached."""

from __future__ import annotations

import numpy as np
from helpers import without_timing

from resadapt.experiments.run import RunRequest, execute
from resadapt.sim.profile import StepProfiler


class FakeClock:
    """Time that moves only when the toy says it worked: exact, whatever the machine's load."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class Parts:
    def __init__(self, clock: FakeClock):
        self.clock = clock

    def inner(self):
        self.clock.now += 0.002

    def outer(self):
        self.clock.now += 0.001
        self.inner()


class Toy:
    def __init__(self, clock: FakeClock | None = None):
        self.clock = clock or FakeClock()
        self.parts = Parts(self.clock)

    def control(self):
        self.parts.outer()
        self.clock.now += 0.0005  # unattributed work: "other"
        return 42


def test_exclusive_times_add_up_to_the_step():
    toy = Toy()
    plain = toy.control
    profiler = StepProfiler(clock=toy.clock)
    profiler.wrap(toy.parts, "inner", "inner")
    profiler.wrap(toy.parts, "outer", "outer")
    profiler.attach(toy)
    assert toy.control is not plain and toy.control.__wrapped__ == plain
    for _ in range(5):
        assert toy.control() == 42
    samples = profiler.samples_us()
    assert profiler.n_steps == 5 and set(samples) == {"inner", "outer", "other", "profiler",
                                                       "control"}
    # exclusive times: inner's 2 ms are not charged to outer again
    np.testing.assert_allclose(samples["inner"], 2000.0)
    np.testing.assert_allclose(samples["outer"], 1000.0)
    np.testing.assert_allclose(samples["other"], 500.0)
    np.testing.assert_allclose(samples["control"], 3500.0)
    np.testing.assert_allclose(samples["profiler"], 0.0)
    other = Toy()
    assert "control" not in other.__dict__  # other instances untouched


class TickingClock(FakeClock):
    """Every reading costs 1 us: the timers' own work shows up, as on a real machine."""

    def __call__(self) -> float:
        self.now += 1e-6
        return self.now


def test_the_timers_own_cost_is_not_charged_to_the_enclosing_phase():
    toy = Toy(TickingClock())
    profiler = StepProfiler(clock=toy.clock)
    profiler.wrap(toy.parts, "inner", "inner")
    profiler.wrap(toy.parts, "outer", "outer")
    profiler.attach(toy)
    toy.control()
    samples = profiler.samples_us()
    # each phase: its work, the clock reading that closes its own interval and, of the four
    # readings of a wrapper it calls, the first (nothing can be read before it); the other
    # readings are the profiler's
    np.testing.assert_allclose(samples["inner"], 2001.0)
    np.testing.assert_allclose(samples["outer"], 1002.0)
    np.testing.assert_allclose(samples["other"], 502.0)
    total = sum(samples[k] for k in ("inner", "outer", "other", "profiler"))
    # in no phase: the step's closing reading and the first of the outermost wrapper
    np.testing.assert_allclose(total, samples["control"] - 2.0)
    assert samples["profiler"] > 0.0


def test_quadruped_and_arm_report_a_breakdown_when_asked():
    for robot, scenario in (("quadruped", "no-payload"), ("arm", "payload")):
        plain = execute(RunRequest(robot, "residual", scenario, {}, 0.2))
        assert "breakdown_us" not in plain.summary["timing"]
        assert plain.robot.timing_breakdown_us() is None
        out = execute(RunRequest(robot, "residual", scenario, {"profile": "true"}, 0.2))
        phases = out.summary["timing"]["breakdown_us"]
        for name in ("estimation", "nominal_model", "learner", "other", "control"):
            assert phases[name] >= 0, (robot, name)
        if robot == "quadruped":
            assert {"qp_build", "qp_solve", "gait", "legs"} <= set(phases)
        # profiling changes timing only, never the run
        assert (without_timing(plain.summary, "overrides")
                == without_timing(out.summary, "overrides"))


class StampedToy(Toy):
    """A step whose 'compiled' part writes its own stamps [ns] (set by the test), within a
    control call the fake clock times at 10 us."""

    def __init__(self, stamps_ns):
        super().__init__()
        self.stamps_ns = stamps_ns
        self.profiler = None

    def control(self):
        if self.stamps_ns is not None:
            self.profiler.stamps[:] = self.stamps_ns
        self.clock.now += 10e-6
        return 7


def test_stamped_phases_move_out_of_the_enclosing_phase_and_add_up():
    from resadapt.sim.profile import StampProfiler

    toy = StampedToy([1000, 3000, 3500])
    p = toy.profiler = StampProfiler(("a", "b"), clock=toy.clock, stamp_cost_ns=100.0)
    p.attach(toy)
    assert p.address == p.stamps.ctypes.data and p.stamps.dtype == np.int64
    for _ in range(3):
        assert toy.control() == 7
        assert (p.stamps == 0).all()  # collected and cleared after each step
    s = p.samples_us()
    assert p.n_stamped == p.n_steps == 3
    # each interval holds one clock call, the step one more: those are the profiler's
    np.testing.assert_allclose(s["a"], 1.9)
    np.testing.assert_allclose(s["b"], 0.4)
    np.testing.assert_allclose(s["other"], 10.0 - 2.5 - 0.1)
    np.testing.assert_allclose(s["profiler"], 0.3)
    np.testing.assert_allclose(s["a"] + s["b"] + s["other"] + s["profiler"], s["control"])
    assert set(p.medians_us()) == {"a", "b", "other", "profiler", "control"}


def test_steps_without_stamps_are_left_out_and_bad_stamps_raise():
    import pytest

    from resadapt.sim.profile import StampProfiler

    toy = StampedToy(None)  # a phase-by-phase step: no stamps
    p = toy.profiler = StampProfiler(("a", "b"), clock=toy.clock, stamp_cost_ns=0.0)
    p.attach(toy)
    toy.control()
    assert p.samples_us() == {} and p.n_stamped == 0 and p.n_steps == 1
    toy.stamps_ns = [5, 9, 20]
    toy.control()
    assert p.n_stamped == 1 and p.samples_us()["a"].shape == (1,)
    toy.stamps_ns = [5, 0, 20]  # incomplete
    with pytest.raises(RuntimeError, match="incomplete or unordered"):
        toy.control()
    toy.stamps_ns = [5, 30, 20]  # unordered
    with pytest.raises(RuntimeError, match="incomplete or unordered"):
        toy.control()
    with pytest.raises(ValueError, match="distinct"):
        StampProfiler(("a", "a"), stamp_cost_ns=0.0)
    with pytest.raises(ValueError, match="profiler's own"):
        StampProfiler(("other",), stamp_cost_ns=0.0)


def test_a_compiled_step_stamps_monotone_phases_within_the_whole_step():
    """The real clock: a kernel stamping through its table entry (0: no clock call), its
    phases and the Python-side ones composing, stamps never more than the step."""
    import numba

    from resadapt._compiled import clock_ns
    from resadapt.sim.mujoco_c import i64_array
    from resadapt.sim.profile import StampProfiler

    @numba.njit
    def kernel(table, x):
        stamps = table[0]
        if stamps != 0:
            st = i64_array(stamps, 3)
            st[0] = clock_ns()
        acc = 0.0
        for i in range(2000):
            acc += math.sin(x + i)
        if stamps != 0:
            st[1] = clock_ns()
        for i in range(500):
            acc += math.cos(x + i)
        if stamps != 0:
            st[2] = clock_ns()
        return acc

    import math

    class Robot:
        def __init__(self):
            self.table = np.zeros(1, dtype=np.int64)
            self.profiler = None

        def estimate(self):
            return sum(range(50))

        def control(self):
            self.estimate()
            return kernel(self.table, 0.5)

    plain = Robot().control()
    robot = Robot()
    p = robot.profiler = StampProfiler(("sines", "cosines"))
    p.wrap(robot, "estimate", "estimation")
    p.attach(robot)
    robot.table[0] = p.address
    for _ in range(50):
        assert robot.control() == plain  # timing never changes the result
    s = p.samples_us()
    assert p.n_stamped == 50
    assert set(s) == {"sines", "cosines", "estimation", "other", "profiler", "control"}
    assert (s["sines"] > 0).all() and (s["cosines"] >= 0).all()
    assert (s["sines"] + s["cosines"] <= s["control"]).all()
    parts = sum(s[k] for k in ("sines", "cosines", "estimation", "other", "profiler"))
    assert (parts <= s["control"] + 1e-6).all()


def test_several_stamped_calls_in_one_step_add_up():
    """A step that makes two stamped calls collects after the first: both count."""
    from resadapt.sim.profile import StampProfiler

    toy = StampedToy(None)
    p = toy.profiler = StampProfiler(("a", "b"), clock=toy.clock, stamp_cost_ns=0.0)

    def control():
        p.stamps[:] = (100, 300, 400)
        assert p.collect()
        assert not p.collect()  # nothing new since
        p.stamps[:] = (1000, 1500, 1600)
        toy.clock.now += 10e-6
        return 7

    toy.control = control
    p.attach(toy)
    toy.control()
    s = p.samples_us()
    assert p.n_stamped == 1
    np.testing.assert_allclose(s["a"], 0.2 + 0.5)
    np.testing.assert_allclose(s["b"], 0.1 + 0.1)
    np.testing.assert_allclose(s["other"], 10.0 - 0.9)
