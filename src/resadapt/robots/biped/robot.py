"""RABBIT as a :class:`resadapt.sim.loop.Robot`: plant, sensing, touchdowns, recording, falls.

Each control period (1 kHz) the robot reads the plant's joint positions and velocities; if the
swing foot touches the ground past ``impact_min_phase`` (and at least ``MIN_STEP_TIME_S`` after
the last touchdown), that is a step, and the controller swaps its stance label
(:meth:`BipedController.touchdown`). The controller (:mod:`~resadapt.robots.biped.controller`:
outputs, nominal model, residual, CLF-QP, speed limiter) turns the reading into motor torques,
which the plant applies over the period.

Sensor faults (``faults.*``): joint positions and velocities are read through a
:class:`~resadapt.sim.faults.SensorGuard` (built only when a rate is > 0, so the normal loop
reads the simulator's data directly). A NaN/inf or dropped reading is replaced by the last
good one (counted in ``sensor_faults``); that step's controller acts on it, no touchdown is
detected on it (the foot switch arrives with the same reading; the touchdown is seen on the
next fresh step), and the two learning samples whose difference spans it are skipped (counted
in ``rejected_samples``). A failed QP falls back to :meth:`ClfQp.fallback` (``qp_failures``).
``profile=true`` times the control step's phases (:meth:`BipedRobot.timing_breakdown_us`).

Latency (``delay.*``, :mod:`resadapt.sim.latency`): the joint readings and the foot switches
(the contacts a touchdown is detected from) arrive ``delay.sensor`` late, the torques reach the
motors ``delay.actuation`` late; the residual pairs each label with the torque that drove the
plant over the labelled interval. Sensor noise (``sensor_noise``,
:mod:`~resadapt.robots.biped.sensing`) is added to the reading as it leaves the sensors, before
the fault guard (a held reading holds a noisy value). Order: plant -> delay -> noise -> guard.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from resadapt._compiled import keyed_njit
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.controller import BipedController, plant_parameters
from resadapt.robots.biped.controller import build as build_controller
from resadapt.robots.biped.gait import Gait
from resadapt.robots.biped.model import build_model
from resadapt.robots.biped.scenarios import BipedConfig
from resadapt.sim.faults import SampleAccounting
from resadapt.sim.latency import build_delay_line, physics_step
from resadapt.sim.push import Pusher

MIN_HIP_HEIGHT_M = 0.5
MAX_TORSO_PITCH_RAD = 0.8
MIN_STEP_TIME_S = 0.1  # a touchdown sooner than this after the last one is not a new step
SENSED_FIELDS = ("qpos", "qvel")  # what the controller reads of the plant (with the contacts)


# the files this kernel compiles in (its disk cache key: resadapt._compiled)
SOURCES = ("robots/biped/robot.py", "robots/biped/constants.py")


@keyed_njit(*SOURCES)
def state_fault(qpos, qvel, min_z, max_pitch):
    """0 if the state is upright, else why not: 1 non-finite, 2 hip below ``min_z`` [m],
    3 torso pitch beyond +-``max_pitch`` [rad] (checked in that order)."""
    for i in range(qpos.shape[0]):
        if not np.isfinite(qpos[i]):
            return 1
    for i in range(qvel.shape[0]):
        if not np.isfinite(qvel[i]):
            return 1
    if qpos[C.IZ] < min_z:
        return 2
    if abs(qpos[C.IPITCH]) > max_pitch:
        return 3
    return 0


class BipedRobot(SampleAccounting):
    """RABBIT's plant with ``controller`` (one of ``controller.BIPED_CONTROLLERS``; see
    module)."""

    control_period_s = C.CONTROL_PERIOD_S

    def __init__(self, config: BipedConfig, controller: str, seed: int, gait: Gait | None = None,
                 *, built: BipedController | None = None):
        """``built``: a controller object to use instead of building ``controller`` (the RL
        environment's, whose action it sets each step)."""
        self.config = config
        self.controller_name = controller
        self.seed = seed
        self.controller: BipedController = (built if built is not None
                                            else build_controller(config, controller, gait))
        self.residual = self.controller.residual  # the ResidualStep, or None
        self.gait = self.controller.outputs.gait
        self.model = build_model(plant_parameters(config))
        self.data = mujoco.MjData(self.model)
        # the plant's arrays the loop reads and writes (views stay valid for the data's life)
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self._impact_min_phase = float(config.impact_min_phase)
        self._substeps = max(1, round(C.CONTROL_PERIOD_S / C.PHYSICS_TIMESTEP_S))
        self._zero3 = np.zeros(3)
        self.pusher = None  # an external shove on the torso (``push.*``), unknown to the model
        if config.push.enabled:
            self.pusher = Pusher(config.push, self.model, "torso")
        m = self.model
        self._floor = m.geom("floor").id
        self._foot_geom = (m.geom("right_foot").id, m.geom("left_foot").id)
        self._toe_site = (m.site("right_toe").id, m.site("left_toe").id)
        self._site_xpos = self.data.site_xpos
        # above this height [m] a foot's centre (its toe site) cannot touch the floor (z = 0)
        margin = max(float(m.geom_margin[g]) for g in (*self._foot_geom, self._floor))
        self._clear_of_floor_m = C.FOOT_RADIUS_M + margin + 1e-3
        self.n_impacts = 0
        self._last_impact_s = -math.inf
        self._fall: str | None = None
        # the bus between plant and controller (None without latency: data read directly)
        self.latency = build_delay_line(config.delay, self.data, SENSED_FIELDS, self.model.nu,
                                        float(m.opt.timestep), extra=self._feet_touching)
        self.noise = None
        if config.sensor_noise > 0.0:
            from resadapt.robots.biped.sensing import EncoderImuNoise

            self.noise = EncoderImuNoise(self.data, config.sensor_noise, seed, SENSED_FIELDS)
        # Sensors: the simulator's data itself, or a fault-injecting guard's held snapshot.
        self.sensors = None
        if config.faults.enabled:
            from resadapt.sim.faults import SensorGuard

            self.sensors = SensorGuard(self.data, SENSED_FIELDS, config.faults, seed)
        if self.latency is None:  # the controller's torques land in the plant's ctrl itself
            self.controller.torques_into(self._ctrl)
        self.reset_state(self.gait.q0, self.gait.qd0)
        self.profiler = None
        if config.profile != "false":
            self.enable_profiling()

    # -- counters (the Robot protocol; the residual's and the sensors': SampleAccounting) ----------
    @property
    def qp_failures(self) -> int:
        """Steps whose CLF-QP failed and used the fallback law."""
        return self.controller.qp_failures

    @property
    def stance(self) -> int:
        """The stance leg (``constants.RIGHT`` / ``LEFT``)."""
        return self.controller.stance

    # -- setup ---------------------------------------------------------------------------------
    def reset_state(self, q: np.ndarray, qd: np.ndarray, stance: int = C.RIGHT) -> None:
        """Place the robot at (q, qd) with the stance foot just touching the ground."""
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_kinematics(self.model, d)
        toe_z = d.site_xpos[self._toe_site[stance], 2]
        d.qpos[C.IZ] += C.FOOT_RADIUS_M - toe_z
        mujoco.mj_forward(self.model, d)
        self.controller.stance = stance
        if self.latency is not None:  # the robot stood here before the run started
            self.latency.prime(d)
        if self.sensors is not None:  # the held reading starts from this state
            snap = self.sensors.snapshot
            for name in SENSED_FIELDS:
                getattr(snap, name)[:] = getattr(d, name)

    # -- profiling -----------------------------------------------------------------------------
    def enable_profiling(self, by_phase: bool | None = None) -> None:
        """Time the phases of every later control step (see :mod:`resadapt.sim.profile`).

        A fused step (:meth:`BipedController.fuses`) keeps its one compiled call, which stamps
        its own phases (``controller.STAMPED_PHASES``, a
        :class:`~resadapt.sim.profile.StampProfiler`): the breakdown of the step that runs.
        ``by_phase`` (default: ``profile=phases``), or a step that is not one call (sensor
        noise's parts, the l1 model, a learner without a compiled update, a replaced part),
        takes the parts one call each, each wrapped by a timer (a
        :class:`~resadapt.sim.profile.StepProfiler`). Once per robot."""
        from resadapt.robots.biped.controller import STAMPED_PHASES
        from resadapt.sim.profile import profile_robot

        if self.profiler is not None:
            return
        c = self.controller
        if by_phase is None:
            by_phase = self.config.profile == "phases"
        reading = [  # Python on either path, when configured
            (self.latency, "read", "estimation"),
            (self.noise, "read", "estimation"),
            (self.sensors, "read", "estimation"),
        ]
        if not by_phase and c.fuses():
            # the QP's fallback law, when DAQP fails, runs after the compiled call; touchdown
            # detection stays in other (a timer on every step's check costs more than it)
            p = profile_robot(self, [*reading, (c.qp, "fallback", "qp_solve")],
                              stamped=STAMPED_PHASES)
            c.stamp_into(p.stamps)
            return
        # the parts one call each, so that each phase has its own timer (the whole-step call
        # would give way to the timers below too, after its checks every step)
        c.by_phase = True
        learning = c if c.residual is not None else None
        profile_robot(self, [
            *reading,
            (self, "_swing_foot_touching", "outputs"),
            (self, "_touchdown", "outputs"),
            (c.outputs, "update", "outputs"),
            (c.nominal, "terms", "nominal_model"),
            # fused, the outputs are evaluated in the same compiled call as the nominal model
            (c, "model_terms", "nominal_model"),
            (learning, "learn_and_correct", "learner"),
            (c.residual, "hold", "learner"),
            (c.qp, "build", "qp_build"),
            (c.qp, "solve", "qp_solve"),  # exclusive of its build
            (c.qp, "fallback", "qp_solve"),
        ])

    def timing_breakdown_us(self) -> dict[str, float] | None:
        """Median [us] per phase of the profiled control steps, or None if not profiled.

        The stamped whole step (``profile=true``, the default path): estimation (the reading:
        sensor guard, noise, latency, when configured), outputs (touchdown detection and
        handling in Python, then y, dy, J_y, the phase s and the finite-difference ydd in the
        compiled call), nominal_model (a_bar, b_bar), learner (the residual step's event and
        update: label, learn, corrected terms, gain check; 0 for the nominal controller),
        qp_build, qp_solve (DAQP's call alone, and the fallback law when it fails), take_input
        (the solution into u, the motor torques and the held input), other (the Python around
        the compiled call: the table's checks, the QP's record, window collection), profiler
        (the clock stamps' and timers' own cost) and control (the whole step). Over the steps
        the compiled call made (all but the first, which holds no sample yet).

        The parts' path (``profile=phases``, or a step that is not fused): the same phases
        but take_input, each a timed Python call; learner then also holds the sample, and
        other takes the QP's input and maps the torques.
        """
        return None if self.profiler is None else self.profiler.medians_us()

    # -- loop ----------------------------------------------------------------------------------
    def _foot_touching(self, leg: int) -> bool:
        """The foot of ``leg`` (RIGHT / LEFT) is on the floor in the simulator's data."""
        if self._site_xpos[self._toe_site[leg], 2] > self._clear_of_floor_m:
            return False  # in the air: no need to read the contacts
        foot = self._foot_geom[leg]
        floor = self._floor
        for g1, g2 in self.data.contact.geom.tolist():
            if (g1 == foot and g2 == floor) or (g2 == foot and g1 == floor):
                return True
        return False

    def _feet_touching(self, data) -> tuple[float, float]:
        """The foot switches (right, left) as 1/0: what the delay line records."""
        return (float(self._foot_touching(C.RIGHT)), float(self._foot_touching(C.LEFT)))

    def _swing_foot_touching(self) -> bool:
        swing = 1 - self.controller.stance
        if self.latency is not None:  # the foot switch arrives with the (delayed) reading
            return bool(self.latency.reading.extra[swing])
        return self._foot_touching(swing)

    def _touchdown(self, q: np.ndarray) -> None:
        """A step: the controller swaps its stance."""
        t = self.data.time
        self.n_impacts += 1
        self._last_impact_s = t
        self.controller.touchdown(t, float(q[C.IX]))

    def control(self) -> None:
        latency, noise, sensors = self.latency, self.noise, self.sensors
        if latency is None and noise is None and sensors is None:
            # the plant's data itself, through the views kept at construction (MjData.qpos
            # makes a new one each time)
            fresh, q, qd = True, self._qpos, self._qvel
        else:
            src = self.data
            if latency is not None:
                src = latency.read(src)
            if noise is not None:
                src = noise.read(src)
            if sensors is None:
                fresh = True
                q, qd = src.qpos, src.qvel
            else:
                fresh = sensors.read(src)
                snap = sensors.snapshot
                q, qd = snap.qpos, snap.qvel
        controller = self.controller
        # a touchdown: the swing foot on the ground late enough in the step (not on a held step)
        if (fresh and controller.outputs.s >= self._impact_min_phase
                and self.data.time - self._last_impact_s >= MIN_STEP_TIME_S
                and self._swing_foot_touching()):
            self._touchdown(q)
        if latency is None:
            torque = controller.update(q, qd, fresh)
            if torque is not self._ctrl:  # written there already (torques_into)
                self._ctrl[:] = torque
        else:
            latency.issue(controller.update(q, qd, fresh), self.data)

    def record(self) -> dict[str, np.ndarray | float]:
        c = self.controller
        if c.residual is not None:
            w, bias = c.residual.parameter_norms()
        elif c.adaptive is not None:  # l1: |adaptive term| in the bias channel
            w, bias = c.adaptive.parameter_norms()
        else:
            w = bias = 0.0
        qpos, out = self._qpos, c.outputs
        return {
            "t": self.data.time,
            "y": out.y.copy(),
            "dy": out.dy.copy(),
            "torque": c.torque.copy(),
            "V": c.qp.V,
            "slack": c.slack,
            "torso_pitch": float(qpos[C.IPITCH]),
            "hip_x": float(qpos[C.IX]),
            "hip_z": float(qpos[C.IZ]),
            "hip_vx": float(self._qvel[C.IX]),
            "stance": float(c.stance),
            "phase": out.s,
            "residual_weight_norm": w,
            "residual_bias_norm": bias,
            "qp_found": float(c.found),
            "model_fallback": float(c.model_fallback),
            "step_offset": c.speed.offset_rad,
            "push_force": self.pusher.force if self.pusher is not None else self._zero3,
        }

    def advance(self) -> None:
        """Integrate one control period, then refresh positions and contacts at the new state.

        ``mj_step`` leaves ``data.contact`` as found at the start of its last substep; the
        final ``mj_forward`` makes a touchdown during that substep visible to the next
        :meth:`control`, so the learning sample that straddles it is skipped.
        """
        m, d, pusher, latency = self.model, self.data, self.pusher, self.latency
        for _ in range(self._substeps):
            if pusher is not None:
                pusher.apply(d)
            physics_step(m, d, latency)
            self._check_ground_contacts()
            if self._fall is not None:
                return
        mujoco.mj_forward(m, d)
        if latency is not None:  # the contacts of the final state, as read without a delay
            latency.update_newest(d)
        self._check_ground_contacts()

    def _check_ground_contacts(self) -> None:
        feet = self._foot_geom
        floor = self._floor
        for g1, g2 in self.data.contact.geom.tolist():
            other = g2 if g1 == floor else g1
            if other not in feet:
                self._fall = f"{self.model.geom(int(other)).name} touched the ground"
                return

    def fall_reason(self) -> str | None:
        if self._fall is not None:
            return self._fall
        qpos = self._qpos
        fault = state_fault(qpos, self._qvel, MIN_HIP_HEIGHT_M, MAX_TORSO_PITCH_RAD)
        if fault == 0:
            return None
        if fault == 1:
            return "state diverged (non-finite)"
        if fault == 2:
            return f"hip height {qpos[C.IZ]:.2f} m below {MIN_HIP_HEIGHT_M} m"
        return f"torso pitch {qpos[C.IPITCH]:.2f} rad beyond +-{MAX_TORSO_PITCH_RAD} rad"

    # -- summary -------------------------------------------------------------------------------
    def metrics(self, series: dict[str, np.ndarray]) -> dict[str, float]:
        return biped_metrics(series)

    def stalled_at(self, series: dict[str, np.ndarray]) -> float | None:
        return biped_stalled_at(series)


# A walking RABBIT changes stance about 5 times a second and covers ~1.4 m in 2 s; a rocking
# one that stays upright would otherwise be summarised as walking.
STALL_WINDOW_S = 2.0
STALL_MIN_PROGRESS_M = 0.1


def biped_stalled_at(series: dict[str, np.ndarray], window_s: float = STALL_WINDOW_S,
                     min_progress_m: float = STALL_MIN_PROGRESS_M) -> float | None:
    """The first time [s] at which the biped has taken no step (no stance change), or moved
    its hip forward less than ``min_progress_m``, over the last ``window_s``; None if never."""
    t = series.get("t", np.zeros(0))
    if t.size == 0 or t[-1] - t[0] < window_s:
        return None
    steps = np.concatenate([[0], np.cumsum(np.diff(series["stance"]) != 0)])
    x = series["hip_x"]
    j = np.searchsorted(t, t - window_s + 1e-9)  # first sample inside the window
    full = t - t[0] >= window_s - 1e-9
    stalled = full & ((steps == steps[j]) | (x - x[j] < min_progress_m))
    hits = np.flatnonzero(stalled)
    return float(t[hits[0]]) if hits.size else None


def biped_metrics(series: dict[str, np.ndarray]) -> dict[str, float]:
    """steps, rms_output_error [rad], rms_torque / peak_torque [N m], mean_forward_speed [m/s],
    model_fallback_fraction (steps whose corrected gain failed the gain check)."""
    t = series.get("t", np.zeros(0))
    if t.size == 0:
        nan = math.nan
        return {"steps": 0, "rms_output_error": nan, "rms_torque": nan, "peak_torque": nan,
                "mean_forward_speed": nan, "model_fallback_fraction": nan}
    y, tau, x = series["y"], series["torque"], series["hip_x"]
    stance = series["stance"]
    duration = float(t[-1] - t[0])
    return {
        "steps": int(np.count_nonzero(np.diff(stance) != 0)),
        "rms_output_error": float(np.sqrt(np.mean(y**2))),
        "rms_torque": float(np.sqrt(np.mean(tau**2))),
        "peak_torque": float(np.max(np.abs(tau))),
        "mean_forward_speed": float((x[-1] - x[0]) / duration) if duration > 0 else math.nan,
        "model_fallback_fraction": (float(np.mean(series["model_fallback"]))
                                    if "model_fallback" in series else 0.0),
    }


def build(config: BipedConfig, controller: str, seed: int) -> BipedRobot:
    """RABBIT with the ``controller`` controller; an unknown name raises UnknownChoiceError."""
    return BipedRobot(config, controller, seed)
