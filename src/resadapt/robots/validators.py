"""Field validators shared by the robots' configs, one message per rule.

A config dataclass uses one as ``validate_<field> = staticmethod(positive)``; the overrides
parser (:mod:`resadapt.config`) calls it with the parsed value and the dotted key,
and a bad value raises :class:`~resadapt.errors.ConfigError` naming both and what is expected.
"""

from __future__ import annotations

import math

from resadapt.errors import ConfigError


def positive(value: float, key: str) -> None:
    """A finite number > 0 (NaN and inf refused)."""
    if not (0.0 < value < math.inf):
        raise ConfigError(f"bad value {value!r} for {key}; expected a finite number > 0")


def non_negative(value: float, key: str) -> None:
    """A finite number >= 0 (NaN and inf refused)."""
    if not (0.0 <= value < math.inf):
        raise ConfigError(f"bad value {value!r} for {key}; expected a finite number >= 0")


def cutoff_below_nyquist(loop_hz: float):
    """A filter cut-off [Hz] in (0, loop_hz / 2): a rule for a loop running at ``loop_hz``."""
    nyquist = 0.5 * loop_hz

    def rule(value: float, key: str) -> None:
        if not (0.0 < value < nyquist):
            raise ConfigError(
                f"bad value {value!r} for {key}; expected a cut-off in (0, {nyquist:g}) Hz, "
                f"below the {loop_hz:g} Hz loop's Nyquist frequency")

    return rule


def at_least_one(value: int, key: str) -> None:
    """A count of at least 1 (control steps, samples)."""
    if value < 1:
        raise ConfigError(f"bad value {value!r} for {key}; expected an integer >= 1")


def torque_limit(value: float, key: str) -> None:
    """A motor torque limit [N m]: > 0, ``inf`` for unlimited motors (NaN refused)."""
    if not value > 0.0:
        raise ConfigError(f"bad value {value!r} for {key}; expected > 0 N m (inf allowed)")


def min_gain_ratio(value: float, key: str) -> None:
    """The gain check's threshold (``min_gain_ratio``): below 1, the nominal gain's own ratio,
    or -inf (off)."""
    if not (value < 1.0):  # also refuses NaN
        raise ConfigError(f"bad value {value!r} for {key}; expected a number below 1 "
                          "(the nominal gain's own ratio), or -inf to turn the check off")
