"""The A1's handling of a held sensor reading, step by step."""

from __future__ import annotations

import numpy as np

from resadapt.config import apply_overrides
from resadapt.robots.quadruped import SPEC


def test_held_reading_skips_exactly_the_samples_that_span_it():
    # both groups of rows (the five rows, the roll row) in 20-sample windows
    config = apply_overrides(SPEC.default_config(),
                             {"learner.window": "20", "roll_window": "20"})
    robot = SPEC.build(config, "residual", 0)
    ctrl = robot.controller
    learners = [step.learner for step in robot.residual.steps]
    assert len(learners) == 2
    for _ in range(30):  # fill the windows
        robot.control()
        robot.advance()
    assert [lr.n_samples for lr in learners] == [20, 20] and robot.residual.skipped == 0
    pattern = [True, False, True, True, False, False, True, True]
    skipped, per_group = [], []
    for fresh in pattern:
        state = robot.estimator.update(ctrl.gait.in_stance)
        before = robot.residual.skipped
        groups_before = [step.skipped for step in robot.residual.steps]
        ctrl.compute(robot.data.time, state, fresh)
        skipped.append(robot.residual.skipped - before)
        per_group.append([step.skipped - b
                          for step, b in zip(robot.residual.steps, groups_before, strict=True)])
        robot.data.ctrl[:] = np.clip(ctrl.tau, -33.5, 33.5)
        robot.advance()
    # a held step and the step after it are not learned; a fresh pair is (in every group)
    assert skipped == [0, 1, 1, 0, 1, 1, 1, 0]
    assert per_group == [[k, k] for k in skipped]
    assert robot.rejected_samples == sum(skipped)
    for lr in learners:
        assert np.isfinite(lr.weight).all() and lr.n_rejected == 0


def test_guarded_estimator_sees_the_held_reading():
    config = apply_overrides(SPEC.default_config(), {"faults.dropout_rate": "1e-9"})
    robot = SPEC.build(config, "nominal", 0)
    assert robot.sensors is not None and robot.estimator.data is robot.sensors.snapshot
    robot.control()
    robot.advance()
    held_q = robot.sensors.snapshot.qpos.copy()
    robot.data.qvel[0] = np.nan  # a non-finite reading reaches the guard
    robot.control()
    assert robot.sensor_faults == 1
    np.testing.assert_array_equal(robot.sensors.snapshot.qpos, held_q)
    assert np.isfinite(robot.tau).all()
