"""The RL environments, PPO training, and the rl controller (smoke: a few thousand samples)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3")

import resadapt.rl  # noqa: E402  (registers the environments)
from resadapt.config import apply_overrides  # noqa: E402
from resadapt.errors import ConfigError, ResadaptError  # noqa: E402
from resadapt.experiments.run import RunRequest, execute  # noqa: E402
from resadapt.rl.train import train  # noqa: E402
from resadapt.robots import get_robot  # noqa: E402
from resadapt.robots.biped.policy import DEFAULT_POLICY, load_policy  # noqa: E402
from resadapt.sim.loop import run_loop  # noqa: E402

SMOKE = {"ppo.n_steps": "512", "ppo.n_epochs": "2", "checkpoint_every": "1024",
         "eval_duration_s": "0.3"}


def plant_run(robot_name, scenario, controller, duration_s):
    spec = get_robot(robot_name)
    config = apply_overrides(spec.default_config(), dict(spec.scenario(scenario).overrides))
    return run_loop(spec.build(config, controller, 0), duration_s).series


def rollout(env, n, action):
    torques, infos, rewards = [], [], []
    env.reset(seed=0)
    for _ in range(n):
        _, r, term, trunc, info = env.step(action)
        torques.append(info["torque"])
        infos.append(info)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(torques), infos, rewards


# -- RABBIT -------------------------------------------------------------------------------------
def test_rabbit_action_zero_is_the_nominal_controller_bit_for_bit():
    """0.6 s on mass2x (a touchdown at ~0.4 s included): the same torques, every period."""
    env = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="mass2x")
    torques, infos, _ = rollout(env, 600, np.zeros(4))
    assert any(i["impact"] for i in infos)
    nominal = plant_run("biped", "mass2x", "nominal", 0.6)["torque"]
    assert np.array_equal(torques, nominal)


def test_rabbit_reward_uses_vdot_of_consecutive_steps_and_masks_impacts():
    env = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="nominal")
    s = env.unwrapped.settings
    rate = None
    _, info0 = env.reset(seed=0)
    rate = env.unwrapped.controller.qp.clf.rate
    v_prev = info0["V"]
    seen_impact = seen_plain = False
    for _ in range(600):
        _, r, term, trunc, info = env.step(np.zeros(4))
        u2 = float(info["torque"] @ info["torque"])
        assert info["Vdot"] == pytest.approx((info["V"] - v_prev) / 1e-3)
        cost = s.torque_weight * u2
        if info["impact"]:
            seen_impact = True
        else:
            cost += s.clf_weight * max(0.0, info["Vdot"] + rate * info["V"])
            seen_plain = seen_plain or cost > s.torque_weight * u2
        assert r == pytest.approx(s.alive_bonus - min(s.penalty_clip, cost))
        v_prev = info["V"]
    assert seen_impact and seen_plain


def test_rabbit_action_is_scaled_added_and_clipped():
    env = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="nominal", action_scale=200.0)
    env.reset(seed=0)
    c = env.unwrapped.controller
    u_qp = c.u_qp.copy()
    action = np.array([1.0, -1.0, 0.5, 3.0])  # 3 is clipped to 1
    expected = np.clip(u_qp + 200.0 * np.array([1.0, -1.0, 0.5, 1.0]), -150.0, 150.0)
    assert np.any(np.abs(expected) == 150.0)
    np.testing.assert_array_equal(c.apply_action(action), expected)  # right stance
    np.testing.assert_array_equal(c.qp.u_prev, expected)  # the QP's smoothing sees them
    env.reset(seed=0)
    _, _, _, _, info = env.step(action)
    np.testing.assert_array_equal(info["torque"], expected)


def test_rabbit_episode_ends_on_a_fall_or_after_its_walking_steps():
    env = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="mass2x")
    _, infos, rewards = rollout(env, 3000, np.zeros(4))
    assert infos[-1]["fall_reason"] and 900 < len(infos) < 1400  # nominal falls at ~1.1 s
    env = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="nominal", max_walking_steps=1)
    _, infos, _ = rollout(env, 3000, np.zeros(4))
    assert infos[-1]["walking_steps"] == 1 and infos[-1]["fall_reason"] is None


def test_rabbit_no_touchdown_for_max_step_s_is_a_fall():
    """The first touchdown comes at ~0.38 s: a 0.2 s limit ends the episode at 0.2 s."""
    env = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="nominal", max_step_s=0.2)
    _, infos, _ = rollout(env, 1000, np.zeros(4))
    assert len(infos) == 201 and "no touchdown" in infos[-1]["fall_reason"]


def test_rabbit_normalized_observation_is_the_scaled_state():
    from resadapt.robots.biped.policy import OBS_CENTER, OBS_SCALE, observe

    raw = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="mass2x", normalize_obs=False)
    scaled = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="mass2x", normalize_obs=True)
    o_raw, _ = raw.reset(seed=0)
    o_scaled, _ = scaled.reset(seed=0)
    d = raw.unwrapped.robot.data
    np.testing.assert_array_equal(o_raw, observe(d.qpos, d.qvel, 0))
    np.testing.assert_allclose(o_scaled, (o_raw - OBS_CENTER) / OBS_SCALE)


def test_rabbit_backward_motion_is_a_fall():
    env = gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="nominal")
    env.reset(seed=0)
    env.unwrapped.robot.data.qvel[0] = -1.0
    *_, term, _, info = env.step(np.zeros(4))
    assert term and "backwards" in info["fall_reason"]


@pytest.mark.parametrize("key,value", [("action_scale", 0.0), ("penalty_clip", -1.0),
                                       ("max_walking_steps", 0), ("torque_wieght", 1.0),
                                       ("max_step_s", 0.0), ("max_step_s", float("nan"))])
def test_rabbit_bad_settings_raise_config_error(key, value):
    with pytest.raises(ResadaptError):  # ConfigError, UnknownChoiceError for the typo
        gym.make(resadapt.rl.RABBIT_ENV_ID, scenario="mass2x", **{key: value})


# -- A1 -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("residual", [False, True])
def test_a1_action_zero_is_the_qp_force_controller_bit_for_bit(residual):
    env = gym.make(resadapt.rl.A1_ENV_ID, scenario="payload-7kg", residual=residual)
    torques, infos, rewards = rollout(env, 150, np.zeros(12))
    series = plant_run("quadruped", "payload-7kg", "residual" if residual else "nominal", 0.3)
    assert np.array_equal(torques, series["torque"])
    assert all(np.isfinite(rewards)) and infos[-1]["fall_reason"] is None


def test_a1_action_adds_to_the_commanded_torque_within_the_limit():
    env = gym.make(resadapt.rl.A1_ENV_ID, scenario="no-payload", action_scale=50.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.ones(12))
    robot = env.unwrapped.robot
    assert np.all(np.abs(info["torque"]) <= robot.torque_limits)
    assert np.any(info["torque"] == robot.torque_limits)


# -- training and the rl controller ---------------------------------------------------------
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    train("mass2x", 2048, 3, root / "a", SMOKE, stream=None)
    return root


def curve(path):
    with open(path) as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def test_train_writes_policy_curve_and_config(trained):
    out = trained / "a"
    rows = curve(out / "curve.csv")
    assert [int(r["samples"]) for r in rows] == [0, 1024, 2048]
    assert all(float(r["eval_survived_s"]) > 0 for r in rows)
    meta = json.loads((out / "config.json").read_text())
    assert meta["samples_done"] == 2048 and meta["settings"]["ppo"]["n_steps"] == 512
    assert meta["settings"]["ppo"]["learning_rate"] == 3e-4
    assert json.loads((out / "policy.json").read_text())["action_scale"] == 20.0


def test_same_seed_same_result(trained, tmp_path):
    train("mass2x", 2048, 3, tmp_path / "b", SMOKE, stream=None)
    assert curve(trained / "a" / "curve.csv") == curve(tmp_path / "b" / "curve.csv")
    p1, p2 = load_policy(trained / "a" / "policy.zip"), load_policy(tmp_path / "b" / "policy.zip")
    for (w1, b1), (w2, b2) in zip(p1.layers, p2.layers, strict=True):
        assert np.array_equal(w1, w2) and np.array_equal(b1, b2)


def test_a_saved_policy_loads_and_drives_the_rl_controller(trained):
    policy = load_policy(trained / "a" / "policy.zip")
    assert policy.action_scale == 20.0 and policy.action_repeat == 1
    a = policy(np.zeros(13))
    assert a.shape == (4,) and np.all(np.abs(a) <= 1.0)
    outcome = execute(RunRequest(robot="biped", controller="rl", scenario="mass2x",
                                 overrides={"rl.policy": str(trained / "a" / "policy.zip")},
                                 duration_s=0.2))
    c = outcome.robot.controller
    assert outcome.summary["survived_s"] == pytest.approx(0.2)
    np.testing.assert_allclose(c.u, np.clip(c.u_qp + 20.0 * c.action, -150, 150))


def test_the_numpy_policy_is_the_sb3_deterministic_action(trained):
    """The rl controller's numpy forward pass (observation scaling, gSDE's mean) equals
    stable-baselines3's own deterministic prediction."""
    from stable_baselines3 import PPO

    from resadapt.robots.biped.policy import OBS_CENTER, OBS_SCALE

    path = trained / "a" / "policy.zip"
    policy, model = load_policy(path), PPO.load(str(path), device="cpu")
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = OBS_CENTER + OBS_SCALE * rng.normal(size=13)
        expect, _ = model.predict((obs - OBS_CENTER) / OBS_SCALE if policy.normalize_obs
                                  else obs, deterministic=True)
        np.testing.assert_allclose(policy(obs), expect, rtol=1e-5, atol=1e-6)


