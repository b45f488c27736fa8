"""Opt-in phase timing: exclusive times that add up, and nothing changes until attached."""

from __future__ import annotations

import time

import numpy as np
from helpers import without_timing

from resadapt.experiments.run import RunRequest, execute
from resadapt.sim.profile import StepProfiler


class Parts:
    def inner(self):
        time.sleep(0.002)

    def outer(self):
        time.sleep(0.001)
        self.inner()


class Toy:
    def __init__(self):
        self.parts = Parts()

    def control(self):
        self.parts.outer()
        return 42


def test_exclusive_times_add_up_to_the_step():
    toy = Toy()
    plain = toy.control
    profiler = StepProfiler()
    profiler.wrap(toy.parts, "inner", "inner")
    profiler.wrap(toy.parts, "outer", "outer")
    profiler.attach(toy)
    assert toy.control is not plain and toy.control.__wrapped__ == plain
    for _ in range(5):
        assert toy.control() == 42
    samples = profiler.samples_us()
    assert profiler.n_steps == 5 and set(samples) == {"inner", "outer", "other", "control"}
    total = samples["inner"] + samples["outer"] + samples["other"]
    np.testing.assert_allclose(total, samples["control"], rtol=0.05)
    assert np.all(samples["inner"] >= 1900) and np.all(samples["outer"] >= 900)
    assert np.all(samples["outer"] < samples["inner"])  # inner's time is not charged twice
    other = Toy()
    assert "control" not in other.__dict__  # other instances untouched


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
