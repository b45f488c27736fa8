"""``resadapt bench``: run every section and print the report (text, or one JSON line)."""

from __future__ import annotations

import sys
import time

from resadapt.experiments.artifacts import dumps
from resadapt.experiments.bench import targets
from resadapt.experiments.bench.control_step import bench_robot, benched_robots
from resadapt.experiments.bench.learner import bench_learner
from resadapt.experiments.bench.machine import load_average, machine
from resadapt.experiments.bench.qp import bench_qp


def run_bench(quick: bool = False) -> dict:
    start = time.perf_counter()
    report: dict = {"machine": machine(), "quick": quick}
    report["learner"] = bench_learner(quick=quick)
    duration = 1.0 if quick else 4.0
    repeats = 1 if quick else 3
    robots = [name for name, _ in benched_robots()]
    for robot in robots:
        report[robot] = bench_robot(robot, duration, repeats)
    report["qp"] = bench_qp(quick=quick)
    report["targets"] = targets.evaluate(report, robots)
    report["machine"]["load_average_end"] = load_average()
    report["bench_wall_s"] = round(time.perf_counter() - start, 2)
    return report


def _print_text(report: dict, indent: str = "") -> None:
    for key, value in report.items():
        if isinstance(value, dict):
            print(f"{indent}{key}:")
            _print_text(value, indent + "  ")
        else:
            print(f"{indent}{key}: {value}")


def bench_command(json_output: bool = False, quick: bool = False) -> int:
    report = run_bench(quick=quick)
    if json_output:
        print(dumps(report))
    else:
        _print_text(report)
    sys.stdout.flush()
    return 0
