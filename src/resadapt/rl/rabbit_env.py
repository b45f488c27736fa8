"""``resadapt/RabbitCLFQP-v0``: RABBIT with the CLF-QP inside, a policy's torque added to it.

One environment step is one control period (1 ms; ``action_repeat`` > 1: that many, the action
held, their rewards summed) of the library's own plant and controller
(:class:`~resadapt.robots.biped.robot.BipedRobot`, :class:`~resadapt.robots.biped.policy.
PolicyController`), so a "sample" is a plant transition, as in the paper's 20,000::

    reset:  place the robot at the gait's fixed point; the controller's step at x_0
            (touchdown check, CLF-QP: u_QP(x_0), V_0)
    step a: u = clip(u_QP(x_k) + s a, +-limit) over the period -> x_{k+1}; the controller's
            step at x_{k+1} (u_QP(x_{k+1}), V_{k+1}); reward; observation of x_{k+1}

which is the run loop of ``resadapt run`` re-phased: with action 0 throughout, the torques
are those of the nominal controller bit for bit.

Reward (weights in :class:`~resadapt.rl.settings.RabbitEnvConfig`)::

    r = alive_bonus - min(penalty_clip, w_u |u|^2 + w_v max(0, Vdot + c V))   per period
                                                              (no alive_bonus on a fall)

``u`` the applied torque, ``Vdot = (V_{k+1} - V_k) / dt`` from consecutive steps, ``c`` the
RES-CLF's rate; the CLF term is left out (masked) on a period with a touchdown, whose V
before and after belong to different output definitions (stance swap). ``info``: V, Vdot,
the masked flag ``impact`` (of the last period; of any, for a repeated action),
``fall_reason`` (None, or why), the applied ``torque`` (motor order) and ``walking_steps``.

The episode terminates on a fall: the plant's own checks (hip below 0.5 m, torso pitch, a
body other than the feet on the ground, divergence) or the environment's (hip below
``min_hip_height_m``, moving backwards faster than ``max_backward_mps``); it is truncated
after ``max_walking_steps`` touchdowns or ``max_episode_s``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.rl.settings import RabbitEnvConfig
from resadapt.robots.biped import SPEC
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.gait import load_gait
from resadapt.robots.biped.policy import OBS_CENTER, OBS_SCALE, OBS_SIZE, PolicyController, observe
from resadapt.robots.biped.robot import BipedRobot
from resadapt.sim.loop import divergence


def biped_config(scenario: str | None = "mass2x", sets: dict[str, Any] | None = None):
    """The biped's resolved config for ``scenario`` with ``sets`` (``--set`` keys) on top."""
    sc = SPEC.scenario(scenario)
    return apply_overrides(SPEC.default_config(), {**sc.overrides, **(sets or {})})


def env_config(settings: RabbitEnvConfig | dict[str, Any] | None = None, **kw
               ) -> RabbitEnvConfig:
    """A :class:`RabbitEnvConfig` from an instance, a dict of its keys, or keywords."""
    if isinstance(settings, RabbitEnvConfig):
        if kw:
            raise ConfigError("give the environment's settings as one config or as keys")
        return settings
    return apply_overrides(RabbitEnvConfig(), {**(settings or {}), **kw})


class RabbitCLFQPEnv(gym.Env):
    """See module. ``scenario``: the plant (a biped scenario); ``sets``: biped ``--set`` keys
    on top of it; ``settings`` (or keywords): :class:`RabbitEnvConfig`."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: str = "mass2x", sets: dict[str, Any] | None = None,
                 settings: RabbitEnvConfig | dict[str, Any] | None = None, **kw):
        self.settings = env_config(settings, **kw)
        self.scenario = scenario
        self.biped = biped_config(scenario, sets)
        self.gait = load_gait(self.biped.gait)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(OBS_SIZE,),
                                                dtype=np.float64)
        self.dt = C.CONTROL_PERIOD_S
        self.robot: BipedRobot | None = None

    # -- episode -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        controller = PolicyController(self.biped, self.gait, None,
                                      action_scale=self.settings.action_scale)
        self.robot = robot = BipedRobot(self.biped, "rl", 0, self.gait, built=controller)
        self.controller = controller
        robot.control()  # u_QP(x_0), V_0
        self._v = controller.qp.V
        self._rate = controller.qp.clf.rate
        self._periods = 0
        self._step_start = 0  # the period of the last touchdown (or the start)
        return self._observe(), {"V": self._v, "walking_steps": 0}

    def _observe(self) -> np.ndarray:
        r = self.robot
        # a diverged state's observation ends its episode; keep it finite for the learner
        obs = observe(r.data.qpos, r.data.qvel, self.controller.stance)
        if self.settings.normalize_obs:
            obs = (obs - OBS_CENTER) / OBS_SCALE
        return np.nan_to_num(obs, nan=0.0, posinf=1e3, neginf=-1e3)

    def _fall(self) -> str | None:
        r = self.robot
        reason = r.fall_reason() or divergence(r.data)
        if reason is not None:
            return reason
        s = self.settings
        z, vx = float(r.data.qpos[C.IZ]), float(r.data.qvel[C.IX])
        if z < s.min_hip_height_m:
            return f"hip height {z:.2f} m below {s.min_hip_height_m} m"
        if vx < -s.max_backward_mps:
            return f"hip moving backwards at {-vx:.2f} m/s (> {s.max_backward_mps} m/s)"
        if (self._periods - self._step_start) * self.dt > s.max_step_s + 1e-9:
            return f"no touchdown for {s.max_step_s:g} s"
        return None

    def step(self, action):
        if self.robot is None:
            raise RuntimeError("call reset() before step()")
        r, c, s = self.robot, self.controller, self.settings
        reward = 0.0
        any_impact = False
        fall = None
        for _ in range(s.action_repeat):
            torque = c.apply_action(action)
            r.data.ctrl[:] = torque
            u2 = float(torque @ torque)
            applied = torque.copy()
            r.advance()
            self._periods += 1
            fall = self._fall()
            impacts = r.n_impacts
            v_before = self._v
            if fall is None:
                r.control()  # the controller's step at x_{k+1}: touchdown, u_QP, V
            impact = r.n_impacts != impacts
            if impact:
                self._step_start = self._periods
            any_impact |= impact
            v_after = c.qp.V if fall is None else v_before
            vdot = (v_after - v_before) / self.dt
            self._v = v_after
            penalty = s.torque_weight * u2
            if not impact and fall is None:
                penalty += s.clf_weight * max(0.0, vdot + self._rate * v_after)
            if not math.isfinite(penalty):
                penalty = math.inf
            reward += (0.0 if fall is not None else s.alive_bonus) - min(s.penalty_clip, penalty)
            if fall is not None:
                break
        truncated = fall is None and (r.n_impacts >= s.max_walking_steps
                                      or self._periods * self.dt >= s.max_episode_s - 1e-9)
        info = {"V": v_after, "Vdot": vdot, "impact": any_impact, "fall_reason": fall,
                "torque": applied, "walking_steps": r.n_impacts}
        return self._observe(), float(reward), fall is not None, bool(truncated), info
