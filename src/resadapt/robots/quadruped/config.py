"""The quadruped's configuration: plant, command, controller gains, sensing and learner.

Every leaf is a ``--set`` key, e.g. ``payload.mass=10``, ``payload.schedule=0.9:5,5.4:10``,
``command.vx=0.3``, ``torque_limit=inf``, ``estimator=kalman``, ``learn=linear``,
``faults.dropout_rate=0.01``, ``delay.sensor=0.002``, ``learner.label_clip=5``,
``profile=true`` (or ``profile=phases``), ``plant=menagerie``, ``plant.file=PATH``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Literal

from resadapt.errors import ConfigError
from resadapt.learning.settings import LearnerConfig
from resadapt.robots import validators as rules
from resadapt.sim.faults import FaultConfig
from resadapt.sim.latency import DelayConfig
from resadapt.sim.push import PushConfig

from .baselines.settings import IdentificationConfig, IntegralConfig, L1Config, RffConfig
from .constants import TORQUE_LIMIT_NM

# Ridge in the learner's covariate units (``covariate_scale``): with k = 100 samples, a
# direction of u is trusted once its standard deviation over the window exceeds about one unit
# (scatter k sigma^2 = ridge); see docs/quadruped.md.
DEFAULT_RIDGE = 100.0

# The Kalman filter's noise levels (docs/quadruped.md, Sensing): placeholders set below after
# measurement
ESTIMATOR_ACCEL_NOISE = 0.5  # [m/s^2]
ESTIMATOR_WINDOW = 1  # [steps]
ESTIMATOR_ODOMETRY_NOISE = 0.1  # [m/s]
# Measured on the plant (MuJoCo's soft contact at its default solref 0.02 s, dampratio 1):
# standing with 0-16 kg, a foot sphere's penetration is 3.05e-5 m per N of normal force
# (1.4 mm at the unloaded trot's 47 N per foot, 3.7 mm at 12 kg's ~120 N). A real robot's
# feet (rubber) need the same calibration.
ESTIMATOR_FOOT_COMPLIANCE = 3.05e-5  # [m/N]

# More physics steps per control step than this is a typo, not a setting (each one is a
# MuJoCo step; the default is 2).
MAX_SUBSTEPS = 100



@dataclass(frozen=True)
class PayloadConfig:
    """A box fixed on the trunk whose mass can change during the run.

    mass(t) = ``mass`` + ``rate`` t, or, when ``schedule`` is given, the piecewise-constant
    (mass [kg], duration [s]) list (the last mass holds after the schedule ends).
    """

    SCALAR_FIELD = "mass"

    mass: float = field(default=0.0, metadata={"help": "payload mass at t=0 [kg]"})
    rate: float = field(default=0.0, metadata={"help": "payload mass growth [kg/s]"})
    schedule: tuple[tuple[float, float], ...] = field(
        default=(), metadata={"help": "piecewise mass:duration list [kg:s], e.g. 0.9:5,5.4:10"}
    )
    offset: tuple[float, ...] = field(
        default=(0.0, 0.0, 0.09),
        metadata={"help": "payload CoM in the trunk frame [m] (x,y,z)"},
    )

    @staticmethod
    def validate_offset(value, key):
        if len(value) != 3:
            raise ConfigError(f"bad value for {key}: needs 3 numbers x,y,z, got {len(value)}")

    @staticmethod
    def validate_mass(value, key):
        if value < 0 or not math.isfinite(value):
            raise ConfigError(f"bad value {value!r} for {key}; expected a finite mass >= 0")

    @staticmethod
    def validate_schedule(value, key):
        for mass, duration in value:
            if mass < 0 or duration <= 0:
                raise ConfigError(
                    f"bad value for {key}: each mass:duration needs mass >= 0 and duration > 0"
                )


@dataclass(frozen=True)
class PlantConfig:
    """Where the simulated robot (the plant) comes from; the controller keeps its own nominal
    model whatever the plant is (nominal != plant is the paper's setting).

    ``builtin``: the A1 written from Unitree's URDF (robots/quadruped/model.py);
    ``menagerie``: MuJoCo Menagerie's A1 (shipped, robots/menagerie/unitree_a1/a1.xml);
    ``file``: any 12-joint quadruped MJCF whose names the A1 table reads (robots/quadruped/
    plant.py). ``plant=menagerie`` sets the name; ``plant.file=PATH`` a file.
    """

    SCALAR_FIELD = "name"

    name: Literal["builtin", "menagerie"] = field(
        default="builtin",
        metadata={"help": "plant model: builtin (A1 from the URDF) or menagerie (MuJoCo "
                          "Menagerie's A1)"},
    )
    file: str = field(
        default="", metadata={"help": "plant from this 12-joint quadruped MJCF file instead"}
    )

    @staticmethod
    def validate_file(value, key):
        if value and not os.path.isfile(value):
            raise ConfigError(f"bad value {value!r} for {key}: no such file")

    def check(self, prefix: str = "") -> None:
        if self.file and self.name != "builtin":
            raise ConfigError(f"{prefix}file and {prefix[:-1] or 'plant'}={self.name} both "
                              "name a plant; give one")


@dataclass(frozen=True)
class CommandConfig:
    """Commanded base velocity in the heading frame."""

    vx: float = field(default=0.5, metadata={"help": "forward speed [m/s]"})
    vy: float = field(default=0.0, metadata={"help": "lateral speed [m/s]"})
    wz: float = field(default=0.0, metadata={"help": "yaw rate [rad/s]"})


@dataclass(frozen=True)
class StanceGains:
    """PD on (x, y, z, roll, pitch, yaw) giving pdd_des, and the QP weights (motion_imitation)."""

    kp: tuple[float, ...] = field(
        default=(0.0, 0.0, 100.0, 100.0, 100.0, 0.0),
        metadata={"help": "PD stiffness on x,y,z,roll,pitch,yaw [1/s^2]"},
    )
    kd: tuple[float, ...] = field(
        default=(60.0, 30.0, 10.0, 10.0, 10.0, 30.0),
        metadata={"help": "PD damping on vx,vy,vz,wx,wy,wz [1/s]"},
    )
    max_accel: tuple[float, ...] = field(
        default=(10.0, 10.0, 10.0, 20.0, 20.0, 20.0),
        metadata={"help": "clip of pdd_des [m/s^2, rad/s^2]"},
    )
    q_weight: tuple[float, ...] = field(
        default=(1.0, 1.0, 1.0, 10.0, 10.0, 1.0),
        metadata={"help": "QP weight Q on the 6 accelerations"},
    )
    r_weight: float = field(default=1e-4, metadata={"help": "QP weight R on forces"})
    mu: float = field(default=0.45, metadata={"help": "friction coefficient in the QP"})
    fz_min_ratio: float = field(
        default=0.1, metadata={"help": "min stance normal force per foot [nominal m g]"}
    )
    fz_max_ratio: float = field(
        default=10.0, metadata={"help": "max stance normal force per foot [nominal m g]"}
    )
    torque_in_qp: bool = field(
        default=True,
        metadata={"help": "joint-torque limit as stance QP constraints |J' f| <= torque_limit"},
    )

    @staticmethod
    def _six(value, key):
        if len(value) != 6:
            raise ConfigError(f"bad value for {key}: needs 6 numbers, got {len(value)}")
        if not all(0.0 <= v < math.inf for v in value):
            raise ConfigError(f"bad value {value!r} for {key}: needs 6 finite numbers >= 0")

    validate_kp = validate_kd = validate_max_accel = validate_q_weight = _six
    validate_r_weight = validate_mu = validate_fz_max_ratio = staticmethod(rules.positive)
    validate_fz_min_ratio = staticmethod(rules.non_negative)

    def check(self, prefix: str = "") -> None:
        if self.fz_min_ratio > self.fz_max_ratio:
            raise ConfigError(
                f"bad value {self.fz_min_ratio!r} for {prefix}fz_min_ratio; expected at most "
                f"{prefix}fz_max_ratio ({self.fz_max_ratio!r})")


@dataclass(frozen=True)
class GaitConfig:
    """Trot timing and swing-leg settings."""

    period: float = field(default=0.5, metadata={"help": "gait cycle [s]"})
    duty: float = field(default=0.6, metadata={"help": "stance fraction of the cycle"})
    swing_height: float = field(default=0.1, metadata={"help": "swing apex above lift-off [m]"})
    raibert_gain: float = field(default=0.03, metadata={"help": "foot placement gain [s]"})
    swing_kp: float = field(default=100.0, metadata={"help": "swing joint stiffness [N m/rad]"})
    swing_kd: float = field(default=2.0, metadata={"help": "swing joint damping [N m s/rad]"})

    validate_period = staticmethod(rules.positive)
    validate_swing_height = validate_raibert_gain = staticmethod(rules.non_negative)
    validate_swing_kp = validate_swing_kd = staticmethod(rules.non_negative)

    @staticmethod
    def validate_duty(value, key):
        if not (0.0 < value < 1.0):
            raise ConfigError(f"bad value {value!r} for {key}; expected a fraction in (0, 1)")


@dataclass(frozen=True)
class QuadrupedConfig:
    """Everything a quadruped run needs. Defaults: empty payload, 0.5 m/s trot, 0.24 m."""

    payload: PayloadConfig = field(default_factory=PayloadConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    command: CommandConfig = field(default_factory=CommandConfig)
    height: float = field(default=0.24, metadata={"help": "commanded trunk height [m]"})
    friction: float = field(default=0.8, metadata={"help": "foot-ground friction (plant)"})
    torque_limit: float = field(
        default=TORQUE_LIMIT_NM,
        metadata={"help": "motor torque limit [N m]; inf = none; a file plant's motors keep "
                          "the file's own limits where these are lower"},
    )
    estimator: Literal["ground_truth", "kalman"] = field(
        default="ground_truth",
        metadata={"help": "ground_truth: simulator state; kalman: IMU + leg odometry KF"},
    )
    learn: Literal["full", "linear"] = field(
        default="full", metadata={"help": "residual rows learned: all 6, or linear 3 only"}
    )
    sensor_noise: float = field(
        default=1.0, metadata={"help": "sensor noise scale (kalman estimator); 0 = none"}
    )
    estimator_window: int = field(
        default=ESTIMATOR_WINDOW,
        metadata={"help": "moving-average window of the KF velocity [steps]"}
    )
    estimator_accel_noise: float = field(
        default=ESTIMATOR_ACCEL_NOISE,
        metadata={"help": "KF process noise: std of the IMU's acceleration error [m/s^2]"},
    )
    estimator_odometry_noise: float = field(
        default=ESTIMATOR_ODOMETRY_NOISE,
        metadata={"help": "KF measurement noise: std of one step's leg odometry [m/s]"},
    )
    estimator_foot_compliance: float = field(
        default=ESTIMATOR_FOOT_COMPLIANCE,
        metadata={"help": "KF height: how far a stance foot sinks per N of normal force [m/N]"},
    )
    label_source: Literal["auto", "difference", "imu"] = field(
        default="auto",
        metadata={"help": "residual label: difference of the estimated twist, or the IMU's "
                          "acceleration (needs estimator=kalman); auto: imu with kalman"},
    )

    min_gain_ratio: float = field(
        default=0.0,
        metadata={"help": "gain check: fall back to nominal gain + residual offset when the "
                          "corrected gain's min eigenvalue / nominal's is <= this; -inf = off"},
    )
    covariate_scale: tuple[float, ...] = field(
        default=(30.0, 30.0, 30.0, 1.5, 1.5, 4.0),
        metadata={"help": "units of the learner's covariate u = G f: fx,fy,fz [N], mx,my,mz "
                          "[N m]; the ridge acts as ridge * unit^2 per column"},
    )
    # The roll row in a window of its own, by default (docs/results/roll.md): at 12 kg the
    # payload's gravity moment about the raised CoM (8.55 N m/rad) exceeds the QP's roll
    # stiffness through the nominal gain (I_nom kp = 6.8 N m/rad), and in the shared window the
    # ridge, in the 1.5 N m roll-moment unit, keeps the learned roll gain at the nominal one,
    # so a lagging offset carries the moment (rms roll 0.054 rad). A 0.2 N m unit in the roll
    # row alone lets it learn the plant's roll gain (1 / I_xx, a third of the nominal one)
    # without loosening the other rows' weights on the roll moment; a 500-sample window (1 s,
    # two gait cycles) keeps a push or a stale reading from dominating the roll row (with 100
    # samples the unloaded A1 fell after a 200 N push). Measured on every A1 outcome of
    # issue 11: 12 kg rms roll 0.0023 rad, all other outcomes kept. roll_unit=0: one window.
    roll_unit: float = field(
        default=0.2,
        metadata={"help": "learn the roll row in a window of its own, with the roll moment in "
                          "this unit [N m] (other columns: covariate_scale); 0 = the roll row "
                          "shares the window (docs/results/roll.md: the shared window's ridge "
                          "keeps the roll gain nominal, the 12 kg A1 sways)"},
    )
    roll_min_gain: float = field(
        default=0.0,
        metadata={"help": "with roll_unit: the roll row alone falls back to its nominal gain "
                          "(+ offset) when its learned roll gain is below this x nominal; "
                          "0 = off"},
    )
    roll_window: int = field(
        default=500,
        metadata={"help": "with roll_unit: samples in the roll row's window (500 = 1 s, two "
                          "gait cycles: a push or a stale reading does not take over the roll "
                          "row); 0 = learner.window"},
    )
    roll_gate: float = field(
        default=0.0,
        metadata={"help": "with roll_unit: the roll row's innovation test [robust sigmas]; "
                          "0 = learner.gate"},
    )
    substeps: int = field(default=2, metadata={"help": "physics steps per 2 ms control step"})
    gains: StanceGains = field(default_factory=StanceGains)
    gait: GaitConfig = field(default_factory=GaitConfig)
    learner: LearnerConfig = field(default_factory=lambda: LearnerConfig(ridge=DEFAULT_RIDGE))
    faults: FaultConfig = field(default_factory=FaultConfig)
    # Latency; the residual pairs a delayed label with the last input (match_input false):
    # measured over 8 sensor x actuation delays at 12 kg, that walks 7 cells, the pairing
    # with the input that drove the trunk over the label's interval 4 (docs/results/latency.md)
    delay: DelayConfig = field(default_factory=lambda: DelayConfig(match_input=False))
    push: PushConfig = field(default_factory=PushConfig)
    # the adaptive-control baselines' settings (``--controller l1`` etc.; docs/baselines.md)
    l1: L1Config = field(default_factory=L1Config)
    identification: IdentificationConfig = field(default_factory=IdentificationConfig)
    integral: IntegralConfig = field(default_factory=IntegralConfig)
    rff: RffConfig = field(default_factory=RffConfig)
    profile: Literal["false", "true", "phases"] = field(
        default="false",
        metadata={"help": "time the control step's phases (summary timing.breakdown_us): "
                          "true = the whole-step call's own clock stamps (the step that runs), "
                          "phases = the parts one timed call each (the phase-by-phase path)"},
    )

    @staticmethod
    def validate_covariate_scale(value, key):
        if len(value) != 6 or not all(v > 0 and math.isfinite(v) for v in value):
            raise ConfigError(f"bad value for {key}: needs 6 finite numbers > 0")

    validate_min_gain_ratio = staticmethod(rules.min_gain_ratio)

    @staticmethod
    def validate_substeps(value, key):
        if not (1 <= value <= MAX_SUBSTEPS):
            raise ConfigError(
                f"bad value {value!r} for {key}; expected an integer in [1, {MAX_SUBSTEPS}]")

    validate_friction = validate_height = staticmethod(rules.positive)
    validate_roll_unit = validate_roll_min_gain = staticmethod(rules.non_negative)
    validate_roll_gate = staticmethod(rules.non_negative)

    @staticmethod
    def validate_roll_window(value, key):
        if value < 0:
            raise ConfigError(f"bad value {value!r} for {key}; expected an integer >= 0")
    validate_sensor_noise = staticmethod(rules.non_negative)

    validate_torque_limit = staticmethod(rules.torque_limit)
    validate_estimator_window = staticmethod(rules.at_least_one)
    validate_estimator_accel_noise = validate_estimator_odometry_noise = staticmethod(
        rules.positive)
    validate_estimator_foot_compliance = staticmethod(rules.non_negative)

    def check(self, prefix: str = "") -> None:
        if self.label_source == "imu" and self.estimator != "kalman":
            raise ConfigError(
                f"bad value 'imu' for {prefix}label_source: the IMU's labels need "
                f"{prefix}estimator=kalman (ground_truth reads no sensors)")


def default_config() -> QuadrupedConfig:
    return QuadrupedConfig()
