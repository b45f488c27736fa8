"""Robots: each package exposes ``SPEC``, a :class:`RobotSpec` (see ``spec.py``).

The registry imports a robot only when it is asked for, so ``resadapt run arm`` never pays for
the quadruped's imports. :func:`register_robot` adds a robot made at run time (a quadruped from
a TOML spec file, ``resadapt run --robot-spec FILE``) for the rest of the process.
"""

from __future__ import annotations

import importlib

from resadapt import _compiled  # noqa: F401  (locks numba's cache index: see there)
from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.robots.spec import CONTROLLERS, RobotSpec, Scenario

ROBOT_NAMES = ("arm", "biped", "quadruped", "go2")
_REGISTERED: dict[str, RobotSpec] = {}  # robots registered at run time, by name

__all__ = ["CONTROLLERS", "ROBOT_NAMES", "RobotSpec", "Scenario", "get_robot",
           "register_robot"]


def register_robot(spec: RobotSpec) -> RobotSpec:
    """Make ``get_robot(spec.name)`` return ``spec`` in this process. A name of a built-in
    robot is refused (ConfigError); registering the same name again replaces it."""
    if spec.name in ROBOT_NAMES:
        raise ConfigError(f"robot name {spec.name!r} is a built-in robot's; choose another")
    _REGISTERED[spec.name] = spec
    return spec


def get_robot(name: str) -> RobotSpec:
    """The :class:`RobotSpec` of ``name`` (one of :data:`ROBOT_NAMES`, or registered)."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    if name not in ROBOT_NAMES:
        raise UnknownChoiceError("robot", name, ROBOT_NAMES + tuple(_REGISTERED))
    module = importlib.import_module(f"resadapt.robots.{name}")
    return module.SPEC
