"""RABBIT's config (frozen dataclasses, dotted ``--set`` keys) and named scenarios.

Every leaf is a ``--set`` key, e.g. ``mass_scale=2``, ``clf.eps=0.02``, ``learner.window=10``,
``faults.dropout_rate=0.01``, ``faults.sensor_nan_rate=0.01``, ``sensor_noise=1``,
``delay.sensor=0.002``, ``profile=true`` (or ``profile=phases``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from resadapt.errors import ConfigError
from resadapt.learning.settings import LearnerConfig
from resadapt.robots import validators as rules
from resadapt.robots.biped.l1 import BipedL1Config
from resadapt.robots.spec import Scenario, scenario_table
from resadapt.sim.faults import FaultConfig
from resadapt.sim.latency import DelayConfig
from resadapt.sim.push import PushConfig


@dataclass(frozen=True)
class MassScaleConfig:
    """Plant mass and inertia multipliers; a body's factor is all x leg group x body."""

    SCALAR_FIELD = "all"
    all: float = field(default=1.0, metadata={"help": "every link's mass and inertia x this"})
    torso: float = field(default=1.0, metadata={"help": "torso mass and inertia x this"})
    right_leg: float = field(default=1.0, metadata={"help": "right femur and tibia x this"})
    left_leg: float = field(default=1.0, metadata={"help": "left femur and tibia x this"})
    right_femur: float = field(default=1.0, metadata={"help": "right femur x this"})
    right_tibia: float = field(default=1.0, metadata={"help": "right tibia x this"})
    left_femur: float = field(default=1.0, metadata={"help": "left femur x this"})
    left_tibia: float = field(default=1.0, metadata={"help": "left tibia x this"})

    validate_all = validate_torso = validate_right_leg = validate_left_leg = staticmethod(
        rules.positive)
    validate_right_femur = validate_right_tibia = staticmethod(rules.positive)
    validate_left_femur = validate_left_tibia = staticmethod(rules.positive)

    def body_scale(self) -> tuple[float, float, float, float, float]:
        """Factors for (torso, right_femur, right_tibia, left_femur, left_tibia)."""
        a = self.all
        return (
            a * self.torso,
            a * self.right_leg * self.right_femur,
            a * self.right_leg * self.right_tibia,
            a * self.left_leg * self.left_femur,
            a * self.left_leg * self.left_tibia,
        )


@dataclass(frozen=True)
class ClfConfig:
    """RES-CLF and QP settings (``clf.*`` keys)."""

    eps: float = field(default=0.02, metadata={"help": "RES-CLF epsilon [s]; smaller = faster"})
    rate_scale: float = field(
        default=1.0, metadata={"help": "decay rate c x this (c = lmin(Q)/lmax(P)/eps)"}
    )
    slack_weight: float = field(default=1e7, metadata={"help": "QP weight p on slack^2"})
    torque_weight: float = field(default=1.0, metadata={"help": "QP weight on u'u [1/(N m)^2]"})
    accel_weight: float = field(
        default=1.0, metadata={"help": "QP weight on |a u + b|^2 (output acceleration)"}
    )
    smooth_weight: float = field(
        default=5.0, metadata={"help": "QP weight on |u - u_prev|^2 [1/(N m)^2]"}
    )
    accel_target: Literal["zero", "lqr"] = field(
        default="zero",
        metadata={"help": "the accel term's target: 0 (min-norm) or the LQR feedback -K eta"},
    )
    solver: Literal["daqp", "quadprog"] = field(default="daqp", metadata={"help": "QP solver"})

    validate_eps = validate_rate_scale = validate_slack_weight = staticmethod(rules.positive)
    validate_torque_weight = validate_accel_weight = validate_smooth_weight = staticmethod(
        rules.non_negative)


@dataclass(frozen=True)
class SpeedConfig:
    """Event-based overspeed limiter (``speed.*`` keys, :mod:`resadapt.robots.biped.speed`)."""

    gain: float = field(
        default=0.3,
        metadata={"help": "swing-hip end offset per m/s above max_mps [rad s/m]; 0 = off"},
    )
    max_mps: float = field(
        default=0.75, metadata={"help": "step speed above which steps lengthen [m/s] (gait design)"}
    )
    max_offset_rad: float = field(
        default=0.1, metadata={"help": "bound on the swing-hip end offset [rad]"}
    )

    validate_max_mps = validate_max_offset_rad = staticmethod(rules.positive)
    validate_gain = staticmethod(rules.non_negative)


@dataclass(frozen=True)
class RlConfig:
    """The ``rl`` controller's policy (``rl.*`` keys; docs/rl.md)."""

    policy: str = field(
        default="",
        metadata={"help": "policy.zip from `resadapt train rl`; empty: the shipped mass2x one"},
    )


def _biped_learner() -> LearnerConfig:
    """The paper's k = 100 with a ridge the biped's torques support (see docs/biped.md)."""
    return LearnerConfig(ridge=BIPED_RIDGE)


# Ridge on the residual weight [(N m)^2]. Covariates are torques: over a k = 100 window the
# centred torque scatter has median eigenvalues ~20, 70, 700, 2e4 (N m)^2 on mass2x, over
# k = 10 the smallest three are ~0. 10 (N m)^2 leaves directions the window excites by more
# than ~0.3 N m rms (k = 100) alone and keeps the unexcited ones near zero.
BIPED_RIDGE = 10.0


