"""Same seed and config -> the same summary (apart from timing) and the same time series."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import without_timing

from resadapt.experiments.run import RunRequest, execute

CASES = {
    "arm": RunRequest("arm", "residual", "payload", {"sensor_noise": "0.02"}, 0.5, seed=7),
    "quadruped-kalman": RunRequest(
        "quadruped", "residual", "no-payload",
        {"estimator": "kalman", "sensor_noise": "1", "learn": "linear",
         "faults.dropout_rate": "0.01", "faults.sensor_nan_rate": "0.01"}, 0.6, seed=7),
    "biped": RunRequest("biped", "residual", "mass2x", {}, 0.4, seed=7),
}


@pytest.mark.parametrize("name", list(CASES))
def test_same_seed_same_summary_and_series(name):
    request = CASES[name]
    first, second = execute(request), execute(request)
    assert without_timing(first.summary) == without_timing(second.summary)
    assert first.series.keys() == second.series.keys()
    for key in first.series:
        np.testing.assert_array_equal(first.series[key], second.series[key], err_msg=key)


def test_seed_changes_the_noisy_quadruped_run():
    request = CASES["quadruped-kalman"]
    other = RunRequest(request.robot, request.controller, request.scenario, request.overrides,
                       request.duration_s, seed=8)
    a, b = execute(request), execute(other)
    assert not np.array_equal(a.series["vx_est"], b.series["vx_est"])  # noise follows the seed
