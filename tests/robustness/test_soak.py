"""10^7 window-ridge updates on a hostile stream stay at round-off of an exact refit."""

from __future__ import annotations

import pytest

from resadapt.experiments.bench import soak_learner


def test_short_soak_stays_exact():
    result = soak_learner(steps=100_000, checkpoints=20)
    assert result["max_relative_error_vs_refit"] < 1e-8, result
    assert result["max_relative_drift_vs_fresh"] < 1e-8, result


@pytest.mark.slow
def test_soak_ten_million_updates_without_drift(record_property):
    result = soak_learner(steps=10_000_000, checkpoints=200)
    for key, value in result.items():
        record_property(key, value)
    print(result)
    assert result["steps"] == 10_000_000
    # median ~2e-11; the worst checkpoints (offset/scale ~3e4 just after a change) ~7e-9
    assert result["max_relative_error_vs_refit"] < 5e-8, result
    # what 10^7 steps of history add over a fresh learner fed the same window
    assert result["max_relative_drift_vs_fresh"] < 5e-8, result
    # no growth with time: the end of the soak as exact as its start, to round-off
    assert result["last_tenth_max_vs_refit"] < 1e-8, result
    assert result["median_relative_error_vs_refit"] < 1e-9, result
