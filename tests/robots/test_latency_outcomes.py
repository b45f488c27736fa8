"""Outcomes the latency and noise settings promise (docs/results/latency.md), run in full:
slow, run them with ``-m slow``."""

from __future__ import annotations

import pytest

from resadapt.config import apply_overrides
from resadapt.robots import get_robot
from resadapt.sim.loop import run_loop


def _run(robot, scenario, overrides, duration, controller="residual", seed=0):
    spec = get_robot(robot)
    config = apply_overrides(spec.default_config(),
                             {**spec.scenario(scenario).overrides, **overrides})
    return run_loop(spec.build(config, controller, seed), duration)


@pytest.mark.slow
def test_a1_with_12kg_walks_with_2ms_each_way():
    result = _run("quadruped", "payload-12kg",
                  {"delay.sensor": "0.002", "delay.actuation": "0.002"}, 10.0)
    assert not result.fell, result.fall_reason


@pytest.mark.slow
def test_biped_walks_the_nominal_plant_with_realistic_sensor_noise():
    result = _run("biped", "nominal", {"sensor_noise": "1"}, 20.0)
    assert not result.fell, result.fall_reason
