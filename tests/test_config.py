"""Dotted overrides on frozen dataclass configs."""

import math
from dataclasses import dataclass, field
from typing import Literal

import pytest

from resadapt.config import (
    apply_overrides,
    parse_set_arguments,
    settable_keys,
    to_dict,
)
from resadapt.errors import ConfigError, UnknownChoiceError


@dataclass(frozen=True)
class Scale:
    SCALAR_FIELD = "all"
    all: float = 1.0
    torso: float = 1.0


@dataclass(frozen=True)
class Payload:
    mass: float = 0.0
    offset: tuple[float, ...] = (0.0, 0.0, 0.0)
    schedule: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Cfg:
    mass_scale: Scale = field(default_factory=Scale)
    payload: Payload = field(default_factory=Payload)
    estimator: Literal["ground_truth", "kalman"] = "ground_truth"
    torque_limit: float = 33.5
    window: int = 100
    flag: bool = False


def test_leaf_and_nested_overrides():
    cfg = apply_overrides(
        Cfg(),
        {
            "payload.mass": "10",
            "payload.offset": "0.05,0,0",
            "payload.schedule": "0.9:5,5.4:10",
            "torque_limit": "inf",
            "window": "10",
            "flag": "true",
            "estimator": "kalman",
        },
    )
    assert cfg.payload.mass == 10.0
    assert cfg.payload.offset == (0.05, 0.0, 0.0)
    assert cfg.payload.schedule == ((0.9, 5.0), (5.4, 10.0))
    assert math.isinf(cfg.torque_limit)
    assert cfg.window == 10 and cfg.flag is True and cfg.estimator == "kalman"
    assert Cfg().payload.mass == 0.0  # the default is untouched (frozen, fresh)


def test_scalar_group_sets_its_scalar_field_and_single_fields():
    cfg = apply_overrides(Cfg(), {"mass_scale": "2"})
    assert cfg.mass_scale == Scale(all=2.0, torso=1.0)
    cfg = apply_overrides(Cfg(), {"mass_scale.torso": "4"})
    assert cfg.mass_scale == Scale(all=1.0, torso=4.0)
    assert "mass_scale" in settable_keys(Cfg())


@pytest.mark.parametrize(
    "key,value,fragment",
    [
        ("payload.mas", "1", "payload.mass"),
        ("nope", "1", "torque_limit"),
        ("payload", "1", "payload.mass"),
    ],
)
def test_unknown_key_names_valid_choices(key, value, fragment):
    with pytest.raises(UnknownChoiceError) as info:
        apply_overrides(Cfg(), {key: value})
    assert key in str(info.value) and fragment in str(info.value)
    assert isinstance(info.value, KeyError)


@pytest.mark.parametrize(
    "key,value",
    [("torque_limit", "abc"), ("window", "1.5"), ("flag", "maybe"), ("estimator", "ekf"),
     ("payload.schedule", "1:2:3"), ("torque_limit", "nan")],
)
def test_bad_value_is_a_config_error(key, value):
    with pytest.raises(ConfigError) as info:
        apply_overrides(Cfg(), {key: value})
    assert key in str(info.value)
    assert isinstance(info.value, ValueError)


def test_parse_set_arguments():
    assert parse_set_arguments(["a.b=1", "c = x"]) == {"a.b": "1", "c": "x"}
    with pytest.raises(ConfigError):
        parse_set_arguments(["novalue"])


def test_to_dict_is_json_friendly():
    d = to_dict(apply_overrides(Cfg(), {"torque_limit": "inf"}))
    assert d["torque_limit"] == "inf" and d["payload"]["offset"] == [0.0, 0.0, 0.0]


@dataclass(frozen=True)
class _Base:
    rate: float = 1.0

    @staticmethod
    def validate_rate(value: float, key: str) -> None:
        if value < 0.0:
            raise ConfigError(f"bad value {value!r} for {key}; expected a number >= 0")


@dataclass(frozen=True)
class _Derived(_Base):
    extra: int = 0


def test_a_subclass_inherits_its_base_validators():
    assert apply_overrides(_Derived(), {"rate": "2"}).rate == 2.0
    with pytest.raises(ConfigError, match="rate"):
        apply_overrides(_Derived(), {"rate": "-1"})
