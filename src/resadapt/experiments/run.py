"""One run: resolve the config, build the robot, run the loop, summarise, write the folder.

The summary answers in one line what a user asks of a run: did the robot walk, and how well.
"""

from __future__ import annotations

import math
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from resadapt.config import apply_overrides, parse_set_arguments, to_dict
from resadapt.errors import ConfigError
from resadapt.experiments.artifacts import fresh_dir, write_json, write_series
from resadapt.robots import ROBOT_NAMES, get_robot
from resadapt.sim.loop import CapturedWarnings, LoopResult, run_loop

# Sane limits, checked before anything is built: the series of an hour of simulated time at
# 1 kHz already fill gigabytes, a run shorter than 10 ms has no step to summarise, and a
# learner window of more than 10^5 samples (the paper's is 100) is a typo that would try to
# allocate its buffer all the same. Seeds are what numpy's SeedSequence takes.
MIN_DURATION_S = 0.01
MAX_DURATION_S = 3600.0
MAX_LEARNER_WINDOW = 100_000
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class RunRequest:
    robot: str
    controller: str = "residual"
    scenario: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    duration_s: float | None = None
    seed: int = 0


def add_request_arguments(parser, controller_help: str, set_example: str) -> None:
    """The options that name one run, the same in every verb that runs one (``resadapt run``,
    ``resadapt diagnose``): robot, ``--controller``, ``--scenario``, ``--set``, ``--duration``,
    ``--seed``, ``--robot-spec``; :func:`request_from_arguments` turns them into a
    :class:`RunRequest`."""
    parser.add_argument("robot", nargs="?", choices=ROBOT_NAMES,
                        help="a built-in robot (or give --robot-spec)")
    parser.add_argument("--robot-spec", type=Path, default=None, metavar="FILE",
                        help="a quadruped from a TOML spec file (model file, leg and foot "
                             "names, gait height; docs/extending.md) instead of a built-in "
                             "robot")
    # Each robot names its own controllers (RobotSpec.controllers); the request is checked
    # against them before anything is built, so no global choices here.
    parser.add_argument("--controller", default="residual", help=controller_help)
    parser.add_argument("--scenario", default=None,
                        help="named scenario (see `resadapt scenarios`); default: the robot's")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help=f"override a config key (repeatable), e.g. {set_example}")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated seconds; default: the scenario's or the robot's length")
    parser.add_argument("--seed", type=int, default=0, help="seed of noise and faults")


def request_from_arguments(args) -> RunRequest:
    """The :class:`RunRequest` that the options of :func:`add_request_arguments` name; a
    ``--robot-spec`` robot is registered for this process (and ``args.robot`` set to it)."""
    if args.robot_spec is not None:
        from resadapt.robots import register_robot
        from resadapt.robots.quadruped.spec_file import load_robot_spec

        if args.robot is not None:
            raise ConfigError(f"give a robot ({args.robot}) or --robot-spec, not both")
        args.robot = register_robot(load_robot_spec(args.robot_spec)).name
    elif args.robot is None:
        raise ConfigError(f"name a robot ({', '.join(ROBOT_NAMES)}) or give --robot-spec FILE")
    return RunRequest(robot=args.robot, controller=args.controller, scenario=args.scenario,
                      overrides=parse_set_arguments(args.sets), duration_s=args.duration,
                      seed=args.seed)


@dataclass
class RunOutcome:
    summary: dict[str, Any]
    series: dict[str, np.ndarray]
    config: Any
    robot: Any
    loop: LoopResult


