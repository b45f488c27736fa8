"""Acceleration from measured velocities: ydd is rarely measured directly.

``FiniteDifferenceAccel(n, dt)`` returns ``(v_t - v_{t-1}) / dt``, the mean acceleration over
the last sampling interval, optionally through a first-order low-pass filter with cut-off
``cutoff_hz`` (alpha = dt / (dt + 1 / (2 pi f_c))). A non-finite velocity is not used: the
estimator returns None and keeps its last good velocity, so the next difference spans the gap.
"""

from __future__ import annotations

import math

import numpy as np


class FiniteDifferenceAccel:
    def __init__(self, n: int, dt: float, cutoff_hz: float | None = None):
        self.n = n
        self.dt = dt
        self.cutoff_hz = cutoff_hz
        self._alpha = 1.0 if not cutoff_hz else dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))
        self._last = np.zeros(n)
        self._value = np.zeros(n)
        self._gap = 1
        self._have_last = False
        self._have_value = False

    @property
    def ready(self) -> bool:
        return self._have_value

    def update(self, velocity) -> np.ndarray | None:
        """Feed this sample's velocity; the acceleration estimate, or None if not available."""
        v = np.asarray(velocity, dtype=float)
        if not np.all(np.isfinite(v)):
            self._gap += 1
            return None
        if not self._have_last:
            self._last[:] = v
            self._have_last = True
            self._gap = 1
            return None
        raw = (v - self._last) / (self.dt * self._gap)
        self._last[:] = v
        self._gap = 1
        if self._have_value and self._alpha < 1.0:
            self._value += self._alpha * (raw - self._value)
        else:
            self._value[:] = raw
        self._have_value = True
        return self._value.copy()

    def reset(self) -> None:
        self._have_last = self._have_value = False
        self._gap = 1
