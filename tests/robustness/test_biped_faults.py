"""RABBIT with sensor NaN/inf and dropouts: held, counted, never a crash, the learner clean."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import without_timing

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots.biped import SPEC as BIPED

from .helpers import assert_learner_consistent

FAULTS = {"faults.sensor_nan_rate": "0.01", "faults.dropout_rate": "0.01"}


def _spy_on_faulty_run(duration_s: float, seed: int = 0):
    """Run residual mass2x with FAULTS; record per step whether the reading was fresh, and
    every sample the residual learned (input, ydd, covariate, label) and every touchdown, with
    the step index."""
    fresh: list[bool] = []
    learned: list[tuple[int, tuple]] = []
    touchdowns: list[int] = []

    def hook(robot):
        step = robot.residual
        read, update, touchdown = robot.sensors.read, step.update, robot._touchdown

        def spy_read(data):
            fresh.append(read(data))
            return fresh[-1]

        def spy_update(ydd, a_bar, b_bar, fresh_reading=True, usable=True):
            u = step.u_held.copy()
            out = update(ydd, a_bar, b_bar, fresh_reading, usable)
            if step.learned_now:
                sample = (u, np.array(ydd), step.covariate.copy(), step.label.copy())
                learned.append((len(fresh) - 1, sample))
            return out

        def spy_touchdown(q):
            touchdowns.append(len(fresh) - 1)
            return touchdown(q)

        robot.sensors.read = spy_read
        robot.residual.update = spy_update
        robot._touchdown = spy_touchdown

    out = execute(RunRequest("biped", "residual", "mass2x", FAULTS, duration_s, seed=seed),
                  on_build=hook)
    return out, np.array(fresh), learned, touchdowns


def test_biped_mass2x_walks_through_faults_with_a_clean_learner():
    out, fresh, learned, touchdowns = _spy_on_faulty_run(2.0)
    s, robot = out.summary, out.robot
    assert not s["fell"], s["fall_reason"]
    assert s["metrics"]["steps"] >= 4 and s["qp_failures"] == 0
    # ~2 % of 2000 steps held, both kinds injected; every held step is one the guard counted
    assert robot.sensors.n_dropouts > 0 and robot.sensors.n_nonfinite > 0
    assert s["sensor_faults"] == np.count_nonzero(~fresh) > 10
    # each held step skips the (up to) two samples that span it, unless the hold-off does
    assert 0 < s["rejected_samples"] <= 2 * s["sensor_faults"]
    assert s["rejected_samples"] == robot.residual.skipped  # nothing needed refusing
    # the learner only ever saw finite samples from two fresh readings in a row
    assert learned
    for step, sample in learned:
        assert fresh[step] and fresh[step - 1], step
        assert all(np.isfinite(x).all() for x in sample), step
    assert robot.residual.refused == 0 and robot.residual.learned == len(learned)
    live = robot.residual.learner
    for learner in (live, *robot.controller.windows.collectors):
        assert learner.n_rejected == 0
    assert_learner_consistent(live, out.config.learner.ridge)
    # touchdowns are seen only with a fresh reading (the foot switch comes with it)
    assert len(touchdowns) >= 4 and all(fresh[i] for i in touchdowns)
    for key in ("torque", "y", "dy", "V"):
        assert np.isfinite(out.series[key]).all(), key


def test_biped_without_faults_builds_no_guard():
    config = apply_overrides(BIPED.default_config(),
                             {"faults.sensor_nan_rate": "0", "faults.dropout_rate": "0"})
    assert config == BIPED.default_config()
    robot = BIPED.build(config, "residual", 0)
    assert robot.sensors is None and robot.sensor_faults == 0


def test_zero_rates_and_a_silent_guard_match_the_fault_free_run_bit_for_bit():
    """Rates 0 is the fault-free loop; a guard that never fires (rate 1e-12: built, drawing
    from its own stream) changes nothing either, so the guarded path is the same computation."""
    base = execute(RunRequest("biped", "residual", "mass2x", {}, 1.0))
    zero = execute(RunRequest("biped", "residual", "mass2x",
                              {"faults.sensor_nan_rate": "0", "faults.dropout_rate": "0"}, 1.0))
    silent = execute(RunRequest("biped", "residual", "mass2x",
                                {"faults.sensor_nan_rate": "1e-12"}, 1.0))
    assert silent.robot.sensors is not None and silent.summary["sensor_faults"] == 0
    for other in (zero, silent):
        assert (without_timing(other.summary, "overrides")
                == without_timing(base.summary, "overrides"))
        assert other.series.keys() == base.series.keys()
        for key in base.series:
            np.testing.assert_array_equal(other.series[key], base.series[key], err_msg=key)


def test_held_reading_starts_from_the_reset_state():
    config = apply_overrides(BIPED.default_config(), {"faults.dropout_rate": "1"})
    robot = BIPED.build(config, "nominal", 0)
    np.testing.assert_array_equal(robot.sensors.snapshot.qpos, robot.data.qpos)
    np.testing.assert_array_equal(robot.sensors.snapshot.qvel, robot.data.qvel)
    robot.control()  # every reading dropped: acts on the initial state, finite torques
    assert robot.sensor_faults == 1 and np.isfinite(robot.data.ctrl).all()


@pytest.mark.parametrize("key", ["faults.sensor_nan_rate", "faults.dropout_rate"])
@pytest.mark.parametrize("value", ["-0.1", "1.5", "nan"])
def test_bad_rates_are_config_errors(key, value):
    with pytest.raises(ConfigError):
        apply_overrides(BIPED.default_config(), {key: value})