def resolve(request: RunRequest):
    """(spec, scenario, config, duration) for ``request``; raises on any bad name or value."""
    spec = get_robot(request.robot)
    spec.check_controller(request.controller)
    scenario = spec.scenario(request.scenario)
    merged = {**scenario.overrides, **request.overrides}
    config = apply_overrides(spec.default_config(), merged)
    duration = request.duration_s
    if duration is None:
        duration = scenario.duration_s or spec.default_duration_s
    if not (MIN_DURATION_S <= duration <= MAX_DURATION_S):  # also refuses NaN
        raise ConfigError(f"bad duration {duration!r}; expected seconds in "
                          f"[{MIN_DURATION_S:g}, {MAX_DURATION_S:g}]")
    seed = request.seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not (
            0 <= seed <= MAX_SEED):
        raise ConfigError(f"bad seed {seed!r}; expected an integer in [0, 2^63 - 1]")
    _check_learner(config)
    _check_unused_learner_keys(merged, config)
    return spec, scenario, config, float(duration)


# Learner keys that only one method reads: set for the other, they would be silently ignored.
METHOD_KEYS = {"learner.forgetting": "rls", "learner.window": "window",
               "learner.excitation_floor": "window", "learner.warm_start": "window"}


def _check_unused_learner_keys(overrides, config: Any) -> None:
    method = getattr(getattr(config, "learner", None), "method", None)
    if method is None:
        return
    for key in overrides:
        wanted = METHOD_KEYS.get(key)
        if wanted is not None and wanted != method:
            raise ConfigError(f"{key} is a setting of learner.method={wanted}, but this run "
                              f"learns with learner.method={method}; set learner.method="
                              f"{wanted} or drop {key}")


def _check_learner(config: Any) -> None:
    """The learner's window, which sizes a buffer allocated when the robot is built."""
    learner = getattr(config, "learner", None)
    window = getattr(learner, "window", None)
    if window is None or getattr(learner, "method", "window") != "window":
        return
    if not (1 <= window <= MAX_LEARNER_WINDOW):
        raise ConfigError(f"bad value {window!r} for learner.window; expected an integer in "
                          f"[1, {MAX_LEARNER_WINDOW}]")


def execute(request: RunRequest, on_step=None, on_build=None) -> RunOutcome:
    """Run ``request`` in memory (nothing written).

    ``on_step(i)`` is called after every control step; ``on_build(robot)`` once, with the built
    robot, before the first step (e.g. to attach a video renderer to ``robot.model``).
    """
    spec, scenario, config, duration = resolve(request)
    with CapturedWarnings() as warnings:
        robot = build_robot(spec, config, request)
        if on_build is not None:
            on_build(robot)
        loop = run_loop(robot, duration, on_step=on_step, warnings=warnings)
    metrics = robot.metrics(loop.series)
    steps_us = loop.control_step_us
    summary = {
        "robot": spec.name,
        "controller": request.controller,
        "scenario": scenario.name,
        "overrides": dict(request.overrides),
        "seed": request.seed,
        "duration_s": duration,
        "survived_s": round(loop.survived_s, 6),
        "fell": loop.fell,
        "fall_reason": loop.fall_reason,
        "metrics": {k: _round(v) for k, v in metrics.items()},
        "timing": {
            "wall_s": round(loop.wall_s, 4),
            "realtime_factor": round(loop.realtime_factor, 3),
            "control_step_us_median": (round(float(np.median(steps_us)), 2)
                                       if steps_us.size else None),
            "control_step_us_p99": (round(float(np.percentile(steps_us, 99)), 2)
                                    if steps_us.size else None),
        },
        "qp_failures": int(robot.qp_failures),
        "rejected_samples": int(robot.rejected_samples),
        "sensor_faults": int(robot.sensor_faults),
        "sim_warnings": warnings.summary(),
        **trust_summary(loop.series),
    }
    # A robot that stays up but stops walking (RobotSpec's robots may say when) is its own
    # outcome beside a fall, so that no table calls it walking.
    stalled_at = getattr(robot, "stalled_at", None)
    stall = stalled_at(loop.series) if stalled_at is not None else None
    summary["stalled"] = stall is not None
    summary["stalled_at_s"] = None if stall is None else round(float(stall), 6)
    overridden = scenario_overridden(scenario.overrides, request.overrides)
    if overridden:  # the scenario's name alone would describe another run
        summary["scenario_overridden"] = overridden
    breakdown = robot.timing_breakdown_us()
    if breakdown:  # only for robots run with ``profile=true``
        summary["timing"]["breakdown_us"] = breakdown
    return RunOutcome(summary, loop.series, config, robot, loop)


