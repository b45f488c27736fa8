"""The biped's sensor noise (``sensor_noise``): seeded, scaled, on the sensed joints only."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.robots import get_robot
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.sensing import (
    JOINT_ANGLE_NOISE_RAD,
    PITCH_ERROR_TIME_CONSTANT_S,
    PITCH_NOISE_RAD,
    PITCH_RATE_NOISE_RADPS,
)
from resadapt.sim.loop import run_loop


def _robot(seed=0, **overrides):
    spec = get_robot("biped")
    config = apply_overrides(spec.default_config(), {k: str(v) for k, v in overrides.items()})
    return spec.build(config, "residual", seed)


def _summary(robot, duration=0.1):
    result = run_loop(robot, duration)
    return {**robot.metrics(result.series), "survived": result.survived_s}


def test_same_seed_same_summary_other_seed_other_readings():
    a = _summary(_robot(0, sensor_noise=1))
    b = _summary(_robot(0, sensor_noise=1))
    c = _summary(_robot(1, sensor_noise=1))
    clean = _summary(_robot(0))
    assert a == b
    assert a != c and a != clean


@pytest.mark.parametrize("scale", [1.0, 3.0])
def test_noise_levels_and_what_carries_none(scale):
    robot = _robot(0, sensor_noise=scale)
    noise = robot.noise
    errors_q, errors_qd = [], []
    for _ in range(400):
        reading = noise.read(robot.data)
        errors_q.append(reading.qpos - robot.data.qpos)
        errors_qd.append(reading.qvel - robot.data.qvel)
    eq, eqd = np.array(errors_q), np.array(errors_qd)
    np.testing.assert_array_equal(eq[:, :C.IPITCH], 0.0)  # hip x, z: not sensed with noise
    np.testing.assert_array_equal(eqd[:, :C.IPITCH], 0.0)
    joints = eq[:, C.IPITCH + 1:]
    assert joints.std() == pytest.approx(scale * JOINT_ANGLE_NOISE_RAD, rel=0.1)
    # the attitude error wanders slowly: its step change is the AR(1) innovation
    phi = np.exp(-C.CONTROL_PERIOD_S / PITCH_ERROR_TIME_CONSTANT_S)
    step_change = np.diff(eq[:, C.IPITCH]).std()
    assert step_change == pytest.approx(scale * PITCH_NOISE_RAD * np.sqrt(1 - phi * phi),
                                        rel=0.15)
    # the gyro's rate error is white, of its stated level
    rate = eqd[:, C.IPITCH]
    assert rate.std() == pytest.approx(scale * PITCH_RATE_NOISE_RADPS, rel=0.15)
    assert abs(np.corrcoef(rate[1:], rate[:-1])[0, 1]) < 0.15
    # encoder velocities are the difference of the angle errors over the period
    np.testing.assert_allclose(eqd[1:, C.IPITCH + 1:],
                               np.diff(joints, axis=0) / C.CONTROL_PERIOD_S, rtol=1e-9, atol=1e-9)


def test_zero_noise_builds_nothing():
    assert _robot(0).noise is None


def test_the_pitch_error_has_the_stated_standard_deviation_over_a_long_run():
    robot = _robot(3, sensor_noise=1)
    errors = [robot.noise.read(robot.data).qpos[C.IPITCH] - robot.data.qpos[C.IPITCH]
              for _ in range(60000)]  # 60 time constants
    assert np.std(errors) == pytest.approx(PITCH_NOISE_RAD, rel=0.25)


def test_the_span_acceleration_is_the_mean_acceleration_and_restarts():
    from resadapt.robots.biped.controller import SpanAcceleration

    span = SpanAcceleration(5, dt=0.001)
    accel = np.array([1.0, -2.0, 3.0, 0.5])
    ready = [span.update(accel * 0.001 * k) for k in range(8)]
    assert ready == [False] * 5 + [True] * 3
    np.testing.assert_allclose(span.ydd, accel)
    span.restart()
    assert not span.update(accel)
    assert not span.update(np.array([np.nan, 0, 0, 0]))


def test_auto_accel_window_is_one_without_noise():
    from resadapt.robots.biped.controller import NOISY_ACCEL_WINDOW

    assert _robot(0).controller.span is None
    assert _robot(0).residual.label_average == 1
    noisy = _robot(0, sensor_noise=1)
    assert noisy.controller.span.n == NOISY_ACCEL_WINDOW
    assert _robot(0, sensor_noise=1, accel_window=1).controller.span is None


def test_the_velocity_observer_is_on_only_with_noise():
    from resadapt.robots.biped.controller import NOISY_OBSERVER_HZ

    assert _robot(0).controller.observer is None
    observer = _robot(0, sensor_noise=1).controller.observer
    w = 2 * np.pi * NOISY_OBSERVER_HZ
    assert observer.gain_d == pytest.approx(w**3 * C.CONTROL_PERIOD_S)
    assert _robot(0, sensor_noise=1, velocity_observer_hz=0).controller.observer is None
    assert _robot(0, velocity_observer_hz=20).controller.observer is not None


@pytest.mark.parametrize("bad", ["-0.5", "500", "nan"])
def test_a_bad_observer_bandwidth_is_refused(bad):
    from resadapt.errors import ConfigError

    spec = get_robot("biped")
    with pytest.raises(ConfigError, match="velocity_observer_hz"):
        apply_overrides(spec.default_config(), {"velocity_observer_hz": bad})


def test_the_observer_tracks_dy_without_lag_and_removes_the_quantisation_noise():
    """y = 0.1 sin(2 pi 2 t) per output (a swing's size and pace) read with the encoders'
    noise, the model's acceleration known but 20 % wrong: the observed dy has a fraction of
    the differenced dy's error."""
    from resadapt.robots.biped.controller import OutputObserver

    dt, rng = C.CONTROL_PERIOD_S, np.random.default_rng(0)
    obs = OutputObserver(40.0, dt)
    t = np.arange(2000) * dt
    phase = np.array([0.0, 0.5, 1.0, 1.5])
    w = 2 * np.pi * 2.0
    noise = JOINT_ANGLE_NOISE_RAD * rng.standard_normal((t.size, 4))
    y = 0.1 * np.sin(w * t[:, None] + phase) + noise
    dy_true = 0.1 * w * np.cos(w * t[:, None] + phase)
    accel = -0.1 * w * w * np.sin(w * t[:, None] + phase)
    observed, differenced = [], []
    for k in range(1, t.size):
        dy_meas = (y[k] - y[k - 1]) / dt
        observed.append(obs.update(y[k], dy_meas, True).copy() - dy_true[k])
        differenced.append(dy_meas - dy_true[k])
        obs.hold(np.eye(4), 0.8 * accel[k], np.zeros(4))  # a u + b with u = 0: b = 0.8 ydd
    err_obs = np.sqrt(np.mean(np.square(observed[200:])))
    err_diff = np.sqrt(np.mean(np.square(differenced[200:])))
    assert err_obs < 0.25 * err_diff
