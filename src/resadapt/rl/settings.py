"""Settings of the RL environments and of ``resadapt train rl`` (frozen dataclasses; dotted
``--set`` keys ``env.*`` and ``ppo.*``). The reasons for the defaults are in docs/rl.md."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from resadapt.errors import ConfigError
from resadapt.robots import validators as rules


@dataclass(frozen=True)
class RabbitEnvConfig:
    """RABBIT with the CLF-QP inside (``env.*`` keys)."""

    action_scale: float = field(
        default=20.0, metadata={"help": "torque per unit action, added to the QP's [N m]"})
    action_repeat: int = field(
        default=1, metadata={"help": "control periods each action is held (1: every 1 ms)"})
    normalize_obs: bool = field(
        default=True, metadata={"help": "observation scaled by a fixed center and spread "
                                         "(robots/biped/policy.py OBS_CENTER, OBS_SCALE)"})
    torque_weight: float = field(
        default=2e-7, metadata={"help": "reward weight w_u on |u|^2 [1/(N m)^2]"})
    clf_weight: float = field(
        default=2e-4, metadata={"help": "reward weight w_v on max(0, Vdot + c V) [s]"})
    alive_bonus: float = field(
        default=2.0, metadata={"help": "reward per control period not fallen"})
    penalty_clip: float = field(
        default=1.0, metadata={"help": "per-period penalty capped at this (below alive_bonus: "
                                       "a period survived beats a fall); inf = uncapped"})
    max_walking_steps: int = field(
        default=10, metadata={"help": "episode truncated after this many touchdowns"})
    max_episode_s: float = field(
        default=8.0, metadata={"help": "episode truncated after this long [s]"})
    max_step_s: float = field(
        default=math.inf, metadata={"help": "fall: no touchdown for this long [s] (a robot "
                                            "standing still); inf = no limit"})
    min_hip_height_m: float = field(
        default=0.4, metadata={"help": "fall: hip below this [m] (the plant's own 0.5 m too)"})
    max_backward_mps: float = field(
        default=0.5, metadata={"help": "fall: hip moving backwards faster than this [m/s]"})

    validate_action_scale = validate_max_episode_s = staticmethod(rules.positive)

    @staticmethod
    def validate_max_step_s(value: float, key: str) -> None:
        if not value > 0.0:  # inf allowed (no limit); NaN refused
            raise ConfigError(f"bad value {value!r} for {key}; expected a number > 0 or inf")

    validate_torque_weight = validate_clf_weight = staticmethod(rules.non_negative)
    validate_alive_bonus = validate_min_hip_height_m = staticmethod(rules.non_negative)
    validate_penalty_clip = validate_max_backward_mps = staticmethod(rules.positive)
    validate_max_walking_steps = validate_action_repeat = staticmethod(rules.at_least_one)


@dataclass(frozen=True)
class PpoConfig:
    """stable-baselines3 PPO (``ppo.*`` keys)."""

    learning_rate: float = field(default=3e-4, metadata={"help": "Adam step size"})
    n_steps: int = field(default=2048, metadata={"help": "samples per rollout (per update)"})
    batch_size: int = field(default=64, metadata={"help": "minibatch size"})
    n_epochs: int = field(default=10, metadata={"help": "passes over each rollout"})
    gamma: float = field(default=0.99, metadata={"help": "discount per control period"})
    gae_lambda: float = field(default=0.95, metadata={"help": "GAE lambda"})
    clip_range: float = field(default=0.2, metadata={"help": "PPO ratio clip"})
    ent_coef: float = field(default=0.0, metadata={"help": "entropy bonus weight"})
    log_std_init: float = field(
        default=-2.0, metadata={"help": "initial log std of the Gaussian action (unit action; "
                                           "with gSDE: of the noise weights)"})
    hidden: int = field(default=64, metadata={"help": "units per hidden layer (two, tanh)"})
    use_sde: bool = field(
        default=True, metadata={"help": "state-dependent exploration (gSDE): noise a function "
                                         "of the state, held for sde_sample_freq samples"})
    sde_sample_freq: int = field(
        default=-1, metadata={"help": "gSDE: samples between new noise matrices (-1: once "
                                      "per rollout)"})

    validate_learning_rate = validate_clip_range = staticmethod(rules.positive)
    validate_ent_coef = staticmethod(rules.non_negative)
    validate_n_epochs = validate_hidden = staticmethod(rules.at_least_one)

    @staticmethod
    def validate_sde_sample_freq(value: int, key: str) -> None:
        if value == 0 or value < -1:
            raise ConfigError(f"bad value {value!r} for {key}; expected -1 or an integer >= 1")

    @staticmethod
    def validate_n_steps(value: int, key: str) -> None:
        if value < 2:
            raise ConfigError(f"bad value {value!r} for {key}; expected an integer >= 2")

    validate_batch_size = validate_n_steps

    @staticmethod
    def validate_gamma(value: float, key: str) -> None:
        if not (0.0 < value <= 1.0):
            raise ConfigError(f"bad value {value!r} for {key}; expected a number in (0, 1]")

    validate_gae_lambda = validate_gamma

    @staticmethod
    def validate_log_std_init(value: float, key: str) -> None:
        if not (-10.0 <= value <= 2.0):
            raise ConfigError(f"bad value {value!r} for {key}; expected a number in [-10, 2]")


@dataclass(frozen=True)
class TrainConfig:
    """``resadapt train rl``: the environment, PPO, and the checkpoints' evaluation."""

    env: RabbitEnvConfig = field(default_factory=RabbitEnvConfig)
    ppo: PpoConfig = field(default_factory=PpoConfig)
    checkpoint_every: int = field(
        default=2048, metadata={"help": "samples between checkpoints (each evaluated)"})
    eval_duration_s: float = field(
        default=20.0, metadata={"help": "each checkpoint's deterministic run on the plant [s]"})

    validate_checkpoint_every = staticmethod(rules.at_least_one)
    validate_eval_duration_s = staticmethod(rules.positive)


@dataclass(frozen=True)
class A1EnvConfig:
    """The A1 with the QP force controller inside (``resadapt/A1QPForce-v0``)."""

    action_scale: float = field(
        default=5.0, metadata={"help": "torque per unit action added to each motor's [N m]"})
    speed_weight: float = field(
        default=1.0, metadata={"help": "reward weight on (vx - vx_cmd)^2 [s^2/m^2]"})
    height_weight: float = field(
        default=100.0, metadata={"help": "reward weight on (height - height_cmd)^2 [1/m^2]"})
    torque_weight: float = field(
        default=1e-4, metadata={"help": "reward weight on |applied torque|^2 [1/(N m)^2]"})
    alive_bonus: float = field(default=1.0, metadata={"help": "reward per step not fallen"})
    max_episode_s: float = field(
        default=5.0, metadata={"help": "episode truncated after this long [s]"})

    validate_action_scale = validate_max_episode_s = staticmethod(rules.positive)
    validate_speed_weight = validate_height_weight = staticmethod(rules.non_negative)
    validate_torque_weight = validate_alive_bonus = staticmethod(rules.non_negative)
