"""Open-loop periodic gait scheduler (any number of legs).

Each leg runs the same cycle of ``period_s``, shifted by its ``offset`` (fraction of a cycle).
Within a cycle a leg is in stance for the first ``duty`` fraction, then swings. A trot has two
diagonal pairs half a cycle apart: ``PeriodicGait.trot(0.5, 0.6)`` gives 0.3 s stance and 0.2 s
swing, with two 0.05 s four-foot phases per cycle.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from resadapt.errors import ConfigError


@njit(cache=True)
def _schedule(t_s, period_s, duty, offsets, first, in_stance, phase, lift_off, touch_down):
    """Fill the schedule at ``t_s`` in place; True if some leg lifted off (see update)."""
    lifted = False
    for leg in range(offsets.shape[0]):
        cycle = (t_s / period_s + offsets[leg]) % 1.0
        stance = cycle < duty
        lift_off[leg] = not first and in_stance[leg] and not stance
        touch_down[leg] = not first and not in_stance[leg] and stance
        lifted = lifted or lift_off[leg]
        in_stance[leg] = stance
        phase[leg] = cycle / duty if stance else (cycle - duty) / (1.0 - duty)
    return lifted


class PeriodicGait:
    """Contact schedule: ``update(t_s)`` fills ``in_stance`` and ``phase`` of every leg.

    ``phase`` is the leg's phase in its current stance or swing segment, in [0, 1).
    ``lift_off`` flags legs that switched from stance to swing at this update, ``touch_down``
    the reverse, so callers can latch lift-off foot positions.
    """

    def __init__(self, period_s: float, duty: float, offsets):
        if period_s <= 0:
            raise ConfigError(f"gait period must be > 0 s, got {period_s!r}")
        if not 0.0 < duty < 1.0:
            raise ConfigError(f"gait duty must be in (0, 1), got {duty!r}")
        self.period_s = float(period_s)
        self.duty = float(duty)
        self.offsets = np.ascontiguousarray(offsets, dtype=float)
        n = self.offsets.shape[0]
        self.in_stance = np.ones(n, dtype=bool)
        self.phase = np.zeros(n)
        self.lift_off = np.zeros(n, dtype=bool)
        self.touch_down = np.zeros(n, dtype=bool)
        self._first = True

    @classmethod
    def trot(cls, period_s: float = 0.5, duty: float = 0.6) -> PeriodicGait:
        """Legs FR, FL, RR, RL; diagonal pairs FR+RL and FL+RR half a cycle apart."""
        return cls(period_s, duty, (0.0, 0.5, 0.5, 0.0))

    @property
    def stance_duration_s(self) -> float:
        return self.duty * self.period_s

    @property
    def swing_duration_s(self) -> float:
        return (1.0 - self.duty) * self.period_s

    def update(self, t_s: float) -> bool:
        """The schedule at time ``t_s`` [s]; True if some leg lifted off at this update."""
        lifted = _schedule(t_s, self.period_s, self.duty, self.offsets, self._first,
                           self.in_stance, self.phase, self.lift_off, self.touch_down)
        self._first = False
        return lifted

    def reset(self) -> None:
        self._first = True
        self.in_stance[:] = True
        self.phase[:] = 0.0
