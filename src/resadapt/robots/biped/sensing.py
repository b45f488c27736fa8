"""RABBIT's sensor noise (``sensor_noise`` key): encoders on the four joints, an IMU on the torso.

At ``sensor_noise = 1`` (a scale on every standard deviation below; 0, the default, reads the
simulator exactly) each 1 kHz reading carries:

- **joint angles**: the quantisation of a 14-bit absolute encoder per joint (2^14 counts per
  turn, the class of the magnetic encoders legged robots use, e.g. AS5047-type 14-bit), step
  2 pi / 2^14 = 3.8e-4 rad, modelled as white noise of the uniform quantiser's standard
  deviation step / sqrt(12) = 1.1e-4 rad;
- **joint velocities**: what a robot without tachometers has, the backward difference of those
  encoder angles over the 1 ms period; its noise is the difference of two angle noises over
  dt (std sqrt(2) 1.1e-4 / 0.001 = 0.16 rad/s, blue: concentrated near the 500 Hz Nyquist
  frequency, which is what the velocity estimate's low-pass is for);
- **torso pitch** (the IMU's attitude estimate): an error of standard deviation 0.003 rad
  (0.17 deg, the A1's orientation noise in ``quadruped/estimator.py``, inside the 0.2-0.5 deg
  dynamic accuracy class of MEMS attitude filters) that is **slow**, a first-order
  Gauss-Markov process of time constant 1 s: an attitude filter integrates the gyro (its
  sample-to-sample change is the gyro noise times dt, ~5e-6 rad) and corrects the drift from
  the accelerometer over about a second, so its error wanders, it does not jump by 0.17 deg
  every millisecond (a white error of that size is no attitude filter's output);
- **torso pitch rate** (the gyro): white 0.005 rad/s, a MEMS gyro at 1 kHz: the Bosch BMI088's
  0.014 deg/s/sqrt(Hz) over its 230 Hz output filter gives 0.014 sqrt(1.22 x 230) = 0.23 deg/s
  = 0.0041 rad/s (Bosch datasheet figures; the MPU-6050 is quoted at 0.05 deg/s total RMS).

The hip position x, z and its velocity carry no noise: the controller's model does not depend
on them (the inertia and bias terms of a planar floating base depend on its angles and angular
rates only), and their one use, the step length at a touchdown for the overspeed limiter, is a
kinematic sum of the same encoders on a real robot. Noise draws from its own stream of the
run's seed (same seed, same readings), apart from the fault stream.
"""

from __future__ import annotations

import math

import numpy as np

from resadapt._compiled import keyed_njit
from resadapt.robots.biped import constants as C
from resadapt.sim.faults import SensorSnapshot

# the files this module's kernels compile in (their disk cache key: resadapt._compiled)
SOURCES = ("robots/biped/sensing.py", "robots/biped/constants.py")
_kernel = keyed_njit(*SOURCES)

# Standard deviations at sensor_noise = 1 (see module).
ENCODER_COUNTS_PER_TURN = 2**14
JOINT_ANGLE_NOISE_RAD = 2 * np.pi / ENCODER_COUNTS_PER_TURN / np.sqrt(12.0)
PITCH_NOISE_RAD = 0.003
PITCH_ERROR_TIME_CONSTANT_S = 1.0
PITCH_RATE_NOISE_RADPS = 0.005

# Second entry of the noise stream's seed sequence (the fault stream uses its own).
NOISE_STREAM = 0x5E5

JOINTS = slice(C.IPITCH + 1, C.NQ)  # the four actuated joints in qpos / qvel


# layout of EncoderImuNoise's state (one array for the compiled read)
_N_SCALE, _N_DT, _N_DECAY, _N_PITCH, _N_ANGLE, _N_LAST, _N_SIZE = 0, 1, 2, 3, 4, 8, 12


@_kernel
def noise_kernel(qpos_in, qvel_in, qpos, qvel, z, st):
    """:meth:`EncoderImuNoise.read` after the draw ``z`` (6 standard normals): ``qpos``,
    ``qvel`` become the inputs plus this reading's noise; ``st`` (``_N_*``) carries the
    encoder errors and the attitude error from reading to reading."""
    for i in range(qpos.shape[0]):
        qpos[i] = qpos_in[i]
    for i in range(qvel.shape[0]):
        qvel[i] = qvel_in[i]
    s = st[_N_SCALE]
    angle = s * JOINT_ANGLE_NOISE_RAD
    for k in range(4):
        st[_N_LAST + k] = st[_N_ANGLE + k]
        st[_N_ANGLE + k] = z[k] * angle
    first = C.IPITCH + 1
    for k in range(4):
        qpos[first + k] += st[_N_ANGLE + k]
    for k in range(4):
        qvel[first + k] += (st[_N_ANGLE + k] - st[_N_LAST + k]) / st[_N_DT]
    phi = st[_N_DECAY]
    st[_N_PITCH] = (phi * st[_N_PITCH]
                    + math.sqrt(1.0 - phi * phi) * s * PITCH_NOISE_RAD * z[4])
    qpos[C.IPITCH] += st[_N_PITCH]
    qvel[C.IPITCH] += s * PITCH_RATE_NOISE_RADPS * z[5]


class EncoderImuNoise:
    """A noisy copy of a reading (``read``); ``reading`` has ``qpos``, ``qvel``, ``time``."""

    def __init__(self, data, scale: float, seed: int, fields: tuple[str, ...],
                 dt: float = C.CONTROL_PERIOD_S):
        self.scale = float(scale)
        self.dt = float(dt)
        self.rng = np.random.default_rng([int(seed), NOISE_STREAM])
        self.reading = SensorSnapshot(data, fields)
        self._draw = np.zeros(6)
        st = self._state = np.zeros(_N_SIZE)
        st[_N_SCALE], st[_N_DT] = self.scale, self.dt
        self._angle_noise = st[_N_ANGLE:_N_LAST]  # this reading's encoder errors [rad]
        self._last_angle_noise = st[_N_LAST:_N_SIZE]
        # the attitude error: AR(1) with the stationary std; starts from a stationary draw
        st[_N_DECAY] = float(np.exp(-self.dt / PITCH_ERROR_TIME_CONSTANT_S))
        st[_N_PITCH] = self.scale * PITCH_NOISE_RAD * float(self.rng.standard_normal())
        self._data = data
        self._data_qpos, self._data_qvel = data.qpos, data.qvel  # MjData makes new views

    def read(self, src) -> SensorSnapshot:
        """``src``'s qpos and qvel with the noise of one reading added."""
        r = self.reading
        if src is self._data:
            qpos, qvel = self._data_qpos, self._data_qvel
        else:
            qpos, qvel = src.qpos, src.qvel
        r.time = src.time
        noise_kernel(qpos, qvel, r.qpos, r.qvel, self.rng.standard_normal(out=self._draw),
                     self._state)
        return r
