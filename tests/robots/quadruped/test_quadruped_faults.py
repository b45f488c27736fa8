"""The A1's handling of a held sensor reading, step by step."""

from __future__ import annotations

import numpy as np

from resadapt.config import apply_overrides
from resadapt.robots.quadruped import SPEC


def test_held_reading_skips_exactly_the_samples_that_span_it():
    config = apply_overrides(SPEC.default_config(), {"learner.window": "20"})
    robot = SPEC.build(config, "residual", 0)
    ctrl = robot.controller
    learner = robot.residual.learner
    for _ in range(30):  # fill the window
        robot.control()
        robot.advance()
    seen = learner.n_samples
    assert seen == 20 and robot.residual.skipped == 0
    pattern = [True, False, True, True, False, False, True, True]
    skipped = []
    for fresh in pattern:
        state = robot.estimator.update(ctrl.gait.in_stance)
        before = robot.residual.skipped
        ctrl.compute(robot.data.time, state, fresh)
        skipped.append(robot.residual.skipped - before)
        robot.data.ctrl[:] = np.clip(ctrl.tau, -33.5, 33.5)
        robot.advance()
    # a held step and the step after it are not learned; a fresh pair is
    assert skipped == [0, 1, 1, 0, 1, 1, 1, 0]
    assert robot.rejected_samples == sum(skipped)
    assert np.isfinite(learner.weight).all() and learner.n_rejected == 0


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
