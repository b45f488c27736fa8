"""RABBIT as a :class:`resadapt.sim.loop.Robot`: plant, sensing, CLF-QP, online residual.

Each control period (1 kHz):

1. read the plant's joint positions and velocities; if the swing foot touches the ground past
   ``impact_min_phase``, swap the stance label (a step): the overspeed limiter (:mod:`speed`)
   sets the new step's swing-hip coefficients, the last input is re-ordered for the new
   stance (the QP's smoothing term compares motor with motor), the residual's window is
   restored (:mod:`stance_residual`);
2. outputs y, dy, J_y of the Bezier virtual constraints (:mod:`gait`);
3. learn from the last step: label = ydd_measured - (a_bar u + b_bar) of the last step, with
   ydd_measured the finite difference of dy (forward difference over the period in which u was
   held), and covariate u the torque the plant applied (the QP keeps |u| within the limit the
   plant clips at, so commanded = applied). Samples whose difference straddles an impact, or
   in the ``impact_skip_steps`` after one (the soft impact settles in ~20-30 ms), are not
   learned from. Covariate and label pass through the same low-pass (``sample_cutoff_hz``);
4. nominal terms a_bar, b_bar at the measured state (:mod:`dynamics`), corrected by the residual
   (a = a_bar + a_res, b = b_bar + b_res, eq. 18). Gain check: if the corrected gain relative to
   the nominal one, ``a_bar^-1 a``, has an eigenvalue with real part below ``min_gain_ratio``,
   the step uses the nominal gain with the residual's prediction at the last input as offset,
   ``a = a_bar``, ``b = b_bar + a_res u_prev + b_res`` (counted in ``model_fallbacks``;
   :mod:`gain_check`);
5. CLF-QP -> u (stance order), mapped to the right/left motors.

Inputs and outputs are stance-relative ([stance hip, stance knee, swing hip, swing knee]);
the recorded ``torque`` is in motor order [right hip, right knee, left hip, left knee].

Sensor faults (``faults.*``): joint positions and velocities are read through a
:class:`~resadapt.sim.faults.SensorGuard` (built only when a rate is > 0, so the normal loop
reads the simulator's data directly). A NaN/inf or dropped reading is replaced by the last
good one (counted in ``sensor_faults``); that step's controller acts on it, no touchdown is
detected on it (the foot switch arrives with the same reading; the touchdown is seen on the
next fresh step), and the two learning samples whose difference spans it are skipped (counted
in ``rejected_samples``). A failed QP falls back to :meth:`ClfQp.fallback` (``qp_failures``).
``profile=true`` times the control step's phases (:meth:`BipedRobot.timing_breakdown_us`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from resadapt.control.clf import RESCLF
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.clf_qp import ClfQp
from resadapt.robots.biped.dynamics import NominalDynamics, stance_dofs
from resadapt.robots.biped.gain_check import gain_passes
from resadapt.robots.biped.gait import Gait, load_gait, output_kernel
from resadapt.robots.biped.model import PlantParameters, build_model
from resadapt.robots.biped.scenarios import BipedConfig
from resadapt.robots.biped.speed import OverspeedLimiter
from resadapt.robots.biped.stance_residual import StanceResidual
from resadapt.sim.faults import SampleAccounting
from resadapt.sim.push import Pusher

MIN_HIP_HEIGHT_M = 0.5
MAX_TORSO_PITCH_RAD = 0.8
MIN_STEP_TIME_S = 0.1  # a touchdown sooner than this after the last one is not a new step
SENSED_FIELDS = ("qpos", "qvel")  # what the controller reads of the plant (with the contacts)


def _learning_api():
    from resadapt.learning import FiniteDifferenceAccel, ResidualModel, make_learner

    return FiniteDifferenceAccel, ResidualModel, make_learner


def _lowpass_alpha(cutoff_hz: float) -> float:
    """First-order low-pass gain per control period for ``cutoff_hz`` (0: no filter)."""
    if cutoff_hz <= 0.0:
        return 1.0
    dt = C.CONTROL_PERIOD_S
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))


class BipedRobot(SampleAccounting):
    control_period_s = C.CONTROL_PERIOD_S
    camera_body = "torso"

    def __init__(self, config: BipedConfig, controller: str, seed: int, gait: Gait | None = None):
        self.config = config
        self.controller = controller
        self.seed = seed
        plant = PlantParameters(
            body_scale=config.mass_scale.body_scale(),
            input_scale=config.input_scale,
            friction=config.friction,
            torque_limit=config.torque_limit,
        )
        self.model = build_model(plant)
        self.data = mujoco.MjData(self.model)
        self.nominal = NominalDynamics(build_model(PlantParameters(), contact=False))
        self.gait = gait if gait is not None else load_gait(config.gait)
        clf = RESCLF.design(4, config.clf.eps, rate_scale=config.clf.rate_scale)
        self.qp = ClfQp(clf, config.torque_limit, config.clf.slack_weight, config.clf.solver,
                        config.clf.torque_weight, config.clf.accel_weight,
                        config.clf.smooth_weight, config.clf.accel_target)
        self.residual = None
        self._accel = None
        if controller == "residual":
            fd, residual_model, make_learner = _learning_api()
            self._fd_cls = fd
            lc = config.learner
            self.residual = StanceResidual(
                lambda: residual_model(4, 4, make_learner(lc, 4, 4)),
                window=lc.window if lc.method == "window" else None,
                restore=config.impact_window == "restore",
                filter_alpha=_lowpass_alpha(config.sample_cutoff_hz),
            )
            self._accel = self._new_accel()
        self._substeps = max(1, round(C.CONTROL_PERIOD_S / C.PHYSICS_TIMESTEP_S))
        self._zero3 = np.zeros(3)
        self.pusher = None  # an external shove on the torso (``push.*``), unknown to the model
        if config.push.enabled:
            self.pusher = Pusher(config.push, self.model, "torso")
        m = self.model
        self._floor = m.geom("floor").id
        self._foot_geom = (m.geom("right_foot").id, m.geom("left_foot").id)
        self._toe_site = (m.site("right_toe").id, m.site("left_toe").id)
        self.qp_failures = 0
        self.model_fallbacks = 0  # steps where the corrected gain failed the gain check
        self._model_fallback = False
        self.n_impacts = 0
        self._last_impact_s = -math.inf
        sc = config.speed
        self.speed = OverspeedLimiter(self.gait, sc.gain, sc.max_mps, sc.max_offset_rad)
        self._alpha = self.speed.alpha
        self.stance = C.RIGHT
        self._skip = 0
        self._prev_u = np.zeros(4)
        self._prev_a = np.zeros((4, 4))
        self._prev_b = np.zeros(4)
        self._have_prev = False
        self._s = 0.0
        self._y = np.zeros(4)
        self._dy = np.zeros(4)
        self._eta = np.zeros(8)
        self._jac_y = np.zeros((4, 7))
        self._jy_dqd = np.zeros(4)
        self._work = np.zeros((3, 4))
        self._u = np.zeros(4)
        self._ctrl = np.zeros(4)
        self._slack = 0.0
        self._found = True
        self._fall: str | None = None
        self._rec: dict = {}
        self._prev_fresh = True  # the last step's reading was fresh (not held)
        self._nan4 = np.full(4, np.nan)
        self.skipped_samples = 0  # samples not learned because they span a held reading
        # Sensors: the simulator's data itself, or a fault-injecting guard's held snapshot.
        self.sensors = None
        if config.faults.enabled:
            from resadapt.sim.faults import SensorGuard

            self.sensors = SensorGuard(self.data, SENSED_FIELDS, config.faults, seed)
        self.reset_state(self.gait.q0, self.gait.qd0)
        self.profiler = None
        if config.profile:
            self.enable_profiling()

    # -- setup ---------------------------------------------------------------------------------
    def _new_accel(self):
        cutoff = self.config.accel_cutoff_hz
        return self._fd_cls(4, C.CONTROL_PERIOD_S, cutoff_hz=cutoff if cutoff > 0 else None)

    def reset_state(self, q: np.ndarray, qd: np.ndarray, stance: int = C.RIGHT) -> None:
        """Place the robot at (q, qd) with the stance foot just touching the ground."""
        d = self.data
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_kinematics(self.model, d)
        toe_z = d.site_xpos[self._toe_site[stance], 2]
        d.qpos[C.IZ] += C.FOOT_RADIUS_M - toe_z
        mujoco.mj_forward(self.model, d)
        self.stance = stance
        if self.sensors is not None:  # the held reading starts from this state
            snap = self.sensors.snapshot
            for name in SENSED_FIELDS:
                getattr(snap, name)[:] = getattr(d, name)

    # -- profiling -----------------------------------------------------------------------------
    def enable_profiling(self) -> None:
        """Time the phases of every later control step (see :mod:`resadapt.sim.profile`)."""
        from resadapt.sim.profile import StepProfiler

        if self.profiler is not None:
            return
        p = self.profiler = StepProfiler()
        if self.sensors is not None:
            p.wrap(self.sensors, "read", "estimation")
        p.wrap(self, "_swing_foot_touching", "outputs")
        p.wrap(self, "_touchdown", "outputs")
        p.wrap(self, "_outputs", "outputs")
        p.wrap(self.nominal, "terms", "nominal_model")
        if self.residual is not None:
            p.wrap(self, "_learn", "learner")
            p.wrap(self.residual, "correct", "learner")
        p.wrap(self.qp, "build", "qp_build")
        p.wrap(self.qp, "solve", "qp_solve")  # exclusive of its build
        p.wrap(self.qp, "fallback", "qp_solve")
        p.attach(self)

    def timing_breakdown_us(self) -> dict[str, float] | None:
        """Median [us] per phase of the profiled control steps, or None if not profiled.

        Phases: estimation (sensor guard, only with faults enabled), outputs (touchdown
        detection, y, dy, J_y and the phase s), nominal_model (a_bar, b_bar), learner (finite
        difference, label, update and corrected terms), qp_build, qp_solve (the solver, and the
        fallback law when it fails), other (torque mapping, bookkeeping) and control (the whole
        step).
        """
        return None if self.profiler is None else self.profiler.medians_us()

    # -- loop ----------------------------------------------------------------------------------
    def _swing_foot_touching(self) -> bool:
        d = self.data
        foot = self._foot_geom[1 - self.stance]
        for i in range(d.ncon):
            g1, g2 = d.contact.geom1[i], d.contact.geom2[i]
            if (g1 == foot and g2 == self._floor) or (g2 == foot and g1 == self._floor):
                return True
        return False

    def _touchdown(self, q: np.ndarray) -> None:
        """A step: swap stance, set the next swing (overspeed limiter), re-order the last
        input, restore the residual's window."""
        d = self.data
        self.stance = 1 - self.stance
        self.n_impacts += 1
        self._skip = self.config.impact_skip_steps
        self._alpha = self.speed.touchdown(d.time, float(q[C.IX]))
        # the motors keep their torques; in the new stance order the halves swap
        up = self.qp.u_prev
        up[:] = (up[2], up[3], up[0], up[1])
        self._last_impact_s = d.time
        if self.residual is not None:
            self.residual.touchdown(self.stance)

    def _outputs(self, q: np.ndarray, qd: np.ndarray) -> None:
        """y, dy, J_y, Jdot_y qd and the phase s of the virtual constraints at (q, qd)."""
        g = self.gait
        self._s, _ = output_kernel(q, qd, self.stance, self._alpha, g.theta_start, g.theta_end,
                                   self._y, self._dy, self._jac_y, self._jy_dqd, self._work)

    def _learn(self, impact: bool, fresh: bool) -> None:
        """Learn the sample of the last period (label from the difference of dy across it).

        ``fresh`` False: this step's reading is held. Its dy is not differenced, and the
        samples whose difference spans it (this one and the next) are skipped, counted in
        ``skipped_samples`` unless the impact hold-off skips them anyway.
        """
        if impact:
            self._accel = self._new_accel()
        ydd = self._accel.update(self._dy if fresh else self._nan4)
        spans_held = not (fresh and self._prev_fresh)
        self._prev_fresh = fresh
        if self._skip > 0:
            self._skip -= 1
        elif spans_held:
            if self._have_prev:
                self.skipped_samples += 1
        elif ydd is not None and self._have_prev:
            self.residual.learn(self.stance, self._prev_u, ydd, self._prev_a, self._prev_b)

    def control(self) -> None:
        d = self.data
        if self.sensors is None:
            fresh = True
            q, qd = d.qpos, d.qvel
        else:
            fresh = self.sensors.read(d)
            snap = self.sensors.snapshot
            q, qd = snap.qpos, snap.qvel
        # a touchdown: the swing foot on the ground late enough in the step (not on a held step)
        impact = (fresh and self._s >= self.config.impact_min_phase
                  and d.time - self._last_impact_s >= MIN_STEP_TIME_S
                  and self._swing_foot_touching())
        if impact:
            self._touchdown(q)
        self._outputs(q, qd)
        if self.residual is not None:
            self._learn(impact, fresh)
        a_bar, b_bar = self.nominal.terms(q, qd, self.stance, self._jac_y, self._jy_dqd)
        if self.residual is not None:
            a, b = self.residual.correct(a_bar, b_bar)
            self._model_fallback = not gain_passes(a_bar, a, self.config.min_gain_ratio)
            if self._model_fallback:
                b += (a - a_bar) @ self.qp.u_prev
                a = a_bar
                self.model_fallbacks += 1
        else:
            a, b = a_bar, b_bar
        eta = self._eta
        eta[:4] = self._y
        eta[4:] = self._dy
        result, _ = self.qp.solve(eta, a, b)
        if result.found:
            self._u[:] = result.x[:4]
            self._slack = float(result.x[4])
            self._found = True
        else:
            self.qp_failures += 1
            self._u[:] = self.qp.fallback(eta, a, b)
            self._slack = math.nan
            self._found = False
        dofs = stance_dofs(self.stance)
        for k in range(4):
            self._ctrl[dofs[k] - 3] = self._u[k]
        d.ctrl[:] = self._ctrl
        self._prev_u[:] = self._u
        self.qp.u_prev[:] = self._u
        self._prev_a[:] = a_bar
        self._prev_b[:] = b_bar
        self._have_prev = True

    def record(self) -> dict[str, np.ndarray | float]:
        d = self.data
        if self.residual is not None:
            w = float(np.linalg.norm(self.residual.weight))
            bias = float(np.linalg.norm(self.residual.bias))
        else:
            w = bias = 0.0
        return {
            "t": float(d.time),
            "y": self._y.copy(),
            "dy": self._dy.copy(),
            "torque": self._ctrl.copy(),
            "V": self.qp.V,
            "slack": self._slack,
            "torso_pitch": float(d.qpos[C.IPITCH]),
            "hip_x": float(d.qpos[C.IX]),
            "hip_z": float(d.qpos[C.IZ]),
            "hip_vx": float(d.qvel[C.IX]),
            "stance": float(self.stance),
            "phase": self._s,
            "residual_weight_norm": w,
            "residual_bias_norm": bias,
            "qp_found": float(self._found),
            "model_fallback": float(self._model_fallback),
            "step_offset": self.speed.offset_rad,
            "push_force": self.pusher.force if self.pusher is not None else self._zero3,
        }

    def advance(self) -> None:
        """Integrate one control period, then refresh positions and contacts at the new state.

        ``mj_step`` leaves ``data.contact`` as found at the start of its last substep; the
        final ``mj_forward`` makes a touchdown during that substep visible to the next
        :meth:`control`, so the learning sample that straddles it is skipped.
        """
        for _ in range(self._substeps):
            if self.pusher is not None:
                self.pusher.apply(self.data)
            mujoco.mj_step(self.model, self.data)
            self._check_ground_contacts()
            if self._fall is not None:
                return
        mujoco.mj_forward(self.model, self.data)
        self._check_ground_contacts()

    def _check_ground_contacts(self) -> None:
        d = self.data
        feet = self._foot_geom
        for i in range(d.ncon):
            g1, g2 = d.contact.geom1[i], d.contact.geom2[i]
            other = g2 if g1 == self._floor else g1
            if other not in feet:
                self._fall = f"{self.model.geom(int(other)).name} touched the ground"
                return

    def fall_reason(self) -> str | None:
        d = self.data
        if self._fall is not None:
            return self._fall
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "state diverged (non-finite)"
        z = d.qpos[C.IZ]
        if z < MIN_HIP_HEIGHT_M:
            return f"hip height {z:.2f} m below {MIN_HIP_HEIGHT_M} m"
        pitch = d.qpos[C.IPITCH]
        if abs(pitch) > MAX_TORSO_PITCH_RAD:
            return f"torso pitch {pitch:.2f} rad beyond +-{MAX_TORSO_PITCH_RAD} rad"
        return None

    # -- summary -------------------------------------------------------------------------------
    def metrics(self, series: dict[str, np.ndarray]) -> dict[str, float]:
        return biped_metrics(series)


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
    from resadapt.errors import UnknownChoiceError
    from resadapt.robots.spec import CONTROLLERS

    if controller not in CONTROLLERS:
        raise UnknownChoiceError("controller", controller, CONTROLLERS)
    return BipedRobot(config, controller, seed)
