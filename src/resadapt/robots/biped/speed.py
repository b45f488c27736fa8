"""Event-based overspeed limiter: a longer step after a step that was too fast.

The virtual constraints fix the shape of a step, not its speed: the speed is set by the zero
dynamics and the impact map. With a 4x torso the reference gait's orbit is faster (measured
with the plant's own model in the controller: step 0.38 -> 0.28 s, 0.94 m/s) and the
tracking that the faster gait needs makes the learned controller fall. At every touchdown,
with v the mean forward hip speed [m/s] over the step that just ended::

    offset = -gain * max(v - max_speed, 0),   clipped at -max_offset   [rad]

is added to the last two Bezier coefficients of the swing hip for the new step (the end
slope dh/ds is unchanged): the swing foot lands further forward, the longer step loses more
speed at impact (Raibert-like foot placement, an HZD-standard event-based correction). It is
one-sided, a limit: below ``max_speed`` (the gait's design speed, 0.75 m/s; the reference
orbit walks at 0.70 m/s here) the gait is the reference gait, so the nominal plant and the
scenarios that walk slower (right-leg4x, 0.60 m/s) are unaffected. The first step, with no
finished step to measure, is never corrected. Both controllers use it alike.
"""

from __future__ import annotations

import math

import numpy as np

from resadapt.robots.biped.gait import Gait

SWING_HIP_ROW = 2


class OverspeedLimiter:
    """Per-step swing-hip correction of the gait's Bezier coefficients (see module doc)."""

    def __init__(self, gait: Gait, gain: float, max_speed_mps: float, max_offset_rad: float):
        self.gait = gait
        self.gain = gain
        self.max_speed_mps = max_speed_mps
        self.max_offset_rad = max_offset_rad
        self.alpha = gait.alpha.copy()  # the coefficients in force, 4 x (M+1)
        self.offset_rad = 0.0
        self.last_speed_mps = math.nan
        self._x0 = math.nan
        self._t0 = math.nan

    def touchdown(self, t_s: float, hip_x_m: float) -> np.ndarray:
        """A step ended at time ``t_s`` with the hip at ``hip_x_m``: coefficients of the next."""
        if math.isfinite(self._x0) and t_s > self._t0:
            v = (hip_x_m - self._x0) / (t_s - self._t0)
            self.last_speed_mps = v
            if self.gain > 0.0:
                offset = -self.gain * max(v - self.max_speed_mps, 0.0)
                self.offset_rad = max(offset, -self.max_offset_rad)
                row = self.gait.alpha[SWING_HIP_ROW]
                self.alpha[SWING_HIP_ROW, -2:] = row[-2:] + self.offset_rad
        self._x0, self._t0 = hip_x_m, t_s
        return self.alpha
