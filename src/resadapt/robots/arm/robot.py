"""The arm as a :class:`resadapt.sim.loop.Robot`: plant, sensing, controller, learning.

Sensor faults (``faults.*``) go through a :class:`~resadapt.sim.faults.SensorGuard`: a NaN/inf
or dropped reading is replaced by the last good one (``sensor_faults``) and the labels that
would difference across it are skipped (``rejected_samples``, the residual step's count).
``profile=true`` times the step's phases (:meth:`ArmRobot.timing_breakdown_us`).
Latency (``delay.*``, :mod:`resadapt.sim.latency`): the joints are read ``delay.sensor`` late
(the fault guard after the delay), the torque applied ``delay.actuation`` after it is issued;
the residual pairs each label with the torque that drove the arm over the labelled interval.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from resadapt.control.mujoco_nominal import MujocoJointSpaceModel
from resadapt.learning import make_learner
from resadapt.learning.step import ResidualStep, SymmetricGainCheck, trust_options
from resadapt.robots.arm.constants import CONTROL_PERIOD_S, PHYSICS_TIMESTEP_S
from resadapt.robots.arm.controller import ComputedTorqueController
from resadapt.robots.arm.model import build_model
from resadapt.robots.arm.scenarios import ArmConfig
from resadapt.robots.spec import check_controller
from resadapt.sim.faults import SampleAccounting, SensorGuard
from resadapt.sim.latency import build_delay_line, physics_step

# A joint a full turn away from its reference is not being tracked any more: the run has
# diverged, whatever its torques.
MAX_TRACKING_ERROR_RAD = 2 * math.pi


class ArmRobot(SampleAccounting):
    control_period_s = CONTROL_PERIOD_S

    def __init__(self, config: ArmConfig, controller: str, seed: int):
        check_controller("arm", controller)
        self.config = config
        self.model = build_model(config.payload.mass, config.mass_scale)
        self.data = mujoco.MjData(self.model)
        self.nominal = MujocoJointSpaceModel(build_model(0.0, 1.0))
        self.residual = None
        if controller == "residual":
            self.residual = ResidualStep(make_learner(config.learner, 2, 2), 2, 2,
                                         gain_check=SymmetricGainCheck(config.min_gain_ratio),
                                         input_lag=config.delay.input_lag(CONTROL_PERIOD_S),
                                         **trust_options(config.learner))
        self.controller = ComputedTorqueController(
            self.nominal, config.kp, config.kd, config.torque_limit, CONTROL_PERIOD_S,
            self.residual,
        )
        self.rng = np.random.default_rng(seed)
        self._substeps = max(1, round(CONTROL_PERIOD_S / PHYSICS_TIMESTEP_S))
        ref = config.reference
        self._c = np.array(ref.center_rad, float)
        self._amp = np.array(ref.amplitude_rad, float)
        self._w = 2 * math.pi * np.array(ref.frequency_hz, float)
        q0, qd0, _ = self.reference(0.0)
        self.data.qpos[:] = q0
        self.data.qvel[:] = qd0
        mujoco.mj_forward(self.model, self.data)
        self.qp_failures = 0  # no QP: the law is solved in closed form
        self._rec: dict = {}
        self.latency = build_delay_line(config.delay, self.data, ("qpos", "qvel"),
                                        self.model.nu, float(self.model.opt.timestep))
        self.sensors = None
        if config.faults.enabled:
            self.sensors = SensorGuard(self.data, ("qpos", "qvel"), config.faults, seed)
        self.profiler = None
        if config.profile:
            self.enable_profiling()

    def enable_profiling(self) -> None:
        """Time the phases of every later control step (see :mod:`resadapt.sim.profile`)."""
        from resadapt.sim.profile import profile_robot

        learning = self.controller if self.residual is not None else None
        profile_robot(self, [
            (self, "_sense", "estimation"),
            (self.nominal, "terms", "nominal_model"),
            (learning, "learn_and_correct", "learner"),
            (self.residual, "hold", "learner"),
        ])

    def timing_breakdown_us(self) -> dict[str, float] | None:
        """Median [us] per phase of the profiled steps (None if not profiled): estimation,
        nominal_model, learner, other (reference, PD law and solve for u), control (all)."""
        return None if self.profiler is None else self.profiler.medians_us()

    def _sense(self):
        """(q, qd, fresh): joint positions and (noisy) velocities, and whether they are new."""
        src, fresh = self.data, True
        if self.latency is not None:
            src = self.latency.read(src)
        if self.sensors is not None:
            fresh = self.sensors.read(src)
            src = self.sensors.snapshot
        q = src.qpos.copy()
        qd = src.qvel.copy()
        if self.config.sensor_noise > 0:
            qd = qd + self.rng.normal(0.0, self.config.sensor_noise, 2)
        return q, qd, fresh

    def reference(self, t: float):
        s, c = np.sin(self._w * t), np.cos(self._w * t)
        return self._c + self._amp * s, self._amp * self._w * c, -self._amp * self._w**2 * s

    def control(self) -> None:
        t = self.data.time
        q, qd, fresh = self._sense()
        q_ref, qd_ref, qdd_ref = self.reference(t)
        u = self.controller.torque(q, qd, q_ref, qd_ref, qdd_ref, fresh)
        if self.latency is None:
            self.data.ctrl[:] = u
        else:
            self.latency.issue(u, self.data)
        w, bias = (0.0, 0.0) if self.residual is None else self.residual.parameter_norms()
        self._rec = {
            "t": t,
            "q": q,
            "q_ref": q_ref,
            "tracking_error": q - q_ref,
            "torque": u,
            "residual_weight_norm": w,
            "residual_bias_norm": bias,
            "model_fallback": float(self.controller.model_fallback),
            "sensor_fresh": float(fresh),
        }

    def record(self) -> dict:
        return self._rec

    def advance(self) -> None:
        latency = self.latency
        for _ in range(self._substeps):
            physics_step(self.model, self.data, latency)

    def fall_reason(self) -> str | None:
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            return "state diverged (non-finite)"
        rec = getattr(self, "_rec", None)
        error = float(np.abs(rec["tracking_error"]).max()) if rec else 0.0
        if not error <= MAX_TRACKING_ERROR_RAD:
            return (f"tracking diverged (error {error:.3g} rad beyond "
                    f"{MAX_TRACKING_ERROR_RAD:.3g} rad)")
        return None

    def metrics(self, series: dict[str, np.ndarray]) -> dict[str, float]:
        err = series["tracking_error"]
        tau = series["torque"]
        return {
            "rms_tracking_error": float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
            "rms_torque": float(np.sqrt(np.mean(tau**2))) if tau.size else math.nan,
        }


def build(config: ArmConfig, controller: str, seed: int) -> ArmRobot:
    return ArmRobot(config, controller, seed)
