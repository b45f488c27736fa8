"""``resadapt train rl``: PPO (stable-baselines3, CPU torch) on ``resadapt/RabbitCLFQP-v0``.

Writes into ``--out``:

- ``policy.zip`` (the PPO model after the last update) and ``policy.json`` (the command
  that trains it, its action scale and repeat, observation layout and scaling, scenario,
  samples): what ``--set rl.policy=DIR/policy.zip`` loads;
- ``curve.csv``: one row per checkpoint: ``samples`` (plant transitions so far),
  ``episodes``, ``mean_return`` (of the training episodes ended since the last checkpoint;
  stochastic policy), ``eval_survived_s`` and ``walked`` (the checkpoint's deterministic
  policy run on the plant with ``resadapt run``'s loop for ``eval_duration_s``: walked = no
  fall and no stall), ``eval_fall_reason``, ``wall_s``;
- ``config.json``: the resolved settings, scenario, seed, samples, library versions;
- ``checkpoints/ckpt_<samples>.zip`` (+ ``.json``): every checkpoint, which ``--resume``
  continues from (the newest).

Checkpoints fall at rollout boundaries (PPO updates once per ``ppo.n_steps`` samples), the
first at 0 samples (the initial policy, whose mean action is near 0: the nominal controller
plus a small torque), the last after the final update; ``--samples`` is rounded up to whole
rollouts. A resumed run starts a new episode and a new random stream at its checkpoint, so
it is not bit-identical to an uninterrupted one; the same seed without resuming is.
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from resadapt.config import apply_overrides, to_dict
from resadapt.errors import ConfigError
from resadapt.experiments.artifacts import write_json
from resadapt.rl.settings import TrainConfig
from resadapt.robots.biped.policy import OBSERVATION, metadata_path

CURVE_FIELDS = ("samples", "episodes", "mean_return", "eval_survived_s", "walked",
                "eval_fall_reason", "wall_s")
MAX_SAMPLES = 10_000_000


def resolve_train_config(sets: dict[str, Any] | None) -> TrainConfig:
    return apply_overrides(TrainConfig(), sets or {})


def train_command_line(scenario: str, samples: int, seed: int,
                       sets: dict[str, Any] | None) -> str:
    """The ``resadapt train rl`` command that trains this policy (``--out`` left to the user)."""
    extra = "".join(f" --set {k}={v}" for k, v in (sets or {}).items())
    return f"resadapt train rl --scenario {scenario} --samples {samples} --seed {seed}{extra}"


def write_policy(model, path: Path, config: TrainConfig, scenario: str, samples: int,
                 seed: int, sets: dict[str, Any] | None = None) -> Path:
    """Save ``model`` at ``path`` (a .zip) with its metadata beside it (``sets``: the
    command's ``--set`` keys, written into the command that reproduces it)."""
    model.save(str(path))
    write_json(metadata_path(path), {
        "action_scale": config.env.action_scale,
        "action_repeat": config.env.action_repeat,
        "normalize_obs": config.env.normalize_obs,
        "observation": OBSERVATION,
        "scenario": scenario,
        "samples": int(samples),
        "seed": int(seed),
        "command": train_command_line(scenario, samples, seed, sets),
    })
    return path


def evaluate(policy_path: Path, scenario: str, duration_s: float) -> dict[str, Any]:
    """The policy at ``policy_path`` as the ``rl`` controller, one deterministic run of
    ``duration_s`` on ``scenario`` (``resadapt run``'s loop): survived, fell, walked."""
    from resadapt.experiments.run import RunRequest, execute

    outcome = execute(RunRequest(robot="biped", controller="rl", scenario=scenario,
                                 overrides={"rl.policy": str(policy_path)},
                                 duration_s=duration_s))
    s = outcome.summary
    return {"survived_s": s["survived_s"], "fell": s["fell"], "fall_reason": s["fall_reason"],
            "walked": not s["fell"] and not s["stalled"], "summary": s}


def _checkpoints(out: Path) -> list[tuple[int, Path]]:
    found = []
    for p in (out / "checkpoints").glob("ckpt_*.zip"):
        try:
            found.append((int(p.stem.split("_", 1)[1]), p))
        except ValueError:
            continue
    return sorted(found)


def _read_curve(path: Path, up_to: int) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open() as f:
        return [row for row in csv.DictReader(f) if int(row["samples"]) <= up_to]


def train(scenario: str, samples: int, seed: int, out: Path, sets: dict[str, Any] | None = None,
          resume: bool = False, stream: TextIO | None = sys.stderr) -> dict[str, Any]:
    """Train (see module); returns the config.json contents. ``stream`` None: silent."""
    import torch

    from resadapt.robots.biped import SPEC

    config = resolve_train_config(sets)
    SPEC.scenario(scenario)  # an unknown scenario fails before anything is written
    if not (1 <= samples <= MAX_SAMPLES):
        raise ConfigError(f"bad --samples {samples!r}; expected an integer in "
                          f"[1, {MAX_SAMPLES}]")
    if seed < 0:
        raise ConfigError(f"bad --seed {seed!r}; expected an integer >= 0")
    out = Path(out)
    done = _checkpoints(out) if resume else []
    if not resume and out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out} exists and is not empty; pick a new --out or continue it "
                          "with --resume")
    if resume and (out / "config.json").is_file():
        earlier = json.loads((out / "config.json").read_text())
        if earlier.get("scenario") != scenario or earlier.get("seed") != seed or \
                earlier.get("settings") != to_dict(config):
            raise ConfigError(f"--resume of {out}: its scenario, seed or settings differ "
                              "from this command's (see its config.json)")
    torch.set_num_threads(1)  # the machine's cores are shared; a 64-unit MLP gains nothing
    import stable_baselines3
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor

    from resadapt.rl.rabbit_env import RabbitCLFQPEnv

    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    meta = {
        "command": "train rl", "scenario": scenario, "samples": samples, "seed": seed,
        "settings": to_dict(config),
        "versions": {"stable_baselines3": stable_baselines3.__version__,
                     "torch": torch.__version__},
    }
    write_json(out / "config.json", meta)
    env = Monitor(RabbitCLFQPEnv(scenario, settings=config.env))
    p = config.ppo
    if done:
        start, ckpt = done[-1]
        model = PPO.load(str(ckpt), env=env, device="cpu")
        model.set_random_seed(seed + start)
        rows = _read_curve(out / "curve.csv", start)
    else:
        start = 0
        if resume and stream is not None:  # say so: a typo in --out would silently restart
            print(f"train rl: --resume: no checkpoint in {out}; training from the start",
                  file=stream)
        model = PPO(
            "MlpPolicy", env, learning_rate=p.learning_rate, n_steps=p.n_steps,
            batch_size=p.batch_size, n_epochs=p.n_epochs, gamma=p.gamma,
            gae_lambda=p.gae_lambda, clip_range=p.clip_range, ent_coef=p.ent_coef,
            use_sde=p.use_sde, sde_sample_freq=p.sde_sample_freq,
            policy_kwargs={"net_arch": [p.hidden, p.hidden], "log_std_init": p.log_std_init,
                           "activation_fn": torch.nn.Tanh},
            seed=seed, device="cpu", verbose=0,
        )
        rows = []
    curve_path = out / "curve.csv"
    t0 = time.perf_counter()
    wall_before = float(rows[-1]["wall_s"]) if rows else 0.0

    def write_curve() -> None:
        tmp = curve_path.with_suffix(".tmp")
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, CURVE_FIELDS)
            w.writeheader()
            w.writerows(rows)
        tmp.replace(curve_path)

    def checkpoint(n: int, returns: list[float]) -> None:
        path = write_policy(model, out / "checkpoints" / f"ckpt_{n}.zip", config, scenario, n,
                            seed, sets)
        ev = evaluate(path, scenario, config.eval_duration_s)
        mean_return = sum(returns) / len(returns) if returns else float("nan")
        wall = wall_before + time.perf_counter() - t0
        rows.append({"samples": n, "episodes": len(returns),
                     "mean_return": f"{mean_return:.6g}",
                     "eval_survived_s": f"{ev['survived_s']:.3f}", "walked": int(ev["walked"]),
                     "eval_fall_reason": ev["fall_reason"] or "", "wall_s": f"{wall:.1f}"})
        write_curve()
        if stream is not None:
            verdict = "WALKED" if ev["walked"] else (
                f"fell at {ev['survived_s']:.2f} s" if ev["fell"] else "stalled")
            print(f"train rl {scenario} seed {seed}: {n}/{total} samples, "
                  f"{len(returns)} episodes, mean return {mean_return:.4g}, "
                  f"eval {verdict}, {wall:.0f} s", file=stream, flush=True)

    n_steps = p.n_steps
    total = -(-samples // n_steps) * n_steps  # whole rollouts

    class Checkpoints(BaseCallback):
        def __init__(self):
            super().__init__()
            self.returns: list[float] = []
            self.last = start

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", ()):
                if "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
            return True

        def _on_rollout_start(self) -> None:
            n = self.model.num_timesteps
            if n >= self.last + config.checkpoint_every:
                checkpoint(n, self.returns)
                self.returns = []
                self.last = n

    if start == 0:
        checkpoint(0, [])
    callback = Checkpoints()
    if start < total:
        model.learn(total_timesteps=total - start, callback=callback,
                    reset_num_timesteps=False, progress_bar=False)
        n = model.num_timesteps
        if n > callback.last:
            checkpoint(n, callback.returns)
    final = out / "checkpoints" / f"ckpt_{model.num_timesteps}.zip"
    shutil.copyfile(final, out / "policy.zip")
    shutil.copyfile(metadata_path(final), metadata_path(out / "policy.zip"))
    meta["samples_done"] = int(model.num_timesteps)
    first = next((int(r["samples"]) for r in rows if int(r["walked"])), None)
    meta["first_walking_checkpoint"] = first
    write_json(out / "config.json", meta)
    return meta


def train_command(args) -> int:
    from resadapt.config import parse_set_arguments

    meta = train(args.scenario, args.samples, args.seed, args.out,
                 parse_set_arguments(args.sets), resume=args.resume,
                 stream=None if args.quiet else sys.stderr)
    if not args.quiet:
        first = meta["first_walking_checkpoint"]
        print(f"train rl {args.scenario} seed {args.seed}: {meta['samples_done']} samples; "
              + (f"first checkpoint walking {meta['settings']['eval_duration_s']:g} s: "
                 f"{first} samples" if first is not None else "no checkpoint walked")
              + f"; -> {args.out / 'policy.zip'}")
    return 0
