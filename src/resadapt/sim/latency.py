"""Sensor and actuation latency between a plant and its controller (``delay.*`` keys).

A real robot's controller never sees the state of now, and its command does not reach the
motors at once: the encoder and IMU readings cross a bus and a driver, the torque command the
way back (a Unitree A1 has about 1-2 ms each way). A robot with a :class:`DelayLine` reads its
sensors through it and writes its commands into it:

- **sensor delay** ``delay.sensor`` = d_s [s]: the reading the controller gets at time t is the
  one the plant gave at t - d_s (before the run started: the initial state, the robot at rest);
- **actuation delay** ``delay.actuation`` = d_a [s]: a command issued at t is applied to the
  plant from t + d_a on (before the first one arrives the motors keep the plant's initial input,
  zero torque).

Both are quantised to the **physics step** (MuJoCo's timestep, 0.5 ms for the biped, 1 ms for
the A1 and the arm), the finest time the simulation has: a command issued at a control instant
can then take effect between two control instants (a 1 ms delay on the A1's 2 ms loop is
representable, as it is on the real robot), and a reading can be the state of a substep. A
delay that is not a whole number of physics steps (within 1 ns) is refused with the nearest
valid ones named (a silently rounded delay would be a different experiment than the one asked
for). The sensor ring holds one snapshot per physics step (d_s / dt + 1 rows); the command ring
the commands in flight.

What the snapshot holds: the plant arrays the robot names (``qpos``, ``qvel``, ``sensordata``)
and, optionally, a robot's own sensed channel (``extra``, e.g. the biped's foot switches),
recorded after every physics step. The reading has the same attribute names as MuJoCo's
``data`` (a :class:`~resadapt.sim.faults.SensorSnapshot`), so estimators and the fault guard
read it unchanged. With both delays 0 (the default) robots build no delay line: the run is the
one without latency, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from resadapt.errors import ConfigError
from resadapt.sim.faults import SensorSnapshot

# Longer than this is a units typo (ms given as s), not a latency: no legged robot's loop
# survives a second of dead time, and the rings would hold thousands of snapshots.
MAX_DELAY_S = 1.0
# A delay within this of a whole number of physics steps is that number (decimal seconds such
# as 0.002 are not exact binary multiples of 0.0005).
STEP_TOLERANCE_S = 1e-9


def _delay(value, key):
    if not (0.0 <= value <= MAX_DELAY_S):  # refuses NaN, inf and negatives
        raise ConfigError(f"bad value {value!r} for {key}; expected a delay in seconds in "
                          f"[0, {MAX_DELAY_S:g}] (e.g. 0.002 for 2 ms)")


@dataclass(frozen=True)
class DelayConfig:
    """Latency between plant and controller [s] (``delay.*`` keys); 0 = none (the default)."""

    sensor: float = field(
        default=0.0,
        metadata={"help": "sensor latency [s]: the controller reads the plant of d s ago "
                          "(a whole number of physics steps)"},
    )
    actuation: float = field(
        default=0.0,
        metadata={"help": "actuation latency [s]: a command reaches the plant d s after it "
                          "is issued (a whole number of physics steps)"},
    )

    match_input: bool = field(
        default=True,
        metadata={"help": "the residual pairs each delayed label with the input that drove "
                          "the plant over it (false: with the last input, an ablation)"},
    )

    validate_sensor = validate_actuation = staticmethod(_delay)

    @property
    def enabled(self) -> bool:
        return self.sensor > 0.0 or self.actuation > 0.0

    def input_lag(self, control_period_s: float) -> float:
        """How many control periods (may be fractional) a measured acceleration's interval
        lags the input held at the step before it: (sensor + actuation) / period; 0 with
        ``match_input`` off. The value for ``ResidualStep(input_lag=...)``."""
        if not self.match_input:
            return 0.0
        return round((self.sensor + self.actuation) / control_period_s, 9)


def whole_steps(delay_s: float, step_s: float, key: str) -> int:
    """``delay_s`` as a number of physics steps of ``step_s`` [s]; ConfigError if it is not a
    whole number of them (the message names the two nearest valid delays)."""
    _delay(delay_s, key)
    n = round(delay_s / step_s)
    if abs(n * step_s - delay_s) > STEP_TOLERANCE_S:
        below = math.floor(delay_s / step_s) * step_s
        raise ConfigError(
            f"bad value {delay_s!r} for {key}; delays are whole physics steps of "
            f"{step_s:g} s here: use {below:g} or {below + step_s:g}")
    return int(n)


class DelayLine:
    """The bus between a plant and its controller, with the delays of ``config`` (see module).

    ``fields``: the names of ``data``'s arrays the controller reads; ``n_inputs``: the size of
    the command (``data.ctrl``); ``physics_step_s``: the plant's timestep; ``extra(data)``: an
    optional 1-D array of further sensed values, recorded with each snapshot and read as
    ``reading.extra``.

    Per control step the robot calls :meth:`read` (the reading of now - d_s) and :meth:`issue`
    (this step's command); around every physics step :meth:`before_step` (the command due is
    put into ``data.ctrl``) and :meth:`after_step` (the new state is recorded). :meth:`prime`
    fills the past with the current state (call it once the initial state is set).
    """

    def __init__(self, config: DelayConfig, data, fields: tuple[str, ...], n_inputs: int,
                 physics_step_s: float,
                 extra: Callable[[object], np.ndarray] | None = None):
        self.config = config
        self.physics_step_s = float(physics_step_s)
        self.sensor_steps = whole_steps(config.sensor, self.physics_step_s, "delay.sensor")
        self.actuation_steps = whole_steps(config.actuation, self.physics_step_s,
                                           "delay.actuation")
        self.fields = tuple(fields)
        self._extra = extra
        self.reading = SensorSnapshot(data, self.fields)
        if extra is not None:
            self.reading.extra = np.array(extra(data), dtype=float)
        sizes = [getattr(self.reading, f).size for f in self.fields]
        if extra is not None:
            sizes.append(self.reading.extra.size)
        self._offsets = np.cumsum([0, *sizes])
        rows = self.sensor_steps + 1
        self._ring = np.zeros((rows, int(self._offsets[-1])))
        self._times = np.zeros(rows)
        self._head = 0  # the row of the newest snapshot
        # commands in flight: (due physics step, command), oldest first, at most one per
        # control step issued within the last d_a
        self.n_inputs = int(n_inputs)
        slots = self.actuation_steps + 2
        self._cmds = np.zeros((slots, self.n_inputs))
        self._due = np.zeros(slots, dtype=np.int64)
        self._first = 0  # the oldest command in flight
        self._count = 0
        self.steps = 0  # physics steps taken
        self.prime(data)

    # -- sensors -------------------------------------------------------------------------
    def _write_row(self, row: int, data) -> None:
        r, off = self._ring[row], self._offsets
        for i, name in enumerate(self.fields):
            r[off[i]:off[i + 1]] = getattr(data, name)
        if self._extra is not None:
            r[off[-2]:off[-1]] = self._extra(data)
        self._times[row] = data.time

    def prime(self, data) -> None:
        """Every stored snapshot (and the reading) becomes the current state of ``data``: the
        robot stood at its initial state before the run started."""
        for row in range(self._ring.shape[0]):
            self._write_row(row, data)
        self._copy_out(self._head)

    def _copy_out(self, row: int) -> None:
        r, off, snap = self._ring[row], self._offsets, self.reading
        for i, name in enumerate(self.fields):
            getattr(snap, name)[:] = r[off[i]:off[i + 1]]
        if self._extra is not None:
            snap.extra[:] = r[off[-2]:off[-1]]
        snap.time = float(self._times[row])

    def read(self, data) -> SensorSnapshot:
        """The reading of ``sensor_steps`` physics steps ago (``data`` itself without a sensor
        delay); ``reading.time`` says when it was taken."""
        if self.sensor_steps == 0:
            self._write_row(self._head, data)
        row = (self._head - self.sensor_steps) % self._ring.shape[0]
        self._copy_out(row)
        return self.reading

    def after_step(self, data) -> None:
        """Record the state after a physics step (the newest snapshot)."""
        self.steps += 1
        if self.sensor_steps > 0:
            self._head = (self._head + 1) % self._ring.shape[0]
            self._write_row(self._head, data)

    def update_newest(self, data) -> None:
        """Overwrite the newest snapshot with ``data`` at the same instant (e.g. after an
        ``mj_forward`` that refreshed the contacts the last physics step left stale)."""
        if self.sensor_steps > 0:
            self._write_row(self._head, data)

    # -- commands ------------------------------------------------------------------------
    def issue(self, command, data) -> None:
        """This control step's ``command``: applied now without an actuation delay, else
        queued until ``actuation_steps`` physics steps from now."""
        if self.actuation_steps == 0:
            data.ctrl[:] = command
            return
        slots = self._cmds.shape[0]
        if self._count == slots:
            raise RuntimeError("more commands in flight than the actuation delay allows: "
                               "issue() called more than once per physics step")
        k = (self._first + self._count) % slots
        self._cmds[k] = command
        self._due[k] = self.steps + self.actuation_steps
        self._count += 1

    def before_step(self, data) -> None:
        """Put the latest command that has arrived by this physics step into ``data.ctrl``."""
        if self._count == 0:
            return
        slots = self._cmds.shape[0]
        arrived = -1
        while self._count and self._due[self._first] <= self.steps:
            arrived = self._first
            self._first = (self._first + 1) % slots
            self._count -= 1
        if arrived >= 0:
            data.ctrl[:] = self._cmds[arrived]


def physics_step(model, data, latency: DelayLine | None) -> None:
    """One ``mj_step`` of the plant; with a delay line, the command due is put into
    ``data.ctrl`` before it (:meth:`DelayLine.before_step`) and the new state recorded after it
    (:meth:`DelayLine.after_step`)."""
    if latency is None:
        mujoco.mj_step(model, data)
        return
    latency.before_step(data)
    mujoco.mj_step(model, data)
    latency.after_step(data)


def build_delay_line(config: DelayConfig, data, fields: tuple[str, ...], n_inputs: int,
                     physics_step_s: float, extra=None) -> DelayLine | None:
    """A :class:`DelayLine`, or None when both delays are 0 (the robot reads and writes the
    plant directly, as without this module)."""
    if not config.enabled:
        return None
    return DelayLine(config, data, fields, n_inputs, physics_step_s, extra)
