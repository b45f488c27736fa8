"""A quadruped as a :class:`resadapt.sim.loop.Robot`: plant, payload, sensing, trot controller.

The robot is a :class:`~.body.QuadrupedBody` (what the controller knows: nominal single rigid
body, leg geometry, rated motor torques) and a plant (the MuJoCo model it walks in): the
built-in A1 by default, a model file through the loader of ``plant.py`` otherwise.

Sensor faults (``faults.*``): the estimator reads a :class:`~resadapt.sim.faults.SensorGuard`
snapshot instead of the simulator's data; a NaN/inf or dropped reading is replaced by the last
good one (counted in ``sensor_faults``) and the learning samples that span it are skipped
(counted in ``rejected_samples``). ``profile=true`` times the control step's phases
(:meth:`QuadrupedRobot.timing_breakdown_us`).

Latency (``delay.*``, :mod:`resadapt.sim.latency`): the estimator reads the plant's arrays as
they were ``delay.sensor`` ago (the fault guard, when there is one, sits after the delay), the
motors get each torque command ``delay.actuation`` after it is issued; the residual pairs each
label with the wrench that drove the trunk over the labelled interval. The recorded ``torque``
and ``torque_cmd`` are the commands as issued.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from resadapt.errors import ConfigError
from resadapt.learning import FiniteDifferenceAccel, MeasuredAccel, make_learner
from resadapt.learning.step import ResidualStep, SymmetricGainCheck, trust_options
from resadapt.robots.spec import check_controller
from resadapt.sim.faults import SampleAccounting
from resadapt.sim.latency import build_delay_line, physics_step
from resadapt.sim.push import Pusher

from .actuation import A_CMD, A_LIMITS, A_SIZE, A_TAU, actuate  # noqa: F401 (actuate: rl/)
from .baselines import BASELINES, make_baseline
from .body import A1, QuadrupedBody
from .config import QuadrupedConfig
from .constants import IZ, QPOS_JOINTS, QPOS_TRUNK_QUAT
from .controller import TrotController
from .estimator import GroundTruthEstimator, KalmanEstimator, imu_input_lag
from .kinematics import inverse_kinematics
from .model import load_plant, set_payload_mass
from .plant import A1_NAMES, ModelFile, plant_path
from .plant import load as load_file_plant

CONTROL_PERIOD_S = 0.002
# nominal, the online residual, and the adaptive-control baselines (``baselines/``)
QUADRUPED_CONTROLLERS = ("nominal", "residual") + BASELINES
FALL_HEIGHT_M = 0.12
FALL_TILT_RAD = 0.8
METRICS_AFTER_S = 1.0
TORQUE_TOL_NM = 1e-6  # QP round-off on the torque rows


def payload_mass_at(config: QuadrupedConfig, t_s: float) -> float:
    """Payload mass [kg] at time ``t_s``: schedule if given, else mass + rate t."""
    p = config.payload
    if p.schedule:
        end = 0.0
        for mass, duration in p.schedule:
            end += duration
            if t_s < end:
                return float(mass)
        return float(p.schedule[-1][0])
    return max(0.0, p.mass + p.rate * t_s)


class QuadrupedRobot(SampleAccounting):
    """A quadruped plant with its payload, sensing and trot controller (one of
    :data:`QUADRUPED_CONTROLLERS`): the built-in A1 by default; another robot gives its
    ``body``, its ``model`` file (the plant, unless ``plant.file`` names another; read through
    the model's name table either way), its registry ``name`` and the ``controllers`` it
    offers.
    """

    control_period_s = CONTROL_PERIOD_S

    def __init__(self, config: QuadrupedConfig, controller: str, seed: int,
                 body: QuadrupedBody = A1, model: ModelFile | None = None,
                 name: str = "quadruped", controllers: tuple[str, ...] = QUADRUPED_CONTROLLERS):
        check_controller(name, controller, controllers)
        if not config.height < body.leg_reach:
            raise ConfigError(f"bad value {config.height!r} for height; expected a trunk height "
                              f"below the legs' reach, {body.leg_reach:.3f} m "
                              "(thigh + calf + foot radius)")
        self.config = config
        self.body = body
        self.controller_name = controller
        self.rng = np.random.default_rng(seed)
        self.substeps = int(config.substeps)
        self._load_plant(config, model, name)
        m = self.model
        self.pusher = None  # an external shove on the trunk (``push.*``), unknown to the model
        if config.push.enabled:
            self.pusher = Pusher(config.push, self.model, "trunk")
        self.payload_mass = payload_mass_at(config, 0.0)
        set_payload_mass(m, self.payload_id, self.payload_mass)
        self._init_pose()

        residual, accel = None, None
        # the residual's labels: the IMU's acceleration or the estimate's difference (the
        # adaptive-control baselines difference the estimate)
        imu_label = controller == "residual" and imu_labels(config)
        if controller == "residual":
            residual = _residual_step(config)
            accel = (MeasuredAccel(6) if imu_label
                     else FiniteDifferenceAccel(6, CONTROL_PERIOD_S))
        self.residual = residual
        self.controller = TrotController(config, CONTROL_PERIOD_S, body, self.torque_limits,
                                         residual, accel, accel_measured=imu_label)
        self.baseline = None
        if controller in BASELINES:
            self.baseline = make_baseline(controller, config, CONTROL_PERIOD_S,
                                          self.controller.pd_settings, m, self.data,
                                          self.trunk_id, self.body)
            self.controller.use_baseline(
                self.baseline,
                FiniteDifferenceAccel(6, CONTROL_PERIOD_S) if self.baseline.needs_accel else None)
        # Sensors: the simulator's data itself, or its delayed reading, or a fault-injecting
        # guard's held snapshot of either.
        fields = ("qpos", "qvel", "sensordata")
        self.latency = build_delay_line(config.delay, self.data, fields, m.nu,
                                        float(m.opt.timestep))
        self.sensors = None
        sensed = self.data if self.latency is None else self.latency.reading
        if config.faults.enabled:
            from resadapt.sim.faults import SensorGuard

            self.sensors = SensorGuard(sensed, fields, config.faults, seed)
            sensed = self.sensors.snapshot
        if config.estimator == "kalman":
            dt = CONTROL_PERIOD_S
            self.estimator = KalmanEstimator(
                m, sensed, body, dt, self.rng, config.sensor_noise, config.estimator_window,
                accel_variance=(config.estimator_accel_noise * dt) ** 2,
                odometry_variance=config.estimator_odometry_noise ** 2,
                foot_compliance=config.estimator_foot_compliance,
                sensor_lag=1.0 / self.substeps)
        else:
            self.estimator = GroundTruthEstimator(m, sensed, body)
        state = self.estimator.update(self.controller.gait.in_stance)
        self.controller.reset_swing_starts(state)
        self._act = np.zeros(A_SIZE)  # A_*: the motors' limits, the command, the torque applied
        self._act[A_LIMITS:A_LIMITS + 12] = self.torque_limits
        self.torque_limits = self._act[A_LIMITS:A_LIMITS + 12]
        self.tau_cmd = self._act[A_CMD:A_CMD + 12]
        self.tau = self._act[A_TAU:A_TAU + 12]
        self._contact, self._forces = self.controller.gait.in_stance, self.controller.qp.forces
        # the motors' inputs (a view: MjData never moves them), or the command sent to them
        self._ctrl = self.data.ctrl if self.latency is None else np.zeros(m.nu)
        self.controller.drive(self._act, self._ctrl)  # the motor limits in the legs' call
        # the exact state is read in the step's first compiled call (while this estimator is
        # the robot's: one swapped in later is updated as usual)
        self._read_by_controller = None
        if isinstance(self.estimator, GroundTruthEstimator):
            self.controller.read_exact_state(*self.estimator.kernel_inputs)
            self._read_by_controller = self.estimator
        self._rec = self._empty_record()
        self._state = state
        self.profiler = None
        if config.profile != "false":
            self.enable_profiling(by_phase=config.profile == "phases")

    # -- setup ---------------------------------------------------------------------------
    def _load_plant(self, config: QuadrupedConfig, model: ModelFile | None, name: str) -> None:
        """The built-in A1, or a model file (``plant.*``, else the robot's own ``model``)
        through the robot's name table: sets the model, data, trunk / payload ids, the trunk's
        geoms and the motors' limits (per joint, in the controller's joint order)."""
        timestep = CONTROL_PERIOD_S / self.substeps
        if model is not None and config.plant.name != "builtin":
            raise ConfigError(f"plant={config.plant.name} is the A1's; {name} walks in its own "
                              "model (plant.file=PATH gives another)")
        path = plant_path(config) or (model.path if model is not None else None)
        self.plant_file = path
        if path is None:
            self.model, self.data = load_plant(config.friction, config.torque_limit, timestep,
                                               config.payload.offset)
            m = self.model
            self.trunk_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")
            self.payload_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
            trunk_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "trunk")]
            self.torque_limits = np.full(12, float(config.torque_limit))
        else:
            plant = load_file_plant(config, path, timestep,
                                    A1_NAMES if model is None else model.names)
            self.model, self.data = plant.model, plant.data
            self.trunk_id, self.payload_id = plant.trunk_id, plant.payload_id
            trunk_geoms = plant.trunk_geoms
            self.torque_limits = plant.torque_limits
        self.is_trunk_geom = np.zeros(self.model.ngeom, dtype=bool)
        self.is_trunk_geom[trunk_geoms] = True

    def _init_pose(self) -> None:
        """Standing at the commanded height, feet under the hips, at rest."""
        h, body = self.config.height, self.body
        feet = body.neutral_feet.copy()
        feet[:, 2] = -(h - body.foot_radius)
        d = self.data
        d.qpos[:] = 0.0
        d.qpos[IZ] = h
        d.qpos[QPOS_TRUNK_QUAT] = (1.0, 0.0, 0.0, 0.0)
        d.qpos[QPOS_JOINTS] = inverse_kinematics(feet, body)
        d.qvel[:] = 0.0
        mujoco.mj_forward(self.model, d)

    @property
    def qp_failures(self) -> int:
        return self.controller.qp_failures

    # -- profiling -------------------------------------------------------------------------
    def enable_profiling(self, by_phase: bool = False) -> None:
        """Time the phases of every later control step (see :mod:`resadapt.sim.profile`).

        When the controller makes the whole step in one compiled call
        (:meth:`~.controller.TrotController.whole_table`), that call stamps its own phases
        (:data:`~.controller.STAMPED_PHASES`, a
        :class:`~resadapt.sim.profile.StampProfiler`): the breakdown of the step that runs
        unprofiled. Otherwise, or with ``by_phase`` (``profile=phases``), the step runs one
        call per phase, each timed (the two-call step's parts; its total is higher than the
        plain step's)."""
        from resadapt.sim.profile import profile_robot

        ctrl = self.controller
        reading = [(self.latency, "read", "estimation"), (self.sensors, "read", "estimation"),
                   (self.estimator, "update", "estimation")]
        if not by_phase and ctrl.whole_table(self._state) is not None:
            from .controller import STAMPED_PHASES

            profiler = profile_robot(self, reading, stamped=STAMPED_PHASES)
            ctrl.stamp_phases(profiler.stamps, profiler.collect)
            return
        learning = ctrl if self.residual is not None else None
        ctrl.phase_by_phase = True  # one call per phase, so that each can be timed
        profile_robot(self, [
            *reading,
            (ctrl, "_schedule", "gait"),
            (ctrl, "_nominal", "nominal_model"),
            (learning, "_measure_accel", "estimation"),
            (learning, "_learn_and_correct", "learner"),
            (self.residual, "hold", "learner"),
            (ctrl.qp, "build", "qp_build"),
            (ctrl.qp, "solve", "qp_solve"),  # exclusive of its build
            (ctrl, "_legs", "legs"),
        ])

    def timing_breakdown_us(self) -> dict[str, float] | None:
        """Median [us] per phase of the profiled control steps, or None if not profiled.

        Phases: estimation (sensor guard, estimator, and the finite-difference acceleration
        the label uses), gait, nominal_model, learner (the residual step: label, update,
        corrected model and gain check, held sample), qp_build, qp_solve (DAQP's call),
        legs (swing PD, stance torques, the wrench G f, the motor limits), other (the Python
        around the calls), profiler (the timers' own cost) and control (the whole step).
        With ``profile=true`` and the whole step (:meth:`enable_profiling`), the phases are
        its compiled call's own stamps (desired accelerations in nominal_model, the held input
        in legs), its steps are the plain ones; with ``profile=phases`` (or a step that is not
        one call) each phase is a timed call of its own (desired accelerations in other), and
        the profiled step is slower than the plain one (docs/quadruped.md, "Speed").
        """
        return None if self.profiler is None else self.profiler.medians_us()

    # -- loop ----------------------------------------------------------------------------
    def control(self) -> None:
        latency, sensors = self.latency, self.sensors
        fresh = True
        if latency is not None or sensors is not None:
            src = self.data if latency is None else latency.read(self.data)
            if sensors is not None:
                fresh = sensors.read(src)
        ctrl, estimator = self.controller, self.estimator
        if ctrl.reads_state and estimator is self._read_by_controller:
            state = self._state  # the estimator's, filled by the controller's first call
        else:
            state = self._state = estimator.update(self._contact, self._forces)
        ctrl.compute(self.data.time, state, fresh)  # and the motors (``drive``)
        if latency is not None:
            latency.issue(self._ctrl, self.data)

    def advance(self) -> None:
        mass = payload_mass_at(self.config, self.data.time)
        if mass != self.payload_mass:
            self.payload_mass = mass
            set_payload_mass(self.model, self.payload_id, mass)
        latency = self.latency
        for _ in range(self.substeps):
            if self.pusher is not None:
                self.pusher.apply(self.data)
            physics_step(self.model, self.data, latency)

    def fall_reason(self) -> str | None:
        d = self.data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return "state diverged (non-finite)"
        if d.qpos[IZ] < FALL_HEIGHT_M:
            return f"trunk height {d.qpos[IZ]:.3f} m below {FALL_HEIGHT_M} m"
        roll, pitch = self._roll_pitch()
        if abs(roll) > FALL_TILT_RAD or abs(pitch) > FALL_TILT_RAD:
            return f"trunk tilted (roll {roll:.2f}, pitch {pitch:.2f} rad)"
        trunk = self.is_trunk_geom
        for i in range(d.ncon):
            g = d.contact.geom[i]
            if trunk[g[0]] or trunk[g[1]]:
                return "trunk touched the ground"
        return None

    def _roll_pitch(self) -> tuple[float, float]:
        w, x, y, z = self.data.qpos[QPOS_TRUNK_QUAT]
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        return roll, pitch

    # -- recording -----------------------------------------------------------------------
    def _empty_record(self) -> dict:
        z12 = np.zeros(12)
        return {
            "t": 0.0, "vx": 0.0, "vy": 0.0, "vx_cmd": 0.0, "vx_est": 0.0, "wz": 0.0,
            "height": 0.0, "height_cmd": 0.0, "height_est": 0.0, "roll": 0.0, "pitch": 0.0,
            "torque": z12.copy(), "torque_cmd": z12.copy(), "payload_mass": 0.0,
            "foot_force": z12.copy(), "contact": np.zeros(4), "pdd_des": np.zeros(6),
            "accel_measured": np.zeros(6), "residual_weight_norm": 0.0,
            "residual_bias_norm": 0.0, "residual_bias": np.zeros(6), "qp_found": 1.0,
            "model_fallback": 0.0, "push_force": np.zeros(3),
        }

    def _fill_record(self, state) -> None:
        d, rec, ctrl = self.data, self._rec, self.controller
        yaw = state.yaw
        c, s = math.cos(yaw), math.sin(yaw)
        v = d.qvel
        roll, pitch = self._roll_pitch()
        rec["t"] = d.time
        rec["vx"] = c * v[0] + s * v[1]
        rec["vy"] = -s * v[0] + c * v[1]
        rec["vx_cmd"] = self.config.command.vx
        rec["vx_est"] = c * state.v_world[0] + s * state.v_world[1]
        rec["wz"] = state.omega_world[2]
        rec["height"] = d.qpos[IZ]
        rec["height_cmd"] = self.config.height
        rec["height_est"] = state.height_m
        rec["roll"] = roll
        rec["pitch"] = pitch
        rec["torque"] = self.tau
        rec["torque_cmd"] = self.tau_cmd
        rec["payload_mass"] = self.payload_mass
        rec["foot_force"] = ctrl.qp.forces
        rec["contact"] = ctrl.gait.in_stance
        rec["pdd_des"] = ctrl.pdd_des
        rec["accel_measured"] = ctrl.last_accel
        rec["qp_found"] = 1.0 if ctrl.qp.result.found else 0.0
        if self.pusher is not None:
            rec["push_force"] = self.pusher.force
        if self.baseline is not None:
            rec.update(self.baseline.channels)
        residual = self.residual
        if residual is not None:
            rec["residual_weight_norm"], rec["residual_bias_norm"] = residual.parameter_norms()
            rec["residual_bias"] = residual.b_res()
            rec["model_fallback"] = 1.0 if residual.fallback else 0.0

    def record(self) -> dict:
        """This step's channels, filled here (after ``control``, outside its timed call)."""
        self._fill_record(self._state)
        return self._rec

    def stalled_at(self, series: dict[str, np.ndarray]) -> float | None:
        return quadruped_stalled_at(series)

    def metrics(self, series: dict[str, np.ndarray]) -> dict[str, float]:
        t = series.get("t", np.zeros(0))
        if t.size == 0:
            return {k: math.nan for k in METRIC_NAMES}
        late = t >= METRICS_AFTER_S
        tau_cmd = series["torque_cmd"]
        out = {
            "mean_abs_vx_error": math.nan,
            "mean_abs_height_error": math.nan,
            "peak_torque": float(np.max(np.abs(tau_cmd))),
            "peak_torque_applied": float(np.max(np.abs(series["torque"]))),
            "torque_saturation_fraction": float(np.mean(np.abs(tau_cmd)
                                                        >= self.torque_limits - TORQUE_TOL_NM)),
            "mean_forward_speed": math.nan,
            "model_fallback_fraction": (float(np.mean(series["model_fallback"]))
                                        if self.residual is not None else 0.0),
            "payload_at_rated_torque_kg": _payload_at_rated_torque(
                series, self.body.joint_torque_limits),
            "rms_roll": math.nan,
            "rms_pitch": math.nan,
        }
        if late.any():
            out["mean_abs_vx_error"] = float(np.mean(np.abs(series["vx"][late]
                                                            - series["vx_cmd"][late])))
            out["mean_abs_height_error"] = float(np.mean(np.abs(series["height"][late]
                                                                - series["height_cmd"][late])))
            out["mean_forward_speed"] = float(np.mean(series["vx"][late]))
            # the trunk's true tilt (commanded level): the sway the tracking errors do not show
            out["rms_roll"] = float(np.sqrt(np.mean(series["roll"][late] ** 2)))
            out["rms_pitch"] = float(np.sqrt(np.mean(series["pitch"][late] ** 2)))
        return out


METRIC_NAMES = ("mean_abs_vx_error", "mean_abs_height_error", "peak_torque",
                "peak_torque_applied", "torque_saturation_fraction", "mean_forward_speed",
                "model_fallback_fraction", "payload_at_rated_torque_kg", "rms_roll",
                "rms_pitch")


def _payload_at_rated_torque(series: dict[str, np.ndarray], rated: np.ndarray) -> float:
    """Payload [kg] when a commanded torque first reaches its joint's ``rated`` (12,) motor
    torque [N m] (NaN: never; the A1's motors are rated 33.5 N m).

    The paper's Fig. 4 figure ("torque limit reached at 25 kg"), meaningful for payload ramps run
    with ``torque_limit=inf``; after the first second, so start-up transients do not count.
    """
    late = series["t"] >= METRICS_AFTER_S
    hit = late & np.any(np.abs(series["torque_cmd"]) >= rated - TORQUE_TOL_NM, axis=1)
    if not hit.any():
        return math.nan
    return float(series["payload_mass"][int(np.argmax(hit))])


def imu_labels(config: QuadrupedConfig) -> bool:
    """Whether the residual's labels are the IMU's acceleration (``label_source``; ``auto``:
    with the Kalman estimator) rather than the difference of the estimated twist."""
    if config.label_source == "auto":
        return config.estimator == "kalman"
    return config.label_source == "imu"


def _residual_step(config: QuadrupedConfig):
    """The online residual of the single-rigid-body model: 6 wrench inputs, 6 accelerations,
    learned on all 6 rows or (``learn="linear"``) the 3 linear ones; the learner's inputs in
    ``covariate_scale`` units; the gain check ``sym(a - min_gain_ratio a_bar)`` positive
    definite (a_bar = blockdiag(I/m, R I^-1 R') is, so the test is unit-free). The label
    is paired with the inputs that drove the plant over the interval it measures: a sensor
    or actuation delay (``delay.*``) shifts that interval back, and so does the IMU's reading,
    taken one physics step before the control step ends (:func:`.estimator.imu_input_lag`);
    the difference of a Kalman estimate (``label_source=difference``), a moving average over
    ``estimator_window`` steps, is that window's mean acceleration, paired with the mean
    input and nominal prediction of the same steps; the exact twist's difference is the
    last step's. ``roll_unit`` > 0 (all rows learned): the roll row in a window of its own,
    with the roll moment in that unit (:class:`.roll_split.RollSplitResidual`, a
    :class:`~resadapt.learning.split.SplitResidualStep`: one compiled call), its own window
    length ``roll_window`` (0: ``learner.window``), its own innovation test ``roll_gate``
    (0: ``learner.gate``) and the roll-row fallback ``roll_min_gain``."""
    rows = 3 if config.learn == "linear" else 6
    input_lag = config.delay.input_lag(CONTROL_PERIOD_S)
    average = 1
    if imu_labels(config):
        input_lag += imu_input_lag(int(config.substeps))
    elif config.estimator == "kalman":
        average = config.estimator_window
    scale = np.array(config.covariate_scale, dtype=float)
    check = SymmetricGainCheck(config.min_gain_ratio)
    if config.roll_unit > 0.0 and rows == 6:
        from .roll_split import ROLL, RollSplitResidual

        roll_scale = scale.copy()
        roll_scale[ROLL] = config.roll_unit

        def step(n_rows, units, learner=config.learner):
            return ResidualStep(make_learner(learner, 6, n_rows), 6, 6,
                                learned_rows=n_rows, input_scale=1.0 / units,
                                label_average=average, input_lag=input_lag,
                                **trust_options(learner))

        # the roll step sees its row first, then the others ascending; u as it is
        roll_learner = config.learner
        if config.roll_window > 0:
            roll_learner = dataclasses.replace(roll_learner, window=config.roll_window)
        if config.roll_gate > 0:
            roll_learner = dataclasses.replace(roll_learner, gate=config.roll_gate)
        return RollSplitResidual(step(5, scale), step(1, roll_scale, roll_learner), check,
                                 min_roll_gain=config.roll_min_gain)
    return ResidualStep(
        make_learner(config.learner, 6, rows), 6, 6, learned_rows=rows,
        input_scale=1.0 / scale,
        gain_check=check,
        label_average=average,
        input_lag=input_lag,
        **trust_options(config.learner),
    )


def build(config: QuadrupedConfig, controller: str, seed: int) -> QuadrupedRobot:
    return QuadrupedRobot(config, controller, seed)


# The A1 has stopped following its command when, over 2 s, it covers less than a quarter of
# the commanded forward distance (a trot in place, |command| < 5 cm/s, never stalls).
STALL_WINDOW_S = 2.0
STALL_SPEED_FRACTION = 0.25
STALL_MIN_COMMAND_MPS = 0.05


def quadruped_stalled_at(series: dict[str, np.ndarray],
                         window_s: float = STALL_WINDOW_S) -> float | None:
    """The first time [s] at which the mean forward speed over the last ``window_s`` is below
    STALL_SPEED_FRACTION of the mean commanded one; None if never."""
    t = series.get("t", np.zeros(0))
    if t.size == 0 or t[-1] - t[0] < window_s:
        return None
    sums_v = np.concatenate([[0.0], np.cumsum(series["vx"])])
    sums_c = np.concatenate([[0.0], np.cumsum(series["vx_cmd"])])
    i = np.arange(t.size)
    j = np.searchsorted(t, t - window_s + 1e-9)
    n = i + 1 - j
    mean_v = (sums_v[i + 1] - sums_v[j]) / n
    mean_c = (sums_c[i + 1] - sums_c[j]) / n
    full = t - t[0] >= window_s - 1e-9
    commanded = np.abs(mean_c) >= STALL_MIN_COMMAND_MPS
    stalled = full & commanded & (mean_v * np.sign(mean_c)
                                  < STALL_SPEED_FRACTION * np.abs(mean_c))
    hits = np.flatnonzero(stalled)
    return float(t[hits[0]]) if hits.size else None
