"""Overspeed limiter: longer steps only after a step faster than the limit."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.robots.biped.gait import load_gait
from resadapt.robots.biped.speed import SWING_HIP_ROW, OverspeedLimiter


def test_only_steps_above_the_limit_lengthen_the_next_swing():
    g = load_gait()
    lim = OverspeedLimiter(g, gain=0.3, max_speed_mps=0.75, max_offset_rad=0.1)
    np.testing.assert_array_equal(lim.touchdown(0.4, 0.28), g.alpha)  # first: nothing measured
    np.testing.assert_array_equal(lim.touchdown(0.8, 0.28 + 0.4 * 0.70), g.alpha)  # slow: none
    alpha = lim.touchdown(1.2, 0.56 + 0.4 * 0.95)  # 0.2 m/s too fast
    assert lim.last_speed_mps == pytest.approx(0.95)
    assert lim.offset_rad == pytest.approx(-0.06)
    row, ref = alpha[SWING_HIP_ROW], g.alpha[SWING_HIP_ROW]
    np.testing.assert_allclose(row[-2:], ref[-2:] - 0.06)  # end shifts, end slope kept
    np.testing.assert_array_equal(row[:-2], ref[:-2])
    np.testing.assert_array_equal(np.delete(alpha, SWING_HIP_ROW, 0),
                                  np.delete(g.alpha, SWING_HIP_ROW, 0))
    lim.touchdown(1.6, 0.94 + 0.4 * 5.0)  # absurdly fast: bounded
    assert lim.offset_rad == pytest.approx(-0.1)
    assert np.all(g.alpha[SWING_HIP_ROW, -2:] - lim.alpha[SWING_HIP_ROW, -2:] <= 0.1 + 1e-12)


def test_zero_gain_is_the_reference_gait():
    g = load_gait()
    lim = OverspeedLimiter(g, gain=0.0, max_speed_mps=0.75, max_offset_rad=0.1)
    for k in range(4):
        np.testing.assert_array_equal(lim.touchdown(0.3 * k, 0.5 * k), g.alpha)
    assert lim.offset_rad == 0.0
