"""Sensor fault injection and the guard that keeps bad readings out of the controller.

A robot reads its sensors through a :class:`SensorGuard` instead of the simulator's ``data``:

- with probability ``faults.sensor_nan_rate`` per control step the reading carries one to three
  non-finite entries (NaN, +inf or -inf at random positions), as a glitching bus would;
- with probability ``faults.dropout_rate`` per step no reading arrives at all.

Either way the guard keeps the **last good reading** (the controller acts on it for this step)
and counts the step in ``n_faults``; :meth:`SensorGuard.read` returns False so the robot knows not
to learn from samples that span the held step. Any non-finite value that reaches the guard is
treated the same way, injected or not. Faults draw from their own random stream, seeded from
the run's seed, so enabling them leaves the sensor-noise stream unchanged.

With both rates at zero (the default) robots do not build a guard: the normal loop pays nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from resadapt.errors import ConfigError

# Second entry of the fault stream's seed sequence, so it never equals the noise stream.
FAULT_STREAM = 0xFA17


def _rate(value, key):
    if not (0.0 <= value <= 1.0) or math.isnan(value):
        raise ConfigError(f"bad value {value!r} for {key}; expected a probability in [0, 1]")


@dataclass(frozen=True)
class FaultConfig:
    """Injected sensor faults (``faults.*`` keys); rates are probabilities per control step."""

    sensor_nan_rate: float = field(
        default=0.0, metadata={"help": "chance per step that a reading has NaN/inf entries"}
    )
    dropout_rate: float = field(
        default=0.0, metadata={"help": "chance per step that no sensor reading arrives"}
    )

    validate_sensor_nan_rate = staticmethod(_rate)
    validate_dropout_rate = staticmethod(_rate)

    @property
    def enabled(self) -> bool:
        return self.sensor_nan_rate > 0.0 or self.dropout_rate > 0.0


class SensorSnapshot:
    """The reading the controller sees: copies of the named arrays of the simulator's ``data``,
    and ``time`` [s], when that reading was taken (older than now while one is held)."""

    def __init__(self, data, fields: tuple[str, ...]):
        self.fields = fields
        for name in fields:
            setattr(self, name, np.array(getattr(data, name), dtype=float))
        self.time = float(data.time)


class SensorGuard:
    """Reads ``fields`` of ``data`` each step through fault injection; holds the last good one.

    ``snapshot`` (a :class:`SensorSnapshot`) has the same attribute names as ``data`` for
    those fields, so estimators written against ``data`` read it unchanged.
    """

    def __init__(self, data, fields: tuple[str, ...], faults: FaultConfig | None = None,
                 seed: int = 0):
        self.fields = tuple(fields)
        self.faults = faults if faults is not None else FaultConfig()
        self.rng = np.random.default_rng([int(seed), FAULT_STREAM])
        self.snapshot = SensorSnapshot(data, self.fields)
        sizes = [getattr(self.snapshot, f).size for f in self.fields]
        self._offsets = np.cumsum([0, *sizes])
        self._raw = np.zeros(int(self._offsets[-1]))
        self.n_faults = 0
        self.n_dropouts = 0
        self.n_nonfinite = 0
        self.last_ok = True

    def read(self, data) -> bool:
        """Refresh ``snapshot`` from ``data``; False (snapshot held) on a dropout or bad value."""
        faults, rng = self.faults, self.rng
        if faults.dropout_rate > 0.0 and rng.random() < faults.dropout_rate:
            self.n_dropouts += 1
            return self._held()
        raw, off = self._raw, self._offsets
        for i, name in enumerate(self.fields):
            raw[off[i]:off[i + 1]] = getattr(data, name)
        if faults.sensor_nan_rate > 0.0 and rng.random() < faults.sensor_nan_rate:
            n_bad = int(rng.integers(1, 4))
            where = rng.integers(0, raw.size, n_bad)
            raw[where] = rng.choice(np.array([np.nan, np.inf, -np.inf]), n_bad)
        if not np.isfinite(raw).all():
            self.n_nonfinite += 1
            return self._held()
        for i, name in enumerate(self.fields):
            getattr(self.snapshot, name)[:] = raw[off[i]:off[i + 1]]
        self.snapshot.time = float(data.time)
        self.last_ok = True
        return True

    def _held(self) -> bool:
        self.n_faults += 1
        self.last_ok = False
        return False


class SampleAccounting:
    """The counters a robot reports in its summary; mixed into each robot class.

    Expects ``residual`` (a :class:`~resadapt.learning.step.ResidualStep`, or None without
    learning) and ``sensors`` (a :class:`SensorGuard` or None).
    """

    @property
    def rejected_samples(self) -> int:
        """Learning samples refused (non-finite) or skipped because they span a held reading."""
        return 0 if self.residual is None else int(self.residual.rejected_samples)

    @property
    def model_fallbacks(self) -> int:
        """Control steps whose corrected gain failed the gain check (the nominal gain used)."""
        return 0 if self.residual is None else int(self.residual.fallbacks)

    @property
    def sensor_faults(self) -> int:
        """Control steps that ran on a held sensor reading (NaN/inf or dropped)."""
        return 0 if self.sensors is None else self.sensors.n_faults
