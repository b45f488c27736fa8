"""``python -m resadapt.rl.diagnose [--scenario mass2x]``: what a policy on top of the CLF-QP
has to learn on a biped scenario, measured without any learning (docs/results/rl.md).

1. The oracle's correction: each period, the difference between the torque of the oracle
   (the CLF-QP with the plant's model, a shadow controller fed the same readings, stance
   and last input) and the nominal CLF-QP's at the same state (stance order), applied as
   the action (the environment clips it at ``env.action_scale``). Its size says how much of
   it the bound cuts off; the run's survival, whether the bound suffices.
2. A constant action: ``alpha`` times a fixed stance-order torque (default: the rounded mean
   of the oracle's correction), survival and reward along ``alpha`` = 0 .. 1: whether the
   return rises smoothly towards the correction (a gradient to follow) or jumps.
3. The reward's penalty ``w_u |u|^2 + w_v max(0, Vdot + c V)`` per period, uncapped, for
   action 0 (the nominal controller) and the constant correction: its median and the
   fraction of periods at the cap ``env.penalty_clip``: a capped penalty carries no
   information about the tracking.

The environment's settings are the defaults unless ``--set env.KEY=V`` is given.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from resadapt.rl.rabbit_env import RabbitCLFQPEnv
from resadapt.robots.biped.controller import BipedController, oracle_model

STANCE_JOINTS = ("stance hip", "stance knee", "swing hip", "swing knee")


def _env(scenario: str, sets: dict, duration_s: float) -> RabbitCLFQPEnv:
    return RabbitCLFQPEnv(scenario, settings={**sets, "max_walking_steps": 10**6,
                                              "max_episode_s": duration_s})


def oracle_correction(scenario: str, sets: dict, duration_s: float
                      ) -> tuple[np.ndarray, float, int]:
    """Roll the environment with the action that turns the nominal QP's torque into the
    oracle's (clipped at the action bound by the environment): the per-period corrections
    [N m] (stance order, before the clip), survival [s], steps."""
    env = _env(scenario, sets, duration_s)
    env.reset(seed=0)
    c, r = env.controller, env.robot
    shadow = BipedController(env.biped, env.gait, model=oracle_model(env.biped))
    scale = env.settings.action_scale
    impacts, rows, n = 0, [], 0
    while True:
        if r.n_impacts != impacts:  # the shadow follows the stance and the step's outputs
            impacts = r.n_impacts
            shadow.stance = c.stance
            shadow.outputs.alpha[:] = c.outputs.alpha
        shadow.qp.u_prev[:] = c.qp.u_prev
        shadow.update(r.data.qpos.copy(), r.data.qvel.copy())
        d = shadow.u - c.u_qp
        rows.append(d)
        _, _, term, trunc, info = env.step(d / scale)
        n += 1
        if term or trunc:
            return np.array(rows), n * env.dt, info["walking_steps"]


def constant_action(scenario: str, sets: dict, torque: np.ndarray, alpha: float,
                    duration_s: float) -> dict:
    env = _env(scenario, sets, duration_s)
    env.reset(seed=0)
    action = alpha * torque / env.settings.action_scale
    total, n, info = 0.0, 0, {}
    while True:
        _, reward, term, trunc, info = env.step(action)
        total += reward
        n += 1
        if term or trunc:
            break
    return {"survived_s": n * env.dt, "steps": info["walking_steps"],
            "fall": info["fall_reason"], "mean_reward": total / n}


def penalties(scenario: str, sets: dict, action: np.ndarray, duration_s: float
              ) -> tuple[np.ndarray, float]:
    """The uncapped per-period penalty (impact periods: the torque term only), and the cap."""
    env = _env(scenario, sets, duration_s)
    s = env.settings
    cap = s.penalty_clip
    env = _env(scenario, {**sets, "penalty_clip": 1e300}, duration_s)
    env.reset(seed=0)
    out = []
    while True:
        _, reward, term, trunc, _ = env.step(action)
        if term:
            break
        out.append(s.alive_bonus - reward)
        if trunc:
            break
    return np.array(out), cap


def main(argv: list[str] | None = None) -> int:
    from resadapt.config import parse_set_arguments

    ap = argparse.ArgumentParser(prog="python -m resadapt.rl.diagnose", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="mass2x")
    ap.add_argument("--duration", type=float, default=20.0, help="each run [s]")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="env.KEY=V")
    args = ap.parse_args(argv)
    sets = {k.removeprefix("env."): v for k, v in parse_set_arguments(args.sets).items()}
    np.set_printoptions(precision=2, suppress=True)
    sc, T = args.scenario, args.duration
    scale = _env(sc, sets, 1.0).settings.action_scale

    d, survived, steps = oracle_correction(sc, sets, T)
    print(f"1. oracle's correction on {sc} ({', '.join(STANCE_JOINTS)}):")
    print(f"   mean {d.mean(0)} N m, rms {np.sqrt((d ** 2).mean(0))} N m, "
          f"99th percentile |d| {np.percentile(np.abs(d), 99, axis=0)} N m")
    big = np.abs(d).max(1)
    print(f"   periods with a |d| above {scale:g} N m (env.action_scale): "
          f"{100 * np.mean(big > scale):.1f} %; above 2x: {100 * np.mean(big > 2 * scale):.1f} %")
    print(f"   as the action (clipped at {scale:g} N m): survived {survived:.2f} s of {T:g}, "
          f"{steps} steps")

    torque = np.round(d.mean(0))
    print(f"2. constant action alpha x {torque} N m:")
    for alpha in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0):
        r = constant_action(sc, sets, torque, alpha, T)
        print(f"   alpha {alpha:.1f}: survived {r['survived_s']:.2f} s, {r['steps']} steps, "
              f"mean reward per period {r['mean_reward']:.3f}"
              + (f" ({r['fall']})" if r["fall"] else ""))

    print("3. penalty per period, uncapped:")
    for name, action in (("action 0 (nominal)", np.zeros(4)),
                         ("the constant action", torque / scale)):
        p, cap = penalties(sc, sets, action, min(T, 4.0))
        print(f"   {name}: {p.size} periods, median {np.median(p):.3g}, 90th percentile "
              f"{np.percentile(p, 90):.3g}, at the cap {cap:g}: {100 * np.mean(p >= cap):.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
