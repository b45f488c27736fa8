"""A sudden dynamics jump: +8 kg dropped on the trotting A1; the residual walks through it."""

from __future__ import annotations

import numpy as np

from resadapt.config import apply_overrides
from resadapt.experiments.run import RunRequest, execute, resolve
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.robot import payload_mass_at


def test_payload_step_scenario_is_8kg_at_3s():
    _, scenario, config, duration = resolve(RunRequest("quadruped", scenario="payload-step"))
    assert duration == 8.0
    assert payload_mass_at(config, 2.999) == 0.0
    assert payload_mass_at(config, 3.0) == 8.0 and payload_mass_at(config, 100.0) == 8.0


def test_residual_walks_through_a_shortened_payload_step():
    step_s = 1.2
    overrides = {"payload.schedule": f"0:{step_s},8:5"}
    out = execute(RunRequest("quadruped", "residual", "no-payload", overrides, 2.6, seed=0))
    s, series = out.summary, out.series
    assert not s["fell"], s["fall_reason"]
    t = series["t"]
    assert series["payload_mass"][t < step_s].max() == 0.0
    assert series["payload_mass"][t > step_s + 0.01].min() == 8.0
    settled = t > step_s + 0.8  # the window (k = 100, 0.2 s) has refilled with 8 kg samples
    height_error = np.abs(series["height"][settled] - series["height_cmd"][settled]).mean()
    speed = series["vx"][settled].mean()
    assert height_error < 0.02, height_error
    assert speed > 0.35, speed
    assert s["qp_failures"] == 0
    # the learned bias took up the weight: its z row moved after the step
    bias_z = series["residual_bias"][:, 2]
    assert abs(bias_z[settled].mean() - bias_z[(t > 0.5) & (t < step_s)].mean()) > 1.0
    # without the residual the same step sags the trunk (measured: 37 mm vs 3 mm)
    nominal = execute(RunRequest("quadruped", "nominal", "no-payload", overrides, 2.6)).series
    late = nominal["t"] > step_s + 0.8
    sag = np.abs(nominal["height"][late] - nominal["height_cmd"][late]).mean() if late.any() \
        else np.inf  # fell before: a sag all the same
    assert sag > 3 * height_error


def test_override_of_the_schedule_is_validated():
    config = apply_overrides(SPEC.default_config(), {"payload.schedule": "0:3,8:5"})
    assert config.payload.schedule == ((0.0, 3.0), (8.0, 5.0))
