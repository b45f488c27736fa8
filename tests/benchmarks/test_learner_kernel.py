"""The denominator of a robot's in-loop learner target: the windows its residual holds."""

from __future__ import annotations

import pytest

from resadapt.experiments.bench.learner import residual_windows, windows_update_us
from resadapt.experiments.run import RunRequest, resolve


def _residual(robot: str, **overrides):
    from resadapt.experiments.run import build_robot

    request = RunRequest(robot=robot, controller="residual", overrides=overrides)
    spec, _, config, _ = resolve(request)
    return build_robot(spec, config, request).residual


@pytest.mark.parametrize(("robot", "overrides", "shapes"), [
    ("biped", {}, [(4, 4, 100)]),
    # the A1's split residual: five rows in the shared window, the roll row in its own
    ("quadruped", {}, [(6, 5, 100), (6, 1, 500)]),
    ("quadruped", {"roll_unit": 0.0}, [(6, 6, 100)]),  # one window
    ("quadruped", {"roll_unit": 0.0, "learner.window": 40}, [(6, 6, 40)]),
])
def test_residual_windows_are_the_ones_the_robot_learns_with(robot, overrides, shapes):
    windows = residual_windows(_residual(robot, **overrides))
    assert [(w.n_inputs, w.n_outputs, w.window) for w in windows] == shapes


def test_no_window_no_kernel_cost():
    assert residual_windows(_residual("quadruped", **{"learner.method": "rls"})) == []
    assert windows_update_us([]) == {"update_us": 0.0, "windows": []}


def test_windows_update_us_sums_each_window_of_its_own_shape():
    windows = residual_windows(_residual("quadruped"))
    out = windows_update_us(windows, repeats=1, steps=50)
    assert [(w["n_outputs"], w["window"]) for w in out["windows"]] == [(5, 100), (1, 500)]
    assert all(w["update_us"] > 0 for w in out["windows"])
    assert out["update_us"] == pytest.approx(sum(w["update_us"] for w in out["windows"]),
                                             abs=2e-3)
