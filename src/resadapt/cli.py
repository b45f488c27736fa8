"""Command line: ``resadapt run|scenarios|sweep|suite|report|bench|demo|diagnose|train``.

Misuse (unknown robot, scenario or key, bad value) exits with status 2 and one line naming the
problem and the valid choices, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from resadapt.errors import ConfigError, ResadaptError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, status 2
        if "required: command" in message:
            message = f"missing command; valid: {', '.join(COMMANDS)}"
        self.exit(EXIT_USAGE, f"resadapt: error: {message}\n")


class _HelpFormatter(argparse.HelpFormatter):
    """Appends "(default: X)" to an option's help when X says something (not None, False or
    an empty list) and the help text does not already give its default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text or not action.option_strings or default is argparse.SUPPRESS
                or default is None or default is False or default == []):
            return text
        return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"


def _build_parser() -> argparse.ArgumentParser:
    from resadapt import __version__
    from resadapt.experiments.demo import DEMO_DURATION_S, DEMO_ROBOT, DEMO_SCENARIO
    from resadapt.experiments.run import add_request_arguments
    from resadapt.robots import ROBOT_NAMES

    p = _Parser(prog="resadapt", description=__doc__.splitlines()[0],
                formatter_class=_HelpFormatter)
    p.add_argument("--version", action="version", version=f"resadapt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help_text, description=help_text,
                              formatter_class=_HelpFormatter)

    r = command("run", "run one robot/controller/scenario")
    add_request_arguments(r, controller_help="the robot's controller (see `resadapt scenarios "
                                             "ROBOT`)", set_example="payload.mass=10")
    r.add_argument("--out", type=Path, default=None, help="run folder (default runs/<name>)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON (last line)")
    r.add_argument("--video", action="store_true", help="render an MP4 (needs MUJOCO_GL=egl)")
    r.add_argument("--no-plots", action="store_true", help="skip the run's plots")
    r.add_argument("--quiet", action="store_true",
                   help="print nothing but errors (and the JSON summary with --json)")

    s = command("scenarios", "named scenarios, controllers and every settable key")
    s.add_argument("robot", nargs="?", choices=ROBOT_NAMES, help="default: every robot")
    s.add_argument("--robot-spec", type=Path, default=None, metavar="FILE",
                   help="the robot of a TOML spec file (as `resadapt run --robot-spec FILE`)")

    from resadapt.experiments.sweep.executors import add_executor_arguments

    w = command("sweep", "run a grid of cells from a TOML spec")
    w.add_argument("spec", type=Path, help="the sweep spec (TOML)")
    add_executor_arguments(w)
    w.add_argument("--out", type=Path, default=None,
                   help="sweep folder; an existing one is resumed (default runs/sweep-<name>)")
    w.add_argument("--quiet", action="store_true",
                   help="one log line per finished cell (stderr) instead of the redrawn "
                        "progress bar: for CI logs and files")

    from resadapt.experiments.suite.command import add_arguments as suite_arguments

    suite_arguments(command("suite", "the benchmark suite: every registered controller on the "
                                     "same cases and seeds, and its leaderboard"))

    rep = command("report", "plots and a Markdown report from a run or sweep folder")
    rep.add_argument("path", type=Path, help="a run or sweep folder")

    b = command("bench", "performance figures, as ratios measured in one run")
    b.add_argument("--json", action="store_true", help="print the figures as JSON")
    b.add_argument("--quick", action="store_true", help="fewer repeats (for smoke tests)")

    d = command("demo", "the main job: baseline vs residual, written to runs/")
    d.add_argument("--robot", default=None, help=f"default: {DEMO_ROBOT}")
    d.add_argument("--scenario", default=None,
                   help=f"default: {DEMO_SCENARIO} ({DEMO_ROBOT}), the robot's default otherwise")
    d.add_argument("--out", type=Path, default=None, help="demo folder (default runs/demo-<time>)")
    d.add_argument("--duration", type=float, default=None,
                   help=f"[s]; default: {DEMO_DURATION_S:g} ({DEMO_ROBOT}), the scenario's or "
                        "robot's default otherwise")
    d.add_argument("--no-video", action="store_true", help="skip the videos")

    from resadapt.experiments.diagnose import add_arguments as diagnose_arguments

    diagnose_arguments(command("diagnose", "one run with the residual step's internals "
                                           "recorded every control step"))
    t = command("train", "train a policy (rl: PPO on the biped with the CLF-QP inside; "
                         "needs the rl extra)")
    t.add_argument("method", choices=("rl",), help="what to train")
    t.add_argument("--scenario", default="mass2x", help="the biped plant to train on")
    t.add_argument("--samples", type=int, default=20000,
                   help="plant transitions (control periods), rounded up to whole rollouts")
    t.add_argument("--seed", type=int, default=0, help="seed of the policy and its sampling")
    t.add_argument("--out", type=Path, required=True, help="training folder")
    t.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a training key (repeatable), e.g. ppo.learning_rate=1e-4; "
                        "keys: docs/rl.md")
    t.add_argument("--resume", action="store_true",
                   help="continue --out from its newest checkpoint")
    t.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def _cmd_run(args) -> int:
    from resadapt.experiments.artifacts import RUN_FILES, check_out_dir, dumps, staged_dir
    from resadapt.experiments.run import (
        default_run_dir,
        execute,
        request_from_arguments,
        resolve,
        save_run,
    )

    request = request_from_arguments(args)
    _, scenario, _, _ = resolve(request)  # validate before any work
    out_dir = args.out or default_run_dir(request, scenario.name)
    check_out_dir(out_dir, reuse=RUN_FILES)  # before any simulation
    outcome = execute(request)
    # Everything goes into a staging folder that replaces out_dir in one rename: a kill at any
    # point leaves the complete old run or the complete new one.
    with staged_dir(out_dir) as stage:
        save_run(outcome, request, stage)
        if not args.no_plots:
            from resadapt.experiments.plots import plot_run

            plot_run(stage, outcome.series, outcome.summary)
        if args.video:
            from resadapt.experiments.video import render_run_video

            message = render_run_video(request, stage)
            if message and not args.quiet:
                print(message.replace(str(stage), str(out_dir)), file=sys.stderr)
    s = outcome.summary
    if not args.quiet:
        from resadapt.robots import get_robot

        status = (f"FELL at {s['survived_s']:.2f} s ({s['fall_reason']})" if s["fell"]
                  else f"STALLED at {s['stalled_at_s']:.2f} s" if s.get("stalled")
                  else get_robot(args.robot).verdict)
        if s.get("scenario_overridden"):
            status += (f" (scenario {s['scenario']}'s {', '.join(s['scenario_overridden'])} "
                       "replaced by --set)")
        metrics = ", ".join(f"{k}={v}" for k, v in s["metrics"].items())
        print(f"{s['robot']} {s['controller']} {s['scenario']}: {status} "
              f"{s['survived_s']:.2f}/{s['duration_s']:.2f} s; {metrics}; "
              f"rtf {s['timing']['realtime_factor']}; -> {out_dir}")
    if args.json:
        print(dumps(s))
    return 0


