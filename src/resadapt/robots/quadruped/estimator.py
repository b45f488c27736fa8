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

Both read the robot's legs through its :class:`~.body.QuadrupedBody` (kinematics, foot
radius); the plant's qpos / qvel hold the 12 leg joints in the controller's order after the
trunk's free joint (the built-in A1 is written so, a file plant is reordered so).
"""

from __future__ import annotations

import math

import numpy as np

from resadapt.errors import ConfigError
from resadapt.learning.step import MovingAverage

from ._jit import kernel
from .body import QuadrupedBody
from .config import ESTIMATOR_ACCEL_NOISE, ESTIMATOR_ODOMETRY_NOISE
from .constants import IJOINT_POS, IJOINT_VEL, IOMEGA, IQUAT, IZ, N_JOINTS
from .kinematics import legs_fk_jac
from .legs import Legs
from .packed import offsets

# Noise standard deviations at sensor_noise = 1 (per 2 ms sample).
ACCEL_NOISE = 0.3  # [m/s^2]
GYRO_NOISE = 0.02  # [rad/s]
ORIENTATION_NOISE = 0.003  # [rad]
JOINT_ANGLE_NOISE = 0.002  # [rad]
JOINT_VELOCITY_NOISE = 0.1  # [rad/s]

# BaseState's buffer (``BaseState.buf``, see :mod:`.packed`): rotation (3, 3), heading from
# body (3, 3), omega_body (3), twist_world (6), q (12), qd (12), foot_body (4, 3),
# foot_world (4, 3), jac (4, 3, 3), accel_world (6), then the yaw [rad] and height [m].
(ST_ROT, ST_HEADING, ST_OMEGA_BODY, ST_TWIST, ST_Q, ST_QD, ST_FOOT_BODY, ST_FOOT_WORLD, ST_JAC,
 ST_ACCEL, ST_YAW, ST_HEIGHT, ST_SIZE) = offsets(9, 9, 3, 6, N_JOINTS, N_JOINTS, 12, 12, 36, 6,
                                                 1, 1)


@kernel
def state_views(buf):
    """The arrays of a :class:`BaseState` from its buffer: (rot, heading_from_body,
    omega_body, twist_world, q, qd, foot_body, foot_world, jac, accel_world)."""
    return (buf[ST_ROT:ST_ROT + 9].reshape((3, 3)),
            buf[ST_HEADING:ST_HEADING + 9].reshape((3, 3)),
            buf[ST_OMEGA_BODY:ST_OMEGA_BODY + 3],
            buf[ST_TWIST:ST_TWIST + 6],
            buf[ST_Q:ST_Q + N_JOINTS],
            buf[ST_QD:ST_QD + N_JOINTS],
            buf[ST_FOOT_BODY:ST_FOOT_BODY + 12].reshape((4, 3)),
            buf[ST_FOOT_WORLD:ST_FOOT_WORLD + 12].reshape((4, 3)),
            buf[ST_JAC:ST_JAC + 36].reshape((4, 3, 3)),
            buf[ST_ACCEL:ST_ACCEL + 6])


@kernel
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


@kernel
def _kinematic_state(quat, omega_body, q, kin, rot, omega_world, foot_body, jac, foot_world,
                     heading):
    """Rotation, world angular velocity, foot kinematics, heading-from-body rotation."""
    quat_to_rot(quat, rot)
    for i in range(3):
        omega_world[i] = (rot[i, 0] * omega_body[0] + rot[i, 1] * omega_body[1]
                          + rot[i, 2] * omega_body[2])
    legs_fk_jac(q, kin, foot_body, jac)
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


@kernel
def _leg_odometry(contact, rot, jac, q, qd, omega_body, foot_body, foot_radius, out_v):
    """Mean over stance legs of the trunk velocity that leg implies; returns the legs used.

    The foot is a sphere that rolls on the ground: the contact point is at rest, the sphere's
    centre moves at ``w_calf x (r z)`` (world z, flat ground), with ``w_calf`` the calf's
    world angular velocity (trunk rate plus the leg's joint rates). So each stance leg gives
    ``v = w_calf x (r z) - R (J qd + w_body x p)``. Without the rolling term the estimate
    reads ``r w_pitch`` low, about 4 cm/s at 0.5 m/s (the calf pitches at ~2 rad/s).
    """
    n = 0
    vb = np.zeros(3)
    roll_x, roll_y = 0.0, 0.0  # the rolling term's world x, y parts, summed over legs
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
        # calf rate in the trunk frame: abduction about x, thigh + calf about Rx(q1) y
        pitch_rate = qd[3 * leg + 1] + qd[3 * leg + 2]
        q1 = q[3 * leg]
        wc0 = w[0] + qd[3 * leg]
        wc1 = w[1] + pitch_rate * math.cos(q1)
        wc2 = w[2] + pitch_rate * math.sin(q1)
        wx = rot[0, 0] * wc0 + rot[0, 1] * wc1 + rot[0, 2] * wc2
        wy = rot[1, 0] * wc0 + rot[1, 1] * wc1 + rot[1, 2] * wc2
        roll_x += foot_radius * wy
        roll_y -= foot_radius * wx
    if n == 0:
        return 0
    for i in range(3):
        out_v[i] = (rot[i, 0] * vb[0] + rot[i, 1] * vb[1] + rot[i, 2] * vb[2]) / n
    out_v[0] += roll_x / n
    out_v[1] += roll_y / n
    return n


@kernel
def _exact_state(qpos, qvel, kin, q, qd, omega_body, twist, rot, foot_body, jac, foot_world,
                 heading):
    """The simulator's state, read exactly: joints, trunk twist, kinematics (``kin``, the
    body's packed leg geometry); returns yaw."""
    for i in range(N_JOINTS):
        q[i] = qpos[IJOINT_POS + i]
        qd[i] = qvel[IJOINT_VEL + i]
    for i in range(3):
        omega_body[i] = qvel[IOMEGA + i]
        twist[i] = qvel[i]
    return _kinematic_state(qpos[IQUAT:IQUAT + 4], omega_body, q, kin, rot, twist[3:],
                            foot_body, jac, foot_world, heading)


@kernel
def exact_state(qpos, qvel, kin, buf):
    """:func:`_exact_state` into a :class:`BaseState` buffer, with yaw and height."""
    rot, heading, omega_body, twist, q, qd, foot_body, foot_world, jac, _ = state_views(buf)
    buf[ST_YAW] = _exact_state(qpos, qvel, kin, q, qd, omega_body, twist, rot, foot_body, jac,
                               foot_world, heading)
    buf[ST_HEIGHT] = qpos[IZ]


# the Kalman kernel's scalar slots: the filter's variance and settings, the last stance-feet
# height (and whether there is one), whether a previous gyro reading exists, the foot radius
# [m] and its compliance [m/N], and how long before the control step's end the IMU is read
# [fraction of the step]
KF_P, KF_ACCEL_VAR, KF_ODO_VAR, KF_DT, KF_GRAVITY, KF_HEIGHT, KF_HAVE_HEIGHT, KF_HAVE_GYRO, \
    KF_FOOT_RADIUS, KF_COMPLIANCE, KF_SENSOR_LAG, KF_SIZE = range(12)


@kernel
def _kalman_state(qpos, qvel, sensordata, acc_adr, gyro_adr, kin, noise, contact, forces, q,
                  qd, omega_body, twist, rot, foot_body, jac, foot_world, heading, quat, kf,
                  filter_v, imu_offset, imu_rot, prev_gyro, prev_acc, accel):
    """Noisy readings, kinematics, the measured trunk acceleration, and the velocity Kalman
    filter's predict and update.

    ``noise`` (33,): standard normals times the noise scale (empty: no noise) for the joint
    angles (12), joint velocities (12), gyro (3), orientation (3, a small body-frame rotation)
    and accelerometer (3). ``acc_adr``, ``gyro_adr``: the sensors' addresses in ``sensordata``;
    ``kin`` describes the legs (the foot radius is a ``KF_*`` slot). ``kf``: the ``KF_*``
    slots. ``imu_offset`` (3,), ``imu_rot`` (3, 3): the IMU site's position in the trunk
    frame [m] and its orientation (trunk from site). ``prev_gyro``, ``prev_acc`` (3,): the
    last gyro reading and world accelerometer reading (overwritten). ``forces`` (12,): the
    stance forces on the feet [N] (world; the controller's last), for the feet's sinking.
    ``accel`` (6,): filled with the trunk origin's world (linear, angular) acceleration over
    the span the readings cover (see below), NaN until a previous reading exists. Returns
    yaw.
    """
    for i in range(N_JOINTS):
        q[i] = qpos[IJOINT_POS + i]
        qd[i] = qvel[IJOINT_VEL + i]
    for i in range(4):
        quat[i] = qpos[IQUAT + i]
    acc = np.empty(3)
    for i in range(3):  # the site's frame to the trunk's
        omega_body[i] = (imu_rot[i, 0] * sensordata[gyro_adr] + imu_rot[i, 1]
                         * sensordata[gyro_adr + 1] + imu_rot[i, 2] * sensordata[gyro_adr + 2])
        acc[i] = (imu_rot[i, 0] * sensordata[acc_adr] + imu_rot[i, 1] * sensordata[acc_adr + 1]
                  + imu_rot[i, 2] * sensordata[acc_adr + 2])
    if noise.shape[0] > 0:
        for i in range(N_JOINTS):
            q[i] += noise[i] * JOINT_ANGLE_NOISE
            qd[i] += noise[12 + i] * JOINT_VELOCITY_NOISE
        for i in range(3):
            omega_body[i] += noise[24 + i] * GYRO_NOISE
        half = 0.5 * ORIENTATION_NOISE
        d0, d1, d2 = noise[27] * half, noise[28] * half, noise[29] * half
        w, x, y, z = quat[0], quat[1], quat[2], quat[3]
        quat[0] = w - x * d0 - y * d1 - z * d2
        quat[1] = x + w * d0 + y * d2 - z * d1
        quat[2] = y + w * d1 + z * d0 - x * d2
        quat[3] = z + w * d2 + x * d1 - y * d0
        for i in range(3):
            acc[i] = acc[i] + noise[30 + i] * ACCEL_NOISE
    yaw = _kinematic_state(quat, omega_body, q, kin, rot, twist[3:], foot_body, jac, foot_world,
                           heading)
    dt = kf[KF_DT]
    # Angular acceleration: d(R w_b)/dt = R dw_b/dt (R' dR/dt = [w_b]x, and w_b x w_b = 0),
    # so the gyro is differenced in the trunk frame, where the orientation's noise does not
    # enter. The backward difference is the mean over the last control step: the interval
    # over which the last input acted.
    alpha_b = np.empty(3)
    have = kf[KF_HAVE_GYRO] != 0.0
    for i in range(3):
        alpha_b[i] = (omega_body[i] - prev_gyro[i]) / dt
        prev_gyro[i] = omega_body[i]
    kf[KF_HAVE_GYRO] = 1.0
    # Linear acceleration of the IMU: the specific force rotated to the world, plus gravity
    # (MuJoCo computes the reading at the start of the control step's last physics step).
    a_world = np.dot(rot, acc)  # numpy's own product (BLAS), as the estimator always had
    a_world[2] -= kf[KF_GRAVITY]
    # The IMU is read a fraction f of a step before the step ends (MuJoCo computes the sensors
    # at the start of the last physics step: f = 1 / substeps), so the gyro's difference spans
    # the last fraction f of the step before last and 1 - f of the last one; the accelerometer's
    # two last readings, each inside its step, weighted alike, span the same. The inputs are
    # paired with the same weights (:func:`imu_input_lag`).
    lag = kf[KF_SENSOR_LAG]
    label = np.empty(3)
    for i in range(3):
        label[i] = (1.0 - lag) * a_world[i] + lag * prev_acc[i]
        prev_acc[i] = a_world[i]
    # The trunk origin's acceleration: a_o = a_imu - alpha x r - w x (w x r), r the IMU's
    # offset (world axes), alpha the gyro's difference (the step's mean; the gyro is read once
    # per control step). Zero terms on the A1, whose IMU sits at the trunk origin.
    w = twist[3:]
    r = np.dot(rot, imu_offset)
    alpha = np.dot(rot, alpha_b)
    wr0 = w[1] * r[2] - w[2] * r[1]
    wr1 = w[2] * r[0] - w[0] * r[2]
    wr2 = w[0] * r[1] - w[1] * r[0]
    lever = np.empty(3)
    lever[0] = (alpha[1] * r[2] - alpha[2] * r[1]) + (w[1] * wr2 - w[2] * wr1)
    lever[1] = (alpha[2] * r[0] - alpha[0] * r[2]) + (w[2] * wr0 - w[0] * wr2)
    lever[2] = (alpha[0] * r[1] - alpha[1] * r[0]) + (w[0] * wr1 - w[1] * wr0)
    for i in range(3):
        a_world[i] -= lever[i]
        accel[i] = label[i] - lever[i] if have else np.nan
        accel[3 + i] = alpha[i] if have else np.nan
    # predict: v += a_o dt, P += accel variance
    for i in range(3):
        filter_v[i] += a_world[i] * dt
    kf[KF_P] += kf[KF_ACCEL_VAR]
    odo = np.empty(3)
    if _leg_odometry(contact, rot, jac, q, qd, omega_body, foot_body, kf[KF_FOOT_RADIUS], odo):
        gain = kf[KF_P] / (kf[KF_P] + kf[KF_ODO_VAR])
        for i in range(3):
            filter_v[i] += gain * (odo[i] - filter_v[i])
        kf[KF_P] *= 1.0 - gain
    # height above flat ground from the stance feet: a foot's centre is its radius above the
    # ground less what it sinks in under its normal force
    n, h = 0, 0.0
    for leg in range(4):
        if contact[leg]:
            n += 1
            sink = kf[KF_COMPLIANCE] * max(forces[3 * leg + 2], 0.0)
            h -= foot_world[leg, 2] + sink
    if n:
        kf[KF_HEIGHT] = h / n + kf[KF_FOOT_RADIUS]
        kf[KF_HAVE_HEIGHT] = 1.0
    return yaw


# KalmanEstimator's buffer (see :mod:`.packed`): the ``KF_*`` slots, the orientation reading
# (4), the filtered velocity (3), the IMU site's offset (3) and rotation (3, 3), the last gyro
# and world accelerometer readings (3 + 3), then the sensors' addresses in sensordata
# (accelerometer, gyro), the noise scale and the output's window [steps].
(KB_KF, KB_QUAT, KB_FILTER_V, KB_IMU_OFFSET, KB_IMU_ROT, KB_PREV_GYRO, KB_PREV_ACC, KB_ACC_ADR,
 KB_GYRO_ADR, KB_NOISE_SCALE, KB_WINDOW, KB_SIZE) = offsets(KF_SIZE, 4, 3, 3, 9, 3, 3, 1, 1, 1,
                                                            1)


@kernel
def kalman_state(qpos, qvel, sensordata, kin, noise, contact, forces, buf, kbuf):
    """:func:`_kalman_state` between a :class:`BaseState` buffer and the estimator's
    (``KB_*``): scales the standard normals ``noise`` by the noise scale first, and sets yaw,
    height (from the stance feet once some were seen, else the simulator's) and, for a
    one-step window, the velocity (the filter's output itself; a longer window is averaged by
    the caller)."""
    rot, heading, omega_body, twist, q, qd, foot_body, foot_world, jac, accel = state_views(buf)
    kf = kbuf[KB_KF:KB_KF + KF_SIZE]
    filter_v = kbuf[KB_FILTER_V:KB_FILTER_V + 3]
    scale = kbuf[KB_NOISE_SCALE]
    for i in range(noise.shape[0]):
        noise[i] *= scale
    buf[ST_YAW] = _kalman_state(
        qpos, qvel, sensordata, int(kbuf[KB_ACC_ADR]), int(kbuf[KB_GYRO_ADR]), kin, noise,
        contact, forces, q, qd, omega_body, twist, rot, foot_body, jac, foot_world, heading,
        kbuf[KB_QUAT:KB_QUAT + 4], kf, filter_v, kbuf[KB_IMU_OFFSET:KB_IMU_OFFSET + 3],
        kbuf[KB_IMU_ROT:KB_IMU_ROT + 9].reshape((3, 3)), kbuf[KB_PREV_GYRO:KB_PREV_GYRO + 3],
        kbuf[KB_PREV_ACC:KB_PREV_ACC + 3], accel)
    buf[ST_HEIGHT] = kf[KF_HEIGHT] if kf[KF_HAVE_HEIGHT] != 0.0 else qpos[IZ]
    if kbuf[KB_WINDOW] == 1.0:
        for i in range(3):
            twist[i] = filter_v[i]


def imu_input_lag(substeps: int) -> float:
    """How far [control periods] the interval the IMU's ``accel_world`` measures lags the last
    control step: MuJoCo computes the sensors at the start of the step's last physics step, so
    the reading spans the last 1 / substeps of the step before last and the rest of the last
    one; the input that drove it is ``(1 - f) u_(t-1) + f u_(t-2)``, f = 1 / substeps (what
    ``ResidualStep(input_lag=f)`` holds)."""
    return 1.0 / int(substeps)


def _buf_scalar(index: int, doc: str) -> property:
    """A float attribute kept in slot ``index`` of the object's ``buf``."""

    def get(self) -> float:
        return float(self.buf[index])

    def put(self, value: float) -> None:
        self.buf[index] = value

    return property(get, put, doc=doc)


class BaseState:
    """What the controller knows of the robot at one control step.

    Arrays are preallocated and filled in place; ``v_world`` and ``omega_world`` are the two
    halves of ``twist_world`` (the velocity whose difference is the measured acceleration).
    ``legs`` names the per-leg rows: ``state.legs.FL.foot_body``. Every array, the yaw and
    the height live in one buffer ``buf`` (offsets ``ST_*``), which the compiled kernels take
    as one argument (:func:`state_views` gives them the same arrays).
    """

    def __init__(self):
        self.buf = np.zeros(ST_SIZE)
        (self.rot,  # world from trunk
         self.heading_from_body,  # Rz(yaw)' R
         self.omega_body,  # [rad/s]
         self.twist_world,  # (v_world [m/s], omega_world [rad/s])
         self.q,  # [rad]
         self.qd,  # [rad/s]
         self.foot_body,  # foot centres relative to the trunk, trunk frame
         self.foot_world,  # same vectors in world axes
         self.jac,  # d foot_body / d q_leg
         # the trunk origin's world (linear [m/s^2], angular [rad/s^2]) acceleration over the
         # last control step as the IMU measures it; NaN when not measured (ground truth: the
         # controller differences the exact twist instead)
         self.accel_world) = state_views(self.buf)
        self.rot[:] = np.eye(3)
        self.heading_from_body[:] = np.eye(3)
        self.accel_world[:] = np.nan
        self.v_world = self.twist_world[:3]  # trunk origin
        self.omega_world = self.twist_world[3:]
        self.legs = Legs(self)

    yaw = _buf_scalar(ST_YAW, "Heading [rad]: the trunk's x axis in the world's horizontal plane.")
    height_m = _buf_scalar(ST_HEIGHT, "Trunk height above the ground [m].")


class GroundTruthEstimator:
    """Reads the simulator's state exactly (the paper's simulation setting)."""

    name = "ground_truth"

    def __init__(self, model, data, body: QuadrupedBody):
        self.data = data
        self.state = BaseState()
        self._kin = body.kinematics
        # views of the readings (their buffers never move), kept to skip the lookups per step
        self._qpos, self._qvel = data.qpos, data.qvel
        self._buf = self.state.buf

    def reset(self) -> None:
        pass

    @property
    def kernel_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(qpos, qvel, kin)``: what :func:`exact_state` reads besides the state's buffer, for
        a compiled caller that runs it itself (the fused step,
        :meth:`~.controller.TrotController.read_exact_state`)."""
        return self._qpos, self._qvel, self._kin

    def update(self, contact, forces=None) -> BaseState:
        exact_state(self._qpos, self._qvel, self._kin, self._buf)
        return self.state


class KalmanEstimator:
    """IMU + leg odometry velocity Kalman filter with noisy sensors (paper IV-C).

    ``accel_variance`` and ``odometry_variance`` [(m/s)^2] are the filter's process variance
    per step and the variance of one step's leg odometry (default: the configuration's
    ``estimator_accel_noise`` times dt, and ``estimator_odometry_noise``, squared);
    ``window`` [steps] the moving average of its output; ``foot_compliance`` [m/N] how far a
    foot sinks into the ground per newton of normal force (the height's correction);
    ``sensor_lag`` how long before the control step ends the IMU was read [fraction of the
    step] (the plant's: 1 / substeps). ``state.accel_world`` is the measured acceleration
    (accelerometer and differenced gyro at the IMU site ``imu``, corrected to the trunk
    origin).
    """

    name = "kalman"

    def __init__(self, model, data, body: QuadrupedBody, dt: float,
                 rng: np.random.Generator, noise_scale: float = 1.0, window: int = 1,
                 accel_variance: float | None = None, odometry_variance: float | None = None,
                 gravity: float = 9.81, foot_compliance: float = 0.0, sensor_lag: float = 0.5):
        import mujoco

        self.model, self.data = model, data
        self._kin = body.kinematics
        self._foot_radius = float(body.foot_radius)
        self._qpos, self._qvel, self._sensordata = data.qpos, data.qvel, data.sensordata
        self.dt = float(dt)
        self.rng = rng
        self.noise_scale = float(noise_scale)
        self.state = BaseState()
        if accel_variance is None:  # the configuration's defaults
            accel_variance = (ESTIMATOR_ACCEL_NOISE * self.dt) ** 2
        if odometry_variance is None:
            odometry_variance = ESTIMATOR_ODOMETRY_NOISE ** 2
        self.accel_variance = float(accel_variance)
        self.odometry_variance = float(odometry_variance)
        self.gravity = float(gravity)
        acc = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "imu_acc")
        gyro = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "imu_gyro")
        self._buf = self.state.buf
        kb = self._kbuf = np.zeros(KB_SIZE)
        kb[KB_ACC_ADR], kb[KB_GYRO_ADR] = model.sensor_adr[acc], model.sensor_adr[gyro]
        kb[KB_NOISE_SCALE] = self.noise_scale
        site = int(model.sensor_objid[acc])
        trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        if int(model.site_bodyid[site]) != trunk:
            raise ConfigError("the kalman estimator needs the IMU site on the trunk body")
        # the IMU site's pose in the trunk frame
        self.imu_offset = kb[KB_IMU_OFFSET:KB_IMU_OFFSET + 3]
        self.imu_offset[:] = model.site_pos[site]
        imu_rot = np.zeros(9)
        mujoco.mju_quat2Mat(imu_rot, np.array(model.site_quat[site], dtype=float))
        self.imu_rot = kb[KB_IMU_ROT:KB_IMU_ROT + 9].reshape(3, 3)
        self.imu_rot[:] = imu_rot.reshape(3, 3)
        self.filter_v = kb[KB_FILTER_V:KB_FILTER_V + 3]
        self._kf = kb[KB_KF:KB_KF + KF_SIZE]
        self.foot_compliance = float(foot_compliance)
        if not 0.0 <= sensor_lag <= 1.0:
            raise ConfigError(f"sensor_lag must be a fraction of a step in [0, 1], got "
                              f"{sensor_lag!r}")
        self.sensor_lag = float(sensor_lag)
        # The run starts standing still: the velocity is known, so the filter's variance starts
        # at one step's process variance. (A large one would trust the first steps' odometry
        # fully, while a heavy payload's sag makes the feet slide.)
        self._kf[[KF_P, KF_ACCEL_VAR, KF_ODO_VAR, KF_DT, KF_GRAVITY, KF_FOOT_RADIUS,
                  KF_COMPLIANCE, KF_SENSOR_LAG]] = (
            self.accel_variance, self.accel_variance, self.odometry_variance, self.dt,
            self.gravity, self._foot_radius, self.foot_compliance, self.sensor_lag)
        self._no_forces = np.zeros(12)
        self.average = MovingAverage(3, window)
        # a one-step average is the filter's output itself, copied by the kernel
        kb[KB_WINDOW] = self.average.window
        self._average = None if self.average.window == 1 else self.average
        self._noise = np.zeros(33 if self.noise_scale > 0 else 0)

    @property
    def filter_p(self) -> float:
        """The filter's velocity variance [m^2/s^2] per axis."""
        return float(self._kf[KF_P])

    def reset(self) -> None:
        self.filter_v[:] = 0.0
        self._kf[KF_HAVE_GYRO] = 0.0

    def update(self, contact, forces=None) -> BaseState:
        """This step's state; ``forces`` (12,) [N]: the last stance forces on the feet (world),
        for the feet's sinking (None: no sinking)."""
        noise = self._noise
        if forces is None:
            forces = self._no_forces
        if noise.shape[0]:
            self.rng.standard_normal(out=noise)  # scaled in the kernel
        kalman_state(self._qpos, self._qvel, self._sensordata, self._kin, noise, contact, forces,
                     self._buf, self._kbuf)
        if self._average is not None:
            self.state.v_world[:] = self._average.push(self.filter_v)
        return self.state
