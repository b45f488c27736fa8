"""The alternating closed-loop timing that the benchmark scripts share."""

from __future__ import annotations

import math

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
