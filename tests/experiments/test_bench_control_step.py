"""The alternating closed-loop timing that the benchmark scripts share; the bench's
breakdown and how it was measured."""

from __future__ import annotations

import math

import pytest

from resadapt.experiments.bench.control_step import alternating_step_medians
from resadapt.robots.arm import SPEC


def test_alternating_step_medians_runs_each_variant_fresh_every_round():
    built = []

    def make(variant):
        built.append(variant)
        return SPEC.build(SPEC.default_config(), variant, 0)

    medians = alternating_step_medians(make, ("nominal", "residual"), rounds=2, duration_s=0.05,
                                       warm_s=0.02)
    # a warm-up robot of each, then each variant in turn, every round
    assert built == ["nominal", "residual"] * 3
    assert set(medians) == {"nominal", "residual"}
    assert all(len(v) == 2 and all(math.isfinite(x) and x > 0 for x in v)
               for v in medians.values())


def test_the_breakdown_says_how_it_was_measured():
    """The biped's step stamps itself (the path that runs); a robot whose profiled step is
    the parts' path (the arm, here on a scenario of its own) still benches, from its timers."""
    from resadapt.experiments.bench.control_step import bench_robot

    biped = bench_robot("biped", 0.2, repeats=1)
    assert biped["breakdown_source"] == "stamps" and biped["breakdown_steps"] == 198
    assert biped["stamp_cost_ns"] > 0
    phases = biped["breakdown_us"]
    assert {"outputs", "nominal_model", "learner", "qp_build", "qp_solve", "take_input",
            "other", "profiler", "control"} == set(phases)
    assert sum(v for k, v in phases.items() if k != "control") == pytest.approx(
        phases["control"], rel=0.5)  # medians of parts, not parts of one step
    arm = bench_robot("arm", 0.2, repeats=1, scenario="payload")
    assert arm["breakdown_source"] == "phases" and arm["stamp_cost_ns"] is None
    assert arm["breakdown_steps"] > 0 and arm["breakdown_us"]["control"] > 0
