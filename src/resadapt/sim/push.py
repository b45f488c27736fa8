"""A shove: an external force on one body for a while, unknown to the controller (``push.*``).

The plant gets ``push.force`` (world frame [N]; the planar biped feels x and z only) on its
trunk/torso from ``push.time`` for ``push.duration`` seconds, through MuJoCo's
``xfrc_applied`` at the body's centre of mass, refreshed before every physics substep so the
window is resolved to the physics step. ``--set push=60,0,0`` sets the force (and keeps the
default time 2 s and duration 0.1 s). The controller's model never contains it: a push is a
disturbance the residual can only see as a transient in its labels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from resadapt.errors import ConfigError, UnknownChoiceError


@dataclass(frozen=True)
class PushConfig:
    """``push.force`` [N] (x, y, z, world) from ``push.time`` [s] for ``push.duration`` [s]."""

    SCALAR_FIELD = "force"

    force: tuple[float, ...] = field(
        default=(0.0, 0.0, 0.0), metadata={"help": "external force on the trunk [N] (x,y,z world)"}
    )
    time: float = field(default=2.0, metadata={"help": "push start [s]"})
    duration: float = field(default=0.1, metadata={"help": "push length [s]"})

    @staticmethod
    def validate_force(value, key):
        if len(value) != 3 or not all(math.isfinite(v) for v in value):
            raise ConfigError(f"bad value for {key}: needs 3 finite numbers fx,fy,fz [N]")

    @staticmethod
    def validate_time(value, key):
        if not (0.0 <= value < math.inf):
            raise ConfigError(f"bad value {value!r} for {key}; expected a time >= 0 s")

    @staticmethod
    def validate_duration(value, key):
        if not (0.0 < value < math.inf):
            raise ConfigError(f"bad value {value!r} for {key}; expected a duration > 0 s")

    @property
    def enabled(self) -> bool:
        return any(f != 0.0 for f in self.force)

    @property
    def impulse_n_s(self) -> float:
        """|force| x duration [N s]."""
        return float(np.linalg.norm(self.force)) * self.duration


class Pusher:
    """Applies a :class:`PushConfig` to body ``body`` of ``model``; call :meth:`apply` before
    each ``mj_step``. ``force`` is what was applied at the last call (zeros outside the push)."""

    def __init__(self, config: PushConfig, model: mujoco.MjModel, body: str):
        self.config = config
        self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if self.body_id < 0:
            names = [model.body(i).name for i in range(1, model.nbody)]
            raise UnknownChoiceError("body to push", body, names)
        self._on = np.array(config.force, dtype=float)
        self.force = np.zeros(3)

    def apply(self, data: mujoco.MjData) -> None:
        c = self.config
        active = c.time <= data.time < c.time + c.duration
        self.force[:] = self._on if active else 0.0
        data.xfrc_applied[self.body_id, :3] = self.force
