"""Closed-loop timing of one robot's control step, with its phase breakdown.

Headline figures (median and p99 of the step [us], realtime factor) are medians over
``repeats`` unprofiled runs of the robot's residual controller on its bench scenario
(``RobotSpec.bench_scenario``), after a warm-up run that loads the compiled kernels. The
breakdown comes from one more run built with ``profile=true`` (``timing_breakdown_us``),
kept out of the headline figures; ``breakdown_source`` says how it was measured:

- ``"stamps"``: the robot's step is one compiled call that writes the clock at its own phase
  boundaries (:class:`~resadapt.sim.profile.StampProfiler`; the biped): the breakdown of the
  step that runs unprofiled, the same machine code, ~30 ns per stamp (``stamp_cost_ns``,
  charged to the phase ``profiler``), plus one Python timer around the whole call;
- ``"phases"``: the robot runs its step one Python call per phase, each wrapped by a timer
  (:class:`~resadapt.sim.profile.StepProfiler`, ~0.2 us per timed call): the parts' path,
  which a fused step does not take unprofiled (the A1 until its step is stamped).

``breakdown_steps`` is how many steps the breakdown's medians cover (a stamped breakdown
leaves out the steps the compiled call did not make: the first, which holds no sample yet).
``learner_kernel`` is the kernel cost of the sliding windows the robot's residual holds
(:func:`~resadapt.experiments.bench.learner.windows_update_us`), timed right after: what its
learner phase is compared with.
"""

from __future__ import annotations

import numpy as np

from resadapt.experiments.bench.learner import residual_windows, windows_update_us
from resadapt.sim.profile import breakdown_source


def benched_robots() -> list[tuple[str, str]]:
    """(name, bench scenario) of every registered robot that declares a bench scenario."""
    from resadapt.robots import ROBOT_NAMES, get_robot

    out = []
    for name in ROBOT_NAMES:
        scenario = get_robot(name).bench_scenario
        if scenario is not None:
            out.append((name, scenario))
    return out


def alternating_step_medians(make_robot, variants, rounds: int, duration_s: float,
                             warm_s: float) -> dict:
    """The closed-loop control step median [us] of each variant, one per round: every round
    runs a fresh ``make_robot(variant)`` of each variant in turn for ``duration_s``, so that a
    busy machine slows them alike; one ``warm_s`` run of each first loads every compiled
    kernel. ``{variant: [median per round]}``."""
    from resadapt.sim.loop import run_loop

    for variant in variants:
        run_loop(make_robot(variant), warm_s)
    medians: dict = {variant: [] for variant in variants}
    for _ in range(rounds):
        for variant in variants:
            result = run_loop(make_robot(variant), duration_s)
            medians[variant].append(float(np.median(result.control_step_us)))
    return medians


def bench_robot(robot: str, duration_s: float, repeats: int = 3,
                scenario: str | None = None, overrides: dict | None = None) -> dict:
    """Closed-loop timing of ``robot`` with the residual controller (see module docstring);
    ``scenario`` defaults to the robot's bench scenario."""
    from resadapt.experiments.run import RunRequest, execute
    from resadapt.robots import get_robot

    scenario = scenario or get_robot(robot).bench_scenario
    overrides = dict(overrides or {})

    def request(duration: float, **extra) -> RunRequest:
        return RunRequest(robot=robot, controller="residual", scenario=scenario,
                          overrides={**overrides, **extra}, duration_s=duration)

    # warm-up: loads every compiled kernel, some only at the first impacts (biped: < 1 s)
    residual = []
    cold = execute(request(min(1.0, duration_s)),
                   on_build=lambda built: residual.append(getattr(built, "residual", None))).loop
    runs = [execute(request(duration_s)).summary for _ in range(repeats)]
    medians = [s["timing"]["control_step_us_median"] for s in runs]
    p99s = [s["timing"]["control_step_us_p99"] for s in runs]
    rtfs = [s["timing"]["realtime_factor"] for s in runs]
    rtf = float(np.median(rtfs))
    profiled_run = execute(request(duration_s, profile="true"))
    profiled = profiled_run.summary["timing"]
    profiler = profiled_run.robot.profiler
    source = breakdown_source(profiler)
    windows = [] if residual[0] is None else residual_windows(residual[0])
    return {
        "scenario": scenario,
        "simulated_s": runs[-1]["survived_s"],
        "fell": any(s["fell"] for s in runs),
        "repeats": repeats,
        "control_step_us_median": round(float(np.median(medians)), 2),
        "control_step_us_p99": round(float(np.median(p99s)), 2),
        "realtime_factor": round(rtf, 3),
        "realtime_factor_runs": rtfs,
        "qp_failures": int(sum(s["qp_failures"] for s in runs)),
        # what the first run in a fresh process pays once to load the compiled kernels
        "cold_start_extra_ms": round(max(0.0, cold.wall_s - cold.survived_s / rtf) * 1e3, 1),
        "breakdown_us": profiled.get("breakdown_us"),
        "breakdown_source": source,
        "breakdown_steps": None if profiler is None else (
            profiler.n_stamped if source == "stamps" else profiler.n_steps),
        "stamp_cost_ns": (round(profiler.stamp_cost_ns, 1) if source == "stamps" else None),
        "profiled_control_step_us_median": profiled["control_step_us_median"],
        # the kernel work of this robot's learner phase, timed alone right after it: the
        # learner_ratio target's denominator (targets.py says why)
        "learner_kernel": windows_update_us(windows, repeats=3 if duration_s < 4.0 else 7,
                                            steps=500 if duration_s < 4.0 else 3000),
    }
