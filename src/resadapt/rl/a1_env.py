"""``resadapt/A1QPForce-v0``: the A1 trotting under the QP force controller, a policy's
torque added to its motor commands.

One environment step is one control period (2 ms) of the library's own robot
(:class:`~resadapt.robots.quadruped.robot.QuadrupedRobot`) with controller ``nominal``
(``residual=False``) or ``residual`` (the online residual on)::

    step a: the controller's torques at x_k (estimator, gait, QP force distribution, legs),
            tau = clip(tau_cmd + s a, +-limit) -> the motors over the period -> x_{k+1}

With action 0 the torques are the controller's own bit for bit. The observation is the
plant's state without the horizontal position (trunk height, orientation quaternion, the 12
joint angles; all velocities: 35 numbers). Reward per step, with the scenario's command::

    r = alive_bonus - w_v (vx - vx_cmd)^2 - w_h (height - height_cmd)^2 - w_u |tau|^2

(no alive bonus on a fall). The episode terminates on the robot's own fall checks (trunk
low or tilted, trunk on the ground, divergence) and is truncated after ``max_episode_s``.
``info``: vx, height, ``fall_reason``, ``torque`` (applied, 12).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.rl.settings import A1EnvConfig
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.constants import IZ
from resadapt.robots.quadruped.robot import QuadrupedRobot, actuate
from resadapt.sim.loop import divergence

OBS_SIZE = 35


class A1QPForceEnv(gym.Env):
    """See module. ``scenario``: a quadruped scenario; ``sets``: quadruped ``--set`` keys on
    top; ``residual``: the online residual on; ``settings`` (or keywords): A1EnvConfig."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: str = "payload-7kg", sets: dict[str, Any] | None = None,
                 residual: bool = False, settings: A1EnvConfig | dict[str, Any] | None = None,
                 **kw):
        if isinstance(settings, A1EnvConfig):
            if kw:
                raise ConfigError("give the environment's settings as one config or as keys")
            self.settings = settings
        else:
            self.settings = apply_overrides(A1EnvConfig(), {**(settings or {}), **kw})
        self.scenario = scenario
        sc = SPEC.scenario(scenario)
        self.config = apply_overrides(SPEC.default_config(), {**sc.overrides, **(sets or {})})
        self.controller_name = "residual" if residual else "nominal"
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(OBS_SIZE,),
                                                dtype=np.float64)
        self.robot: QuadrupedRobot | None = None
        self._tau = np.zeros(12)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        robot_seed = int(self.np_random.integers(2**31)) if seed is not None else 0
        self.robot = QuadrupedRobot(self.config, self.controller_name, robot_seed)
        return self._observe(), {}

    def _observe(self) -> np.ndarray:
        d = self.robot.data
        obs = np.concatenate([d.qpos[2:], d.qvel])
        return np.nan_to_num(obs, nan=0.0, posinf=1e3, neginf=-1e3)

    def step(self, action):
        r, s = self.robot, self.settings
        if r is None:
            raise RuntimeError("call reset() before step()")
        r.control()  # the controller's torques at x_k, clipped and applied
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        if a.any():
            np.add(r.tau_cmd, s.action_scale * a, out=self._tau)
            actuate(self._tau, r.torque_limits, r.tau_cmd, r.tau, r.data.ctrl)
        applied = r.tau.copy()
        r.advance()
        fall = r.fall_reason() or divergence(r.data)
        d, cmd = r.data, self.config.command
        vx, height = float(d.qvel[0]), float(d.qpos[IZ])
        penalty = (s.speed_weight * (vx - cmd.vx) ** 2
                   + s.height_weight * (height - self.config.height) ** 2
                   + s.torque_weight * float(applied @ applied))
        if not math.isfinite(penalty):
            penalty = 1e6
        reward = (0.0 if fall is not None else s.alive_bonus) - penalty
        truncated = fall is None and d.time >= s.max_episode_s - 1e-9
        info = {"vx": vx, "height": height, "fall_reason": fall, "torque": applied}
        return self._observe(), float(reward), fall is not None, bool(truncated), info
