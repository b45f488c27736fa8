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


# The schedule's numbers in one float array (``times``: period [s], duty, 1 before the first
# update, then the n legs' offsets and phases) and its flags in one bool array (``flags``, rows
# in_stance, lift_off, touch_down), so that a compiled caller passes the gait as two arguments.
T_PERIOD, T_DUTY, T_FIRST, T_OFFSETS = 0, 1, 2, 3
F_STANCE, F_LIFT_OFF, F_TOUCH_DOWN = 0, 1, 2


@njit(cache=True)
def gait_phase(times, flags):
    """The legs' phases, a view of ``times``."""
    n = flags.shape[1]
    return times[T_OFFSETS + n:T_OFFSETS + 2 * n]


@njit(cache=True)
def schedule(t_s, times, flags):
    """:meth:`PeriodicGait.update` on the gait's two arrays (see ``T_*``, ``F_*``)."""
    n = flags.shape[1]
    lifted = _schedule(t_s, times[T_PERIOD], times[T_DUTY], times[T_OFFSETS:T_OFFSETS + n],
                       times[T_FIRST] != 0.0, flags[F_STANCE], gait_phase(times, flags),
                       flags[F_LIFT_OFF], flags[F_TOUCH_DOWN])
    times[T_FIRST] = 0.0
    return lifted


class PeriodicGait:
    """Contact schedule: ``update(t_s)`` fills ``in_stance`` and ``phase`` of every leg.

    ``phase`` is the leg's phase in its current stance or swing segment, in [0, 1).
    ``lift_off`` flags legs that switched from stance to swing at this update, ``touch_down``
    the reverse, so callers can latch lift-off foot positions. The arrays are views of
    ``times`` and ``flags`` (see ``T_*``, ``F_*``), which compiled code updates through
    :func:`schedule`.
    """

    def __init__(self, period_s: float, duty: float, offsets):
        if period_s <= 0:
            raise ConfigError(f"gait period must be > 0 s, got {period_s!r}")
        if not 0.0 < duty < 1.0:
            raise ConfigError(f"gait duty must be in (0, 1), got {duty!r}")
        self.period_s = float(period_s)
        self.duty = float(duty)
        offsets = np.ascontiguousarray(offsets, dtype=float).reshape(-1)
        n = offsets.shape[0]
        self.times = np.zeros(T_OFFSETS + 2 * n)
        self.times[T_PERIOD], self.times[T_DUTY], self.times[T_FIRST] = period_s, duty, 1.0
        self.offsets = self.times[T_OFFSETS:T_OFFSETS + n]
        self.offsets[:] = offsets
        self.phase = self.times[T_OFFSETS + n:]
        self.flags = np.zeros((3, n), dtype=bool)
        self.in_stance = self.flags[F_STANCE]
        self.in_stance[:] = True
        self.lift_off = self.flags[F_LIFT_OFF]
        self.touch_down = self.flags[F_TOUCH_DOWN]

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
        return schedule(t_s, self.times, self.flags)

    def reset(self) -> None:
        self.times[T_FIRST] = 1.0
        self.in_stance[:] = True
        self.phase[:] = 0.0