def test_the_shipped_policy_loads():
    assert DEFAULT_POLICY.is_file()
    policy = load_policy("")
    assert policy.action_scale > 0


def test_train_refuses_a_used_folder_without_resume(trained):
    with pytest.raises(ConfigError, match="--resume"):
        train("mass2x", 2048, 3, trained / "a", SMOKE, stream=None)


def test_bad_policy_path_exits_2_with_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "resadapt", "run", "biped", "--controller", "rl",
         "--set", f"rl.policy={tmp_path / 'nope.zip'}", "--duration", "0.1", "--no-plots",
         "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "no such file" in lines[0]


@pytest.mark.slow
def test_resume_continues_from_the_newest_checkpoint(tmp_path):
    train("mass2x", 1024, 5, tmp_path / "r", SMOKE, stream=None)
    train("mass2x", 3072, 5, tmp_path / "r", SMOKE, resume=True, stream=None)
    rows = curve(tmp_path / "r" / "curve.csv")
    assert [int(r["samples"]) for r in rows] == [0, 1024, 2048, 3072]
    with pytest.raises(ConfigError, match="differ"):
        train("mass2x", 4096, 6, tmp_path / "r", SMOKE, resume=True, stream=None)


def test_diagnose_prints_its_three_parts(capsys):
    from resadapt.rl.diagnose import main

    assert main(["--scenario", "mass2x", "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "1. oracle's correction" in out and "2. constant action" in out
    assert out.count("   alpha ") == 6 and "at the cap" in out