TRUST_FIELDS = ("min_excitation", "mean_innovation", "gated_fraction", "shrunk_fraction")


def trust_summary(series: dict[str, np.ndarray]) -> dict[str, float | None]:
    """The residual step's trust channels in four numbers (None without a residual):

    ``min_excitation``: the least sigma_min of the window's centred covariates over the steps
    whose correction was a fit (learner units); ``mean_innovation``: the mean |label -
    prediction| over the labelled samples; ``gated_fraction``: the share of labelled samples
    the innovation test kept out of the window; ``shrunk_fraction``: the share of control
    steps whose model had a direction floored for lack of excitation.
    """
    if "residual_gate" not in series:
        return dict.fromkeys(TRUST_FIELDS)
    excitation = series["residual_excitation"]
    innovation = series["residual_innovation"]
    gate = series["residual_gate"]
    labelled = np.isfinite(innovation)
    fit = np.isfinite(excitation)
    out = {
        "min_excitation": float(excitation[fit].min()) if fit.any() else None,
        "mean_innovation": float(innovation[labelled].mean()) if labelled.any() else None,
        "gated_fraction": (float(np.count_nonzero(gate[labelled] == 2) / labelled.sum())
                           if labelled.any() else None),
        "shrunk_fraction": float(np.count_nonzero(gate == 1) / gate.size) if gate.size else None,
    }
    return {k: _round(v) for k, v in out.items()}


def scenario_overridden(scenario_sets, request_sets) -> list[str]:
    """The scenario's keys that the request's ``--set`` items replace (``payload`` replaces
    ``payload.mass`` and the other way round), in the scenario's order."""
    def overlap(a: str, b: str) -> bool:
        return a == b or a.startswith(b + ".") or b.startswith(a + ".")

    return [k for k in scenario_sets if any(overlap(k, r) for r in request_sets)]


def build_robot(spec, config, request: RunRequest):
    """``spec.build``; a config that passed every check and still cannot be built (MuJoCo
    refuses the model, a matrix is singular) is the caller's setting, so ConfigError. Other
    exceptions are bugs and keep their traceback."""
    from resadapt.errors import ResadaptError

    try:
        return spec.build(config, request.controller, request.seed)
    except ResadaptError:
        raise
    except (ValueError, ArithmeticError) as exc:  # MuJoCo's compiler, singular matrices
        detail = " ".join(str(exc).split()) or type(exc).__name__
        settings = ", ".join(f"{k}={v}" for k, v in request.overrides.items()) or "defaults"
        raise ConfigError(f"cannot build {spec.name} with {settings}: {detail[:200]}") from exc


def _round(value: Any) -> Any:
    if isinstance(value, float) and math.isfinite(value):
        return float(f"{value:.6g}")
    return value


def default_run_dir(request: RunRequest, scenario_name: str, root: Path = Path("runs")) -> Path:
    return fresh_dir(root, f"{request.robot}-{request.controller}-{scenario_name}-s{request.seed}")


def save_run(outcome: RunOutcome, request: RunRequest, out_dir: Path) -> Path:
    """Write config.json, series.npz and summary.json (each atomically) into ``out_dir``.

    summary.json is written last: its presence marks a complete run folder.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(
        out_dir / "config.json",
        {
            "robot": request.robot,
            "controller": request.controller,
            "scenario": outcome.summary["scenario"],
            "overrides": dict(request.overrides),
            "seed": request.seed,
            "duration_s": outcome.summary["duration_s"],
            "config": to_dict(outcome.config),
            "python": platform.python_version(),
        },
    )
    write_series(out_dir / "series.npz", outcome.series)
    write_json(out_dir / "summary.json", outcome.summary)
    return out_dir