def _cmd_scenarios(args) -> int:
    from resadapt.config import leaf_keys, settable_keys
    from resadapt.robots import ROBOT_NAMES, get_robot

    names = [args.robot] if args.robot else list(ROBOT_NAMES)
    if args.robot_spec is not None:
        from resadapt.robots import register_robot
        from resadapt.robots.quadruped.spec_file import load_robot_spec

        if args.robot is not None:
            raise ConfigError(f"give a robot ({args.robot}) or --robot-spec, not both")
        names = [register_robot(load_robot_spec(args.robot_spec)).name]
    for name in names:
        spec = get_robot(name)
        print(f"{name}: {spec.description}")
        print(f"  controllers (--controller): {', '.join(spec.controllers)}")
        print("  scenarios:")
        width = max(26, *(len(name) + 2 for name in spec.scenarios))
        for sc in spec.scenarios.values():
            default = " (default)" if sc.name == spec.default_scenario else ""
            sets = " ".join(f"{k}={v}" for k, v in sc.overrides.items())
            print(f"    {sc.name:<{width}}{sc.description}{default}"
                  + (f"  [{sets}]" if sets else ""))
        print("  keys (--set KEY=VALUE):")
        config = spec.default_config()
        leaves = {k: (_set_text(v), h) for k, v, h in leaf_keys(config)}
        for key in settable_keys(config):
            if key in leaves:
                value, help_text = leaves[key]
            else:  # a group settable as a whole: say which one field that sets
                target = f"{key}.{_scalar_field(config, key)}"
                value, help_text = f"= {target}", f"sets {target} only"
            line = f"    {key:<32}{value:<22}"
            if len(value) >= 22:  # a long default gets its own line; the help goes below
                line = f"    {key:<32}{value}\n    {'':<54}"
            print(line + help_text)
        print()
    return 0


def _set_text(value) -> str:
    """A default as it would be typed after ``--set KEY=``: ``0.6,0.8``, not ``(0.6, 0.8)``."""
    if isinstance(value, tuple):
        return ",".join(":".join(f"{x:g}" for x in v) if isinstance(v, tuple) else
                        (f"{v:g}" if isinstance(v, float) else str(v)) for v in value) or "(empty)"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value).lower() if isinstance(value, bool) else str(value)


def _scalar_field(config, key: str) -> str:
    node = config
    for part in key.split("."):
        node = getattr(node, part)
    return type(node).SCALAR_FIELD


def _cmd_sweep(args) -> int:
    from resadapt.experiments.sweep import run_sweep_command

    return run_sweep_command(args)


def _cmd_suite(args) -> int:
    from resadapt.experiments.suite.command import suite_command

    return suite_command(args)


def _cmd_report(args) -> int:
    from resadapt.experiments.report import report_command

    return report_command(args.path)


def _cmd_bench(args) -> int:
    from resadapt.experiments.bench import bench_command

    return bench_command(json_output=args.json, quick=args.quick)


def _cmd_demo(args) -> int:
    from resadapt.experiments.demo import demo_command

    return demo_command(args)


def _cmd_diagnose(args) -> int:
    from resadapt.experiments.diagnose import diagnose_command

    return diagnose_command(args)


def _cmd_train(args) -> int:
    try:
        from resadapt.rl.train import train_command
    except ImportError as exc:
        print(f"resadapt: error: train rl needs the rl extra (pip install 'resadapt[rl]'): "
              f"{exc}", file=sys.stderr)
        return EXIT_USAGE
    return train_command(args)


COMMANDS = {
    "run": _cmd_run,
    "scenarios": _cmd_scenarios,
    "sweep": _cmd_sweep,
    "suite": _cmd_suite,
    "report": _cmd_report,
    "bench": _cmd_bench,
    "demo": _cmd_demo,
    "diagnose": _cmd_diagnose,
    "train": _cmd_train,
}


def main(argv: list[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except ResadaptError as exc:
        print(f"resadapt: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("resadapt: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `resadapt scenarios | head`: the reader left, nothing to report
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
