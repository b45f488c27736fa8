"""The performance targets, each checked against the figures of the same report.

A target is ``(value, op, bound)`` where ``value`` is a dotted path into the report
(``"learner.speedup"``) or a ratio of two (``"biped.breakdown_us.learner /
biped.learner_kernel.update_us"``: a cost inside the control step over the same work timed
alone, in the same run; :data:`DENOMINATORS` says what each denominator is). Every robot with
a bench scenario gets the per-robot ones; its control-step bound is its spec's
``bench_step_us``.
"""

from __future__ import annotations

import math

LEARNER_IN_LOOP_RATIO = 3.0  # in-loop learner phase / the robot's learner kernel update
QP_IN_LOOP_RATIO = 1.5  # in-loop QP solve phase / DAQP called directly on the recorded QPs
REALTIME_FACTOR = 5.0

LEARNER_TARGETS = (
    ("learner.speedup", ">=", 5.0),
    ("learner.speedup_k1000", ">=", 20.0),
    ("learner.batched_speedup", ">=", 20.0),
)


def robot_targets(robot: str) -> tuple[tuple[str, str, float], ...]:
    from resadapt.robots import get_robot

    out = []
    step_us = get_robot(robot).bench_step_us
    if step_us is not None:
        out.append((f"{robot}.control_step_us_median", "<=", step_us))
    out += [
        (f"{robot}.realtime_factor", ">=", REALTIME_FACTOR),
        (f"{robot}.breakdown_us.learner / {robot}.learner_kernel.update_us", "<=",
         LEARNER_IN_LOOP_RATIO),
        (f"{robot}.breakdown_us.qp_solve / qp.{robot}.solvers.daqp_direct.median_us", "<=",
         QP_IN_LOOP_RATIO),
    ]
    return tuple(out)


# What each ratio target's denominator is and why it is the fair one (in the report too).
DENOMINATORS = {
    "learner_kernel.update_us": (
        "the kernel cost of the learning this robot's learner phase does: one learn_one plus "
        "reading weight and bias, window full, for each sliding window the robot's default "
        "residual holds, of its own shape and window length, summed. The phase does that "
        "work, so the ratio is what the control step adds around it (label, innovation test, "
        "trust fit, corrected model, gain check, held sample, Python glue, caches cold); "
        "learner.update_us (d = m = 6, k = 100) stays as the learner's own figure"),
    "daqp_direct.median_us": (
        "DAQP called directly on QPs recorded from this robot's loop: the same problems the "
        "phase solves"),
}


def _denominator_note(path: str) -> str | None:
    for tail, note in DENOMINATORS.items():
        if path.strip().endswith(tail):
            return note
    return None


def _lookup(report: dict, dotted: str):
    node = report
    for part in dotted.strip().split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node if isinstance(node, (int, float)) and not isinstance(node, bool) else None


def evaluate(report: dict, robots: list[str]) -> dict:
    """``{"<value> <op> <bound>": {"value", "met"[, "numerator", "denominator"]}}``; ``met``
    is None where a figure is missing (e.g. a robot without a QP)."""
    targets = list(LEARNER_TARGETS)
    for robot in robots:
        targets += robot_targets(robot)
    out = {}
    for path, op, bound in targets:
        entry: dict = {}
        if "/" in path:
            top_path, bottom_path = path.split("/")
            top, bottom = _lookup(report, top_path), _lookup(report, bottom_path)
            entry["numerator"], entry["denominator"] = top, bottom
            note = _denominator_note(bottom_path)
            if note is not None:
                entry["denominator_is"] = note
            value = top / bottom if top is not None and bottom else None
            value = None if value is None else round(value, 3)
        else:
            value = _lookup(report, path)
        met = None
        if value is not None and math.isfinite(value):
            met = value >= bound if op == ">=" else value <= bound
        out[f"{path} {op} {bound:g}"] = {"value": value, "met": met, **entry}
    return out
