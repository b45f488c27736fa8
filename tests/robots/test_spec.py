"""The pieces of spec.py and validators.py every robot declares its contract with."""

from __future__ import annotations

import math

import pytest

from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.robots import validators
from resadapt.robots.spec import Scenario, check_controller, scenario_table


def test_scenario_table_keeps_the_order_and_refuses_a_repeated_name():
    a, b = Scenario("a", "first"), Scenario("b", "second")
    assert list(scenario_table(a, b)) == ["a", "b"]
    with pytest.raises(ConfigError, match="'a' is declared twice"):
        scenario_table(a, b, Scenario("a", "again"))


def test_check_controller_names_the_valid_ones():
    assert check_controller("arm", "nominal") == "nominal"
    with pytest.raises(UnknownChoiceError, match="nominal") as info:
        check_controller("arm", "residul")
    assert "arm controller" in str(info.value)


@pytest.mark.parametrize(("rule", "good", "bad"), [
    (validators.positive, (1e-9, 3.0), (0.0, -1.0, math.inf, math.nan)),
    (validators.non_negative, (0.0, 2.0), (-1e-9, math.inf, math.nan)),
    (validators.at_least_one, (1, 30), (0, -3)),
    (validators.torque_limit, (1e-3, math.inf), (0.0, -5.0, math.nan)),
    (validators.min_gain_ratio, (0.0, 0.99, -math.inf), (1.0, 2.0, math.nan)),
], ids=lambda x: getattr(x, "__name__", ""))
def test_validators_accept_and_refuse(rule, good, bad):
    for value in good:
        rule(value, "key")
    for value in bad:
        with pytest.raises(ConfigError, match="for key"):
            rule(value, "key")
