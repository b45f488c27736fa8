"""Named per-leg views: ``state.legs.FL.foot_body`` instead of ``state.foot_body[1]``.

Compiled kernels index the (4, ...) arrays directly; Python code that handles one leg reads it
by name. The views share memory with the arrays they come from, so they always show the
current values.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .constants import LEG_NAMES


@dataclass(frozen=True)
class Leg:
    """One leg's rows: joints (hip abduction, thigh, calf) and foot, as views."""

    name: str
    index: int  # position in LEG_NAMES (FR, FL, RR, RL)
    q: np.ndarray  # (3,) joint angles [rad]
    qd: np.ndarray  # (3,) joint velocities [rad/s]
    foot_body: np.ndarray  # (3,) foot centre relative to the trunk, trunk frame [m]
    foot_world: np.ndarray  # (3,) the same vector in world axes [m]
    jac: np.ndarray  # (3, 3) d foot_body / d q


class Legs:
    """The four legs of a state by name (``legs.FR`` ... ``legs.RL``), or by index; iterating
    gives them in ``LEG_NAMES`` order."""

    FR: Leg
    FL: Leg
    RR: Leg
    RL: Leg

    def __init__(self, state):
        self._legs = tuple(
            Leg(name, i, state.q[3 * i:3 * i + 3], state.qd[3 * i:3 * i + 3],
                state.foot_body[i], state.foot_world[i], state.jac[i])
            for i, name in enumerate(LEG_NAMES)
        )
        for leg in self._legs:
            setattr(self, leg.name, leg)

    def __getitem__(self, key: int | str) -> Leg:
        return getattr(self, key) if isinstance(key, str) else self._legs[key]

    def __iter__(self) -> Iterator[Leg]:
        return iter(self._legs)

    def __len__(self) -> int:
        return len(self._legs)
