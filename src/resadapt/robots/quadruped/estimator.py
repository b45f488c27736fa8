"""Trunk state for the controller: exact (``ground_truth``) or from noisy sensors (``kalman``).

Both estimators fill the same :class:`BaseState` (preallocated arrays, world frame unless the
name says ``_body``). The Kalman estimator follows the public A1 baseline (motion_imitation's
``COMVelocityEstimator``), which the paper tuned for hardware:

- sensors: IMU orientation (truth + small rotation noise), gyro, accelerometer (specific force
  in the IMU frame), joint encoders (angle and velocity), all with Gaussian noise scaled by
  ``sensor_noise``;
- process: ``v <- v + (R a_imu - g) dt`` with variance ``accel_variance`` per step;
- measurement: leg odometry averaged over the scheduled stance feet,
  ``v = -R (J_i qd_i + w_body x p_i)``, variance ``odometry_variance``;
- output: a moving average of the filtered velocity over ``window`` steps (paper: 60 on the
  robot, down from 120; IMU variance 5x the encoder variance).

Height comes from the stance feet (flat ground): ``h = mean_i(-(R p_i)_z) + foot_radius``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from resadapt.learning.step import MovingAverage

from .constants import (
    FOOT_RADIUS_M,
    IZ,
    QPOS_JOINTS,
    QPOS_TRUNK_QUAT,
    QVEL_JOINTS,
    QVEL_TRUNK_ANGULAR,
    QVEL_TRUNK_LINEAR,
)
from .kinematics import legs_fk_jac

# Noise standard deviations at sensor_noise = 1 (per 2 ms sample).
ACCEL_NOISE = 0.3  # [m/s^2]
GYRO_NOISE = 0.02  # [rad/s]
ORIENTATION_NOISE = 0.003  # [rad]
JOINT_ANGLE_NOISE = 0.002  # [rad]
JOINT_VELOCITY_NOISE = 0.1  # [rad/s]


@njit(cache=True)
def quat_to_rot(q, out):
    """Rotation matrix (world from body) of the unit quaternion (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w * n, x * n, y * n, z * n
    out[0, 0] = 1 - 2 * (y * y + z * z)
    out[0, 1] = 2 * (x * y - w * z)
    out[0, 2] = 2 * (x * z + w * y)
    out[1, 0] = 2 * (x * y + w * z)
    out[1, 1] = 1 - 2 * (x * x + z * z)
    out[1, 2] = 2 * (y * z - w * x)
    out[2, 0] = 2 * (x * z - w * y)
    out[2, 1] = 2 * (y * z + w * x)
    out[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _kinematic_state(quat, omega_body, q, rot, omega_world, foot_body, jac, foot_world,
                     heading):
    """Rotation, world angular velocity, foot kinematics, heading-from-body rotation."""
    quat_to_rot(quat, rot)
    for i in range(3):
        omega_world[i] = (rot[i, 0] * omega_body[0] + rot[i, 1] * omega_body[1]
                          + rot[i, 2] * omega_body[2])
    legs_fk_jac(q, foot_body, jac)
    for leg in range(4):
        for i in range(3):
            foot_world[leg, i] = (rot[i, 0] * foot_body[leg, 0] + rot[i, 1] * foot_body[leg, 1]
                                  + rot[i, 2] * foot_body[leg, 2])
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    cy, sy = math.cos(yaw), math.sin(yaw)
    # heading from body = Rz(yaw)' R
    for j in range(3):
        heading[0, j] = cy * rot[0, j] + sy * rot[1, j]
        heading[1, j] = -sy * rot[0, j] + cy * rot[1, j]
        heading[2, j] = rot[2, j]
    return yaw


@njit(cache=True)
def _leg_odometry(contact, rot, jac, qd, omega_body, foot_body, out_v):
    """Mean over stance legs of -R (J qd + w x p); returns the number of legs used."""
    n = 0
    vb = np.zeros(3)
    for leg in range(4):
        if not contact[leg]:
            continue
        n += 1
        w, p = omega_body, foot_body[leg]
        cx = w[1] * p[2] - w[2] * p[1]
        cy = w[2] * p[0] - w[0] * p[2]
        cz = w[0] * p[1] - w[1] * p[0]
        for i in range(3):
            s = jac[leg, i, 0] * qd[3 * leg] + jac[leg, i, 1] * qd[3 * leg + 1] \
                + jac[leg, i, 2] * qd[3 * leg + 2]
            vb[i] -= s
        vb[0] -= cx
        vb[1] -= cy
        vb[2] -= cz
    if n == 0:
        return 0
    for i in range(3):
        out_v[i] = (rot[i, 0] * vb[0] + rot[i, 1] * vb[1] + rot[i, 2] * vb[2]) / n
    return n


class BaseState:
    """What the controller knows of the robot at one control step."""

    def __init__(self):
        self.rot = np.eye(3)  # world from trunk
        self.heading_from_body = np.eye(3)  # Rz(yaw)' R
        self.yaw = 0.0
        self.omega_body = np.zeros(3)  # [rad/s]
        self.omega_world = np.zeros(3)  # [rad/s]
        self.v_world = np.zeros(3)  # trunk origin [m/s]
        self.height_m = 0.0
        self.q = np.zeros(12)
        self.qd = np.zeros(12)
        self.foot_body = np.zeros((4, 3))  # foot centres relative to the trunk, trunk frame
        self.foot_world = np.zeros((4, 3))  # same vectors in world axes
        self.jac = np.zeros((4, 3, 3))  # d foot_body / d q_leg


class GroundTruthEstimator:
    """Reads the simulator's state exactly (the paper's simulation setting)."""

    name = "ground_truth"

    def __init__(self, model, data):
        self.data = data
        self.state = BaseState()

    def reset(self) -> None:
        pass

    def update(self, contact) -> BaseState:
        d, st = self.data, self.state
        qpos, qvel = d.qpos, d.qvel
        st.q[:] = qpos[QPOS_JOINTS]
        st.qd[:] = qvel[QVEL_JOINTS]
        st.omega_body[:] = qvel[QVEL_TRUNK_ANGULAR]
        st.yaw = _kinematic_state(qpos[QPOS_TRUNK_QUAT], st.omega_body, st.q, st.rot,
                                  st.omega_world, st.foot_body, st.jac, st.foot_world,
                                  st.heading_from_body)
        st.v_world[:] = qvel[QVEL_TRUNK_LINEAR]
        st.height_m = float(qpos[IZ])
        return st


class KalmanEstimator:
    """IMU + leg odometry velocity Kalman filter with noisy sensors (paper IV-C)."""

    name = "kalman"

    def __init__(self, model, data, dt: float, rng: np.random.Generator, noise_scale: float = 1.0,
                 window: int = 60, accel_variance: float = 0.5, odometry_variance: float = 0.1,
                 gravity: float = 9.81):
        import mujoco

        self.model, self.data = model, data
        self.dt = float(dt)
        self.rng = rng
        self.noise_scale = float(noise_scale)
        self.state = BaseState()
        self.accel_variance = float(accel_variance)
        self.odometry_variance = float(odometry_variance)
        self.gravity = np.array([0.0, 0.0, -gravity])
        acc = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "imu_acc")
        gyro = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "imu_gyro")
        self._acc_adr = int(model.sensor_adr[acc])
        self._gyro_adr = int(model.sensor_adr[gyro])
        self.filter_v = np.zeros(3)
        self.filter_p = 0.1  # scalar: the three axes are decoupled and identical
        self.average = MovingAverage(3, window)
        self._quat = np.zeros(4)
        self._odo = np.zeros(3)
        self._acc_world = np.zeros(3)
        self._h_last = None

    def reset(self) -> None:
        self.filter_v[:] = 0.0

    def update(self, contact) -> BaseState:
        d, st = self.data, self.state
        s = self.noise_scale
        # Sensors.
        st.q[:] = d.qpos[QPOS_JOINTS]
        st.qd[:] = d.qvel[QVEL_JOINTS]
        gyro = d.sensordata[self._gyro_adr: self._gyro_adr + 3]
        acc = d.sensordata[self._acc_adr: self._acc_adr + 3]
        self._quat[:] = d.qpos[QPOS_TRUNK_QUAT]
        st.omega_body[:] = gyro
        if s > 0:
            noise = self.rng.normal(0.0, 1.0, 33) * s
            st.q += noise[:12] * JOINT_ANGLE_NOISE
            st.qd += noise[12:24] * JOINT_VELOCITY_NOISE
            st.omega_body += noise[24:27] * GYRO_NOISE
            dq = noise[27:30] * (0.5 * ORIENTATION_NOISE)  # small rotation, body frame
            w, x, y, z = self._quat
            self._quat[0] = w - x * dq[0] - y * dq[1] - z * dq[2]
            self._quat[1] = x + w * dq[0] + y * dq[2] - z * dq[1]
            self._quat[2] = y + w * dq[1] + z * dq[0] - x * dq[2]
            self._quat[3] = z + w * dq[2] + x * dq[1] - y * dq[0]
            acc = acc + noise[30:33] * ACCEL_NOISE
        st.yaw = _kinematic_state(self._quat, st.omega_body, st.q, st.rot, st.omega_world,
                                  st.foot_body, st.jac, st.foot_world, st.heading_from_body)
        # Kalman filter on the trunk's world velocity (isotropic, so P is a scalar).
        self._acc_world[:] = st.rot @ acc
        self._acc_world += self.gravity
        self.filter_v += self._acc_world * self.dt
        self.filter_p += self.accel_variance
        if _leg_odometry(contact, st.rot, st.jac, st.qd, st.omega_body, st.foot_body,
                         self._odo):
            gain = self.filter_p / (self.filter_p + self.odometry_variance)
            self.filter_v += gain * (self._odo - self.filter_v)
            self.filter_p *= 1.0 - gain
        st.v_world[:] = self.average.push(self.filter_v)
        # Height above flat ground from the stance feet.
        n, h = 0, 0.0
        for leg in range(4):
            if contact[leg]:
                n += 1
                h -= st.foot_world[leg, 2]
        if n:
            self._h_last = h / n + FOOT_RADIUS_M
        st.height_m = self._h_last if self._h_last is not None else float(d.qpos[IZ])
        return st
