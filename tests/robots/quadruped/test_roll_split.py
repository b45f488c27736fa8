"""The roll row in a window of its own (``roll_unit``): same fit as one window when the units
agree, the roll unit reaching only the roll row, and a run that records every channel."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.robot import _residual_step
from resadapt.robots.quadruped.roll_split import RollSplitResidual
from resadapt.sim.loop import run_loop

# innovation test and warm start off: the fit is then each row's own ridge regression on the
# shared window, so splitting the rows changes nothing
PLAIN = {"learner.gate": "0", "learner.warm_start": "0", "roll_window": "0"}


def _samples(n=150, seed=1):
    """A linear plant ydd = a u + b + noise around the nominal model's terms."""
    rng = np.random.default_rng(seed)
    a_bar = np.diag([1 / 11.0] * 3 + [14.7, 4.4, 3.9])
    b_bar = np.array([0, 0, -9.81, 0, 0, 0])
    a_true = a_bar + rng.normal(0.0, 0.02, (6, 6))
    a_true[3, 3] = 4.65
    for _ in range(n):
        u = rng.normal([0, 0, 110, 0, 0, 0], [15, 15, 15, 2, 3, 1])
        yield u, a_bar, b_bar, a_true @ u + b_bar + rng.normal(0, 0.05, 6)


def _drive(step, samples):
    """The control loop's order: the acceleration u caused is measured at the next step."""
    a = b = measured = None
    for u, a_bar, b_bar, ydd in samples:
        a, b = step.update(measured, a_bar, b_bar)
        step.hold(u)
        measured = ydd
    return np.array(a), np.array(b)


