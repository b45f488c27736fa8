"""The project's own exceptions: misuse raises these, runtime failure is data.

A wrong name or value is a caller's mistake, so it stops the run with a message naming the bad
value and the valid ones; a QP that fails inside the loop is not, and is counted instead.
"""

from __future__ import annotations

from collections.abc import Iterable


class ResadaptError(Exception):
    """Base class of every error resadapt raises on purpose."""


class ConfigError(ResadaptError, ValueError):
    """A bad configuration value, or a key that does not exist."""


class UnknownChoiceError(ResadaptError, KeyError):
    """A name (robot, scenario, controller, key) that is not one of the valid choices."""

    def __init__(self, kind: str, value: str, choices: Iterable[str]):
        self.kind, self.value, self.choices = kind, value, sorted(choices)
        super().__init__(f"unknown {kind} {value!r}; valid: {', '.join(self.choices)}")

    def __str__(self) -> str:  # KeyError would otherwise repr() the message
        return self.args[0]


class ShapeError(ResadaptError, ValueError):
    """An array argument with the wrong shape."""