@dataclass(frozen=True)
class BipedConfig:
    mass_scale: MassScaleConfig = field(default_factory=MassScaleConfig)
    input_scale: float = field(
        default=1.0, metadata={"help": "plant delivers input_scale x commanded torque"}
    )
    friction: float = field(default=1.0, metadata={"help": "foot-ground friction coefficient"})
    torque_limit: float = field(
        default=150.0, metadata={"help": "|u| bound in the QP and the plant [N m]; inf allowed"}
    )
    gait: Literal["reference"] = field(
        default="reference", metadata={"help": "virtual constraints (data/*.json)"}
    )
    impact_min_phase: float = field(
        default=0.5, metadata={"help": "swing-foot contact counts as impact only past this s"}
    )
    impact_skip_steps: int = field(
        default=30, metadata={"help": "control steps after an impact not learned from"}
    )
    impact_window: Literal["restore", "keep"] = field(
        default="restore",
        metadata={"help": "at touchdown, restore the first window of this leg's last stance "
                          "(restore) or keep the pre-impact samples (keep: paper's plain window)"},
    )
    sample_cutoff_hz: float = field(
        default=100.0,
        metadata={"help": "same low-pass on the learner's covariate u and label [Hz]; 0 = off"},
    )
    accel_window: int = field(
        default=0,
        metadata={"help": "periods the learner's measured ydd spans (its input and prediction "
                          "averaged over the same); 0 = auto: 1, or 20 with sensor_noise > 0"},
    )
    velocity_observer_hz: float = field(
        default=-1.0,
        metadata={"help": "bandwidth of the model-based observer of dy the CLF-QP feeds back "
                          "[Hz]; 0 = off (the measured dy); -1 = auto: off, or 40 with "
                          "sensor_noise > 0"},
    )
    accel_cutoff_hz: float = field(
        default=0.0,
        metadata={"help": "low-pass on ydd only [Hz], lags the label behind u; 0 = off"},
    )
    min_gain_ratio: float = field(
        default=0.1,
        metadata={"help": "gain check: nominal gain + residual offset when min Re eig of "
                          "a_bar^-1 (a_bar + a_res) is below this; -inf = off"},
    )
    clf: ClfConfig = field(default_factory=ClfConfig)
    speed: SpeedConfig = field(default_factory=SpeedConfig)
    learner: LearnerConfig = field(default_factory=_biped_learner)
    sensor_noise: float = field(
        default=0.0,
        metadata={"help": "sensor noise scale: 1 = 14-bit encoders (angles, differenced "
                          "velocities), MEMS IMU pitch and rate; 0 = exact readings"},
    )
    faults: FaultConfig = field(default_factory=FaultConfig)
    delay: DelayConfig = field(default_factory=DelayConfig)
    push: PushConfig = field(default_factory=PushConfig)
    # the l1 baseline's settings (``--controller l1``; docs/baselines.md)
    l1: BipedL1Config = field(default_factory=BipedL1Config)
    rl: RlConfig = field(default_factory=RlConfig)
    profile: Literal["false", "true", "phases"] = field(
        default="false",
        metadata={"help": "time the control step's phases (summary timing.breakdown_us): "
                          "true = the whole-step call's own clock stamps (the step that runs), "
                          "phases = the parts one timed call each (the phase-by-phase path)"},
    )

    validate_input_scale = validate_friction = staticmethod(rules.positive)
    validate_sensor_noise = staticmethod(rules.non_negative)

    @staticmethod
    def validate_accel_window(value: int, key: str) -> None:
        if not (0 <= value <= 200):
            raise ConfigError(f"bad value {value!r} for {key}; expected 0 (auto) or a number "
                              "of 1 ms periods in [1, 200]")

    @staticmethod
    def validate_velocity_observer_hz(value: float, key: str) -> None:
        if not (value == -1.0 or 0.0 <= value < 500.0):
            raise ConfigError(f"bad value {value!r} for {key}; expected -1 (auto), 0 (off) or "
                              "a bandwidth below the 500 Hz Nyquist frequency")

    validate_torque_limit = staticmethod(rules.torque_limit)
    validate_min_gain_ratio = staticmethod(rules.min_gain_ratio)
    validate_impact_skip_steps = staticmethod(rules.at_least_one)

    @staticmethod
    def validate_sample_cutoff_hz(value: float, key: str) -> None:
        if not (0.0 <= value < 500.0):
            raise ConfigError(
                f"bad value {value!r} for {key}; expected 0 (off) or a cut-off below the "
                "500 Hz Nyquist frequency of the 1 kHz loop"
            )

    validate_accel_cutoff_hz = validate_sample_cutoff_hz


def default_config() -> BipedConfig:
    return BipedConfig()


SCENARIOS = scenario_table(
    Scenario("nominal", "the plant is the nominal model"),
    Scenario("mass2x", "every link's mass and inertia x2 (paper Fig. 3)", {"mass_scale": "2"}),
    Scenario("input-half", "actuators deliver half the commanded torque",
             {"input_scale": "0.5"}),
    Scenario("torso4x", "torso mass and inertia x4 (payload on the back)",
             {"mass_scale.torso": "4"}),
    Scenario("right-leg4x", "right femur and tibia x4 (asymmetric)",
             {"mass_scale.right_leg": "4"}),
)
