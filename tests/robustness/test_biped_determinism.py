"""RABBIT: same seed and config -> the same summary (apart from timing); faults follow the seed."""

from __future__ import annotations

import numpy as np
from helpers import without_timing

from resadapt.experiments.run import RunRequest, execute


def test_biped_residual_mass2x_same_seed_same_summary():
    request = RunRequest("biped", "residual", "mass2x", {}, 2.0, seed=3)
    first, second = execute(request), execute(request)
    assert not first.summary["fell"]
    assert without_timing(first.summary) == without_timing(second.summary)
    for key in first.series:
        np.testing.assert_array_equal(first.series[key], second.series[key], err_msg=key)


def test_biped_faults_repeat_under_a_seed_and_change_with_it():
    faults = {"faults.sensor_nan_rate": "0.02", "faults.dropout_rate": "0.02"}
    a, b, c = (execute(RunRequest("biped", "residual", "mass2x", faults, 0.5, seed=s)).summary
               for s in (5, 5, 6))
    assert without_timing(a) == without_timing(b) and a["sensor_faults"] > 0
    assert (a["sensor_faults"], a["metrics"]) != (c["sensor_faults"], c["metrics"])
