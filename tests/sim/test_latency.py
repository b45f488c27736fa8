"""Sensor and actuation latency (``delay.*``): exact delays of readings and commands, the zero
delay leaves a run bit for bit as it was, bad delays are refused, and every robot has them."""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.robots import get_robot
from resadapt.sim.latency import DelayConfig, DelayLine, whole_steps
from resadapt.sim.loop import run_loop

# a pendulum driven by its motor: its state changes every physics step
PENDULUM = """<mujoco><option timestep="0.0005"/><worldbody>
<body name="link"><joint name="hinge" type="hinge" axis="0 1 0"/>
<geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/></body></worldbody>
<actuator><motor joint="hinge"/></actuator></mujoco>"""


def _pendulum():
    model = mujoco.MjModel.from_xml_string(PENDULUM)
    data = mujoco.MjData(model)
    data.qpos[0] = 0.3
    mujoco.mj_forward(model, data)
    return model, data


@pytest.mark.parametrize("steps", [1, 3, 4])
def test_a_delayed_reading_is_the_true_reading_d_earlier(steps):
    model, data = _pendulum()
    dt = model.opt.timestep
    line = DelayLine(DelayConfig(sensor=steps * dt), data, ("qpos", "qvel"), 1, dt)
    truth = [(data.time, data.qpos.copy(), data.qvel.copy())]
    for k in range(40):  # a control period of 2 physics steps
        if k % 2 == 0:
            reading = line.read(data)
            j = len(truth) - 1 - steps
            t0, q0, qd0 = truth[max(j, 0)]  # before the run: the initial state
            assert reading.time == pytest.approx(t0)
            np.testing.assert_array_equal(reading.qpos, q0)
            np.testing.assert_array_equal(reading.qvel, qd0)
            line.issue(np.array([np.sin(k)]), data)
        line.before_step(data)
        mujoco.mj_step(model, data)
        line.after_step(data)
        truth.append((data.time, data.qpos.copy(), data.qvel.copy()))


@pytest.mark.parametrize("steps", [1, 2, 5])
def test_a_command_reaches_the_plant_d_after_it_is_issued(steps):
    model, data = _pendulum()
    dt = model.opt.timestep
    line = DelayLine(DelayConfig(actuation=steps * dt), data, ("qpos",), 1, dt)
    issued = {}  # physics step -> command issued before it
    applied = []
    for k in range(30):
        if k % 3 == 0:  # a control period of 3 physics steps
            issued[k] = float(k + 1)
            line.issue(np.array([k + 1.0]), data)
        line.before_step(data)
        applied.append(float(data.ctrl[0]))
        mujoco.mj_step(model, data)
        line.after_step(data)
    for k, value in enumerate(applied):
        due = [i for i in issued if i + steps <= k]
        assert value == (issued[max(due)] if due else 0.0), k


def test_zero_delay_is_bit_identical_to_no_delay_line():
    """A delay line of 0 and 0 forced into a robot changes nothing in its series."""
    spec = get_robot("arm")
    config = spec.default_config()
    plain = spec.build(config, "residual", 0)
    lined = spec.build(config, "residual", 0)
    lined.latency = DelayLine(DelayConfig(), lined.data, ("qpos", "qvel"), lined.model.nu,
                              lined.model.opt.timestep)
    a = run_loop(plain, 0.3).series
    b = run_loop(lined, 0.3).series
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.parametrize("robot", ["arm", "biped", "quadruped", "go2"])
def test_every_robot_has_the_delays_and_zero_builds_no_line(robot):
    spec = get_robot(robot)
    config = apply_overrides(spec.default_config(), {"delay.sensor": "0", "delay.actuation": "0"})
    assert spec.build(config, "nominal", 0).latency is None
    config = apply_overrides(spec.default_config(),
                             {"delay.sensor": "0.002", "delay.actuation": "0.001",
                              "delay.match_input": "true"})
    built = spec.build(config, "residual", 0)
    assert built.latency.sensor_steps * built.model.opt.timestep == pytest.approx(0.002)
    # a residual learned in groups of rows (the quadrupeds' roll row): every group's pairing
    for step in getattr(built.residual, "steps", (built.residual,)):
        assert step.input_lag == pytest.approx(0.003 / built.control_period_s)
    result = run_loop(built, 0.05)
    assert result.n_steps == round(0.05 / built.control_period_s)


def test_quadruped_estimator_reads_the_plant_one_period_ago():
    spec = get_robot("quadruped")
    config = apply_overrides(spec.default_config(), {"delay.sensor": "0.002"})
    robot = spec.build(config, "nominal", 0)
    past = []
    for _ in range(20):
        past.append(robot.data.qvel.copy())
        robot.control()
        if len(past) > 1:  # the 2 ms control period is the delay
            np.testing.assert_array_equal(robot.latency.reading.qvel, past[-2])
        robot.advance()


@pytest.mark.parametrize("value", ["-0.001", "nan", "inf", "2"])
@pytest.mark.parametrize("key", ["delay.sensor", "delay.actuation"])
def test_bad_delays_are_config_errors(key, value):
    with pytest.raises(ConfigError, match=key):
        apply_overrides(get_robot("biped").default_config(), {key: value})


def test_a_delay_between_physics_steps_is_refused_with_the_nearest_ones():
    assert whole_steps(0.002, 0.0005, "delay.sensor") == 4
    with pytest.raises(ConfigError, match=r"use 0\.001 or 0\.0015"):
        whole_steps(0.0012, 0.0005, "delay.sensor")


@pytest.mark.parametrize("setting,fragment", [
    ("delay.sensor=-0.002", "bad value -0.002 for delay.sensor"),
    ("delay.actuation=nan", "for delay.actuation"),
    ("delay.actuation=inf", "bad value inf for delay.actuation"),
    ("delay.sensor=0.0015", "delays are whole physics steps of 0.001 s"),
])
def test_cli_bad_delay_exits_2_with_one_line(setting, fragment, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "resadapt", "run", "arm", "--duration", "0.01",
                           "--set", setting], capture_output=True, text=True, cwd=tmp_path,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and fragment in lines[0], proc.stderr


def test_the_label_pairing_default_per_robot():
    """The biped and the arm pair a delayed label with the input of its interval; the
    quadrupeds with the last input (measured: docs/results/latency.md)."""
    lags = {}
    for robot in ("arm", "biped", "quadruped"):
        spec = get_robot(robot)
        config = apply_overrides(spec.default_config(), {"delay.sensor": "0.002"})
        built = spec.build(config, "residual", 0)
        steps = getattr(built.residual, "steps", (built.residual,))  # every group of rows
        assert len(steps) == (2 if robot == "quadruped" else 1)
        (lags[robot],) = {step.input_lag * built.control_period_s for step in steps}
    assert lags == pytest.approx({"arm": 0.002, "biped": 0.002, "quadruped": 0.0})
