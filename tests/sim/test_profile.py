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