def test_split_with_the_shared_unit_is_the_single_window():
    one = _residual_step(apply_overrides(SPEC.default_config(), {**PLAIN, "roll_unit": "0"}))
    assert not isinstance(one, RollSplitResidual)
    split = _residual_step(apply_overrides(SPEC.default_config(), {**PLAIN, "roll_unit": "1.5"}))
    assert isinstance(split, RollSplitResidual)
    a1, b1 = _drive(one, _samples())
    a2, b2 = _drive(split, _samples())
    np.testing.assert_allclose(a2, a1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b2, b1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(split.b_res(), one.b_res(), rtol=1e-9, atol=1e-9)


def test_roll_unit_changes_the_roll_row_only():
    shared = _residual_step(apply_overrides(SPEC.default_config(), {**PLAIN, "roll_unit": "1.5"}))
    small = _residual_step(apply_overrides(SPEC.default_config(), {**PLAIN, "roll_unit": "0.2"}))
    a1, b1 = _drive(shared, _samples())
    a2, b2 = _drive(small, _samples())
    others = [0, 1, 2, 4, 5]
    np.testing.assert_allclose(a2[others], a1[others], rtol=1e-9, atol=1e-12)
    # a weaker ridge on the roll moment's column: the roll gain moves toward the plant's 4.65
    assert abs(a2[3, 3] - 4.65) < abs(a1[3, 3] - 4.65)


def test_linear_rows_or_zero_unit_keep_one_window():
    for sets in ({"roll_unit": "0"}, {"roll_unit": "0.2", "learn": "linear"}):
        step = _residual_step(apply_overrides(SPEC.default_config(), sets))
        assert not isinstance(step, RollSplitResidual)


@pytest.mark.parametrize("value", ["-0.1", "nan", "inf"])
def test_bad_roll_unit_raises(value):
    with pytest.raises(ConfigError):
        apply_overrides(SPEC.default_config(), {"roll_unit": value})


def test_short_trot_with_the_roll_window_records_its_channels():
    config = apply_overrides(SPEC.default_config(), {"roll_unit": "0.2"})
    robot = SPEC.build(config, "residual", 0)
    res = run_loop(robot, 1.0)
    assert not res.fell, res.fall_reason
    for key in ("residual_weight_norm", "residual_bias", "model_fallback", "residual_innovation",
                "residual_gate"):
        assert key in res.series, key
    assert np.all(np.isfinite(res.series["residual_bias"]))
    assert robot.residual.ready
    assert np.any(res.series["residual_weight_norm"] > 0)


def _low_roll_samples(n=150, seed=1, roll_gain=1.0):
    """The plant of :func:`_samples` with a roll gain far below the nominal 14.7."""
    for u, a_bar, b_bar, ydd in _samples(n, seed):
        yield u, a_bar, b_bar, ydd + (roll_gain - 4.65) * u[3] * np.eye(6)[3]


def test_roll_min_gain_falls_back_the_roll_row_only():
    base = {**PLAIN, "roll_unit": "0.2"}
    free = _residual_step(apply_overrides(SPEC.default_config(), base))
    floored = _residual_step(apply_overrides(SPEC.default_config(),
                                             {**base, "roll_min_gain": "0.25"}))
    samples = list(_low_roll_samples())
    a1, b1 = _drive(free, samples)
    a2, b2 = _drive(floored, samples)
    # the free roll row learns the low gain (below 0.25 x 14.7); the floor restores the nominal
    assert a1[3, 3] < 0.25 * 14.7
    assert floored.roll_fallback and floored.roll_fallbacks > 0
    np.testing.assert_allclose(a2[3], np.diag([1 / 11.0] * 3 + [14.7, 4.4, 3.9])[3])
    others = [0, 1, 2, 4, 5]
    np.testing.assert_allclose(a2[others], a1[others], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b2[others], b1[others], rtol=1e-9, atol=1e-12)
    # the fallback row predicts at the input held at the last update what the learned row did
    u = samples[-2][0]
    np.testing.assert_allclose(a2[3] @ u + b2[3], a1[3] @ u + b1[3], rtol=1e-9, atol=1e-9)


def test_roll_min_gain_leaves_a_gain_above_it():
    base = {**PLAIN, "roll_unit": "0.2"}
    free = _residual_step(apply_overrides(SPEC.default_config(), base))
    floored = _residual_step(apply_overrides(SPEC.default_config(),
                                             {**base, "roll_min_gain": "0.25"}))
    a1, b1 = _drive(free, _samples())
    a2, b2 = _drive(floored, _samples())
    assert a1[3, 3] > 0.25 * 14.7
    assert floored.roll_fallbacks == 0
    np.testing.assert_array_equal(a2, a1)
    np.testing.assert_array_equal(b2, b1)


def test_roll_window_and_gate_set_the_roll_step_only():
    step = _residual_step(apply_overrides(SPEC.default_config(),
                                          {"roll_unit": "0.2", "roll_window": "250",
                                           "roll_gate": "3"}))
    assert step.roll.learner.window == 250 and step.roll.gate == 3.0
    assert step.main.learner.window == 100 and step.main.gate == 5.0


@pytest.mark.parametrize("key,value", [("roll_min_gain", "-0.1"), ("roll_min_gain", "nan"),
                                       ("roll_window", "-1"), ("roll_gate", "-1")])
def test_bad_roll_settings_raise(key, value):
    with pytest.raises(ConfigError):
        apply_overrides(SPEC.default_config(), {key: value})



def test_default_is_the_roll_row_in_its_own_window():
    """The default residual: the five rows in the shared units and 100-sample window, the roll
    row with the roll moment in 0.2 N m and a 500-sample window, one compiled call a step."""
    step = _residual_step(SPEC.default_config())
    assert isinstance(step, RollSplitResidual) and step.compiled
    assert step.groups == ((0, 1, 2, 4, 5), (3,))
    assert step.main.learner.window == 100 and step.roll.learner.window == 500
    np.testing.assert_allclose(1.0 / step.main.input_scale, [30, 30, 30, 1.5, 1.5, 4])
    np.testing.assert_allclose(1.0 / step.roll.input_scale, [30, 30, 30, 0.2, 1.5, 4])
