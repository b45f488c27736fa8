"""check_robot passes on every registered robot, and fails on robots that break the contract."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from resadapt.errors import UnknownChoiceError
from resadapt.robots import ROBOT_NAMES, Scenario, get_robot
from resadapt.robots.checks import check_robot
from resadapt.robots.spec import Camera
from resadapt.sim.faults import FaultConfig


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_every_registered_robot_passes(name):
    assert check_robot(name) is None


def test_an_unknown_robot_is_named():
    with pytest.raises(UnknownChoiceError, match="unknown robot 'rabbit'"):
        check_robot("rabbit")


# ------------------------------------------------- robots that break the contract fail
ARM = get_robot("arm")


def _arm_with(patch_robot):
    """The arm, with ``patch_robot(robot)`` applied to every robot it builds."""
    def build(config, controller, seed):
        robot = ARM.build(config, controller, seed)
        patch_robot(robot)
        return robot

    return dataclasses.replace(ARM, build=build)


def _ignores_controller(config, controller, seed):
    return ARM.build(config, controller if controller in ARM.controllers else "nominal", seed)


def _drops_a_key_later(robot):
    record, steps = robot.record, []

    def patched():
        steps.append(None)
        rec = record()
        return {k: v for k, v in rec.items() if k != "q_ref"} if len(steps) > 50 else rec

    robot.record = patched


def _nan_torque(robot):
    record, steps = robot.record, []

    def patched():
        steps.append(None)
        rec = record()
        if len(steps) == 20:
            rec["torque"] = np.full_like(rec["torque"], np.nan)
        return rec

    robot.record = patched


def _jittery_metrics(robot):
    metrics = robot.metrics
    robot.metrics = lambda series: {k: v + np.random.default_rng().normal()
                                    for k, v in metrics(series).items()}


@dataclasses.dataclass(frozen=True)
class LaxFaults(FaultConfig):
    """A fault config whose rates are not validated (its validators replaced by no-ops)."""

    validate_sensor_nan_rate = validate_dropout_rate = staticmethod(lambda value, key: None)


BROKEN = {
    "build-ignores-controller": (dataclasses.replace(ARM, build=_ignores_controller),
                                 "expected UnknownChoiceError"),
    "undeclared-metric": (dataclasses.replace(ARM, metric_names=(*ARM.metric_names, "extra")),
                          r"not returned \['extra'\]"),
    "record-keys-change": (_arm_with(_drops_a_key_later), r"step 50: .*changed.*q_ref"),
    "nan-torque": (_arm_with(_nan_torque), "step 19: non-finite torque"),
    "not-deterministic": (_arm_with(_jittery_metrics), "the same seed gave another summary"),
    "fault-rates-accepted": (
        dataclasses.replace(ARM, default_config=lambda: dataclasses.replace(
            ARM.default_config(), faults=LaxFaults())),
        "faults.sensor_nan_rate=-0.1 was accepted"),
    "scenario-does-not-build": (
        dataclasses.replace(ARM, scenarios={**ARM.scenarios, "typo": Scenario(
            "typo", "a misspelt key", {"payload.mas": "1"})}),
        "scenario 'typo' does not build"),
    "unknown-bench-scenario": (dataclasses.replace(ARM, bench_scenario="sprint"),
                               "bench_scenario 'sprint'"),
    "table-column-not-a-metric": (
        dataclasses.replace(ARM, table_columns=(
            dataclasses.replace(ARM.table_columns[0], key="peak_torque"),)),
        "'peak_torque', which is not in metric_names"),
    "no-panels": (dataclasses.replace(ARM, panels=()), "panels is empty"),
    "camera-body-missing": (
        dataclasses.replace(ARM, camera=Camera(body="no-such-body", distance=2.0, azimuth=0.0,
                                               elevation=0.0)),
        "camera body 'no-such-body'"),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_a_broken_robot_fails_with_the_property_named(name):
    spec, message = BROKEN[name]
    with pytest.raises(AssertionError, match=message):
        check_robot(spec)
