"""The single-rigid-body residual with the roll row in a window of its own (``roll_unit``).

The learner's covariate units (``covariate_scale``) set its ridge per column, the same in every
row. At 12 kg the roll row needs a roll gain a third of the nominal one (the plant's I_xx is
0.215 kg m^2 against the nominal 0.068), which the 1.5 N m roll-moment unit's ridge does not
let the window learn; a smaller unit for every row lets the other rows' weights on the roll
moment loose too (measured: the no-payload A1 then falls under 60-100 N lateral pushes).
Here the roll row is fitted by its own sliding window, with the roll moment in ``roll_unit``
and the other columns in the shared units; the other five rows by one window in the shared
units. One gain check acts on the assembled model (docs/results/roll.md).
"""

from __future__ import annotations

import numpy as np

from resadapt.learning.step import GATE_REFUSED, GATE_SHRUNK, GATE_USED, ResidualStep

ROLL = 3
# the rows of each step's model, in the full model's row order: the five rows first, roll last
# (the main step learns its first five); roll first (the roll step learns its first)
MAIN_ROWS = np.array([0, 1, 2, 4, 5, 3])
ROLL_ROWS = np.array([3, 0, 1, 2, 4, 5])


class RollSplitResidual:
    """Two :class:`ResidualStep` s, five rows and the roll row, seen as one (the controller's
    ``update`` / ``hold`` and the run's counters and channels). ``main`` and ``roll`` are built
    without a gain check; ``gain_check(a_bar, a)`` acts on the assembled model, with the step's
    own fallback (nominal gain, the corrected model's value at the held input as offset)."""

    def __init__(self, main: ResidualStep, roll: ResidualStep, gain_check,
                 min_roll_gain: float = 0.0):
        self.main, self.roll = main, roll
        self.gain_check = gain_check
        # a heavier or wider-loaded trunk only lowers the roll gain 1 / I_xx, by at most the
        # inertia ratio ever carried: a learned gain below min_roll_gain x nominal is a push or
        # a stale reading mistaken for dynamics, so the roll row alone falls back
        self.min_roll_gain = float(min_roll_gain)
        self.roll_fallback = False
        self.roll_fallbacks = 0
        self.a = np.zeros((6, 6))
        self.b = np.zeros(6)
        self._a_bar = {name: np.zeros((6, 6)) for name in ("main", "roll")}
        self._b_bar = {name: np.zeros(6) for name in ("main", "roll")}
        self._acc = {name: np.zeros(6) for name in ("main", "roll")}
        self.fallback = False
        self.fallbacks = 0

    def update(self, ydd, a_bar, b_bar, fresh: bool = True):
        """Both steps learn their rows of the held sample; the assembled, gain-checked model."""
        out = {}
        for name, rows, step in (("main", MAIN_ROWS, self.main), ("roll", ROLL_ROWS, self.roll)):
            np.take(a_bar, rows, axis=0, out=self._a_bar[name])
            np.take(b_bar, rows, axis=0, out=self._b_bar[name])
            acc = None
            if ydd is not None:
                acc = np.take(ydd, rows, out=self._acc[name])
            out[name] = step.update(acc, self._a_bar[name], self._b_bar[name], fresh)
        a_main, b_main = out["main"]
        a_roll, b_roll = out["roll"]
        self.a[MAIN_ROWS] = a_main
        self.b[MAIN_ROWS] = b_main
        self.a[ROLL] = a_roll[0]
        self.b[ROLL] = b_roll[0]
        self.roll_fallback = (self.min_roll_gain > 0.0
                              and self.a[ROLL, ROLL] < self.min_roll_gain * a_bar[ROLL, ROLL])
        if self.roll_fallback:
            # the roll row's nominal gain, with the corrected row's value at the held input
            self.roll_fallbacks += 1
            self.b[ROLL] += (self.a[ROLL] - a_bar[ROLL]) @ self.roll.u_held
            self.a[ROLL] = a_bar[ROLL]
        self.fallback = not self.gain_check(a_bar, self.a)
        if self.fallback:
            self.fallbacks += 1
            self.b += (self.a - a_bar) @ self.main.u_held
            self.a[:] = a_bar
        return self.a, self.b

    def hold(self, u) -> None:
        self.main.hold(u)
        self.roll.hold(u)

    # -- what the run reads -------------------------------------------------------------------
    def _rows(self, main_values, roll_value) -> np.ndarray:
        out = np.zeros((6,) + np.shape(roll_value))
        out[MAIN_ROWS[:5]] = main_values
        out[ROLL] = roll_value
        return out

    def a_res(self) -> np.ndarray:
        """The learned correction of a (6 x 6), model units."""
        return self._rows(self.main.a_res()[:5], self.roll.a_res()[0])

    def b_res(self) -> np.ndarray:
        """The learned correction of b (6,)."""
        return self._rows(self.main.b_res()[:5], self.roll.b_res()[0])

    def parameter_norms(self) -> tuple[float, float]:
        """(|weight|, |bias|) over both steps, each in its own learner's units."""
        (wm, bm), (wr, br) = self.main.parameter_norms(), self.roll.parameter_norms()
        return float(np.hypot(wm, wr)), float(np.hypot(bm, br))

    def diagnostics(self) -> dict[str, float]:
        """The five rows' window excitation (the shared units); the innovation of both steps'
        rows; refused if either step refused its sample."""
        main, roll = self.main, self.roll
        states = (main.gate_state, roll.gate_state)
        gate = (GATE_REFUSED if GATE_REFUSED in states
                else GATE_SHRUNK if GATE_SHRUNK in states else GATE_USED)
        return {"residual_excitation": main.excitation,
                "residual_innovation": float(np.hypot(main.innovation, roll.innovation)),
                "residual_gate": float(gate)}

    @property
    def rejected_samples(self) -> int:
        return self.main.rejected_samples

    @property
    def learned(self) -> int:
        return self.main.learned

    @property
    def refused(self) -> int:
        return self.main.refused

    @property
    def skipped(self) -> int:
        return self.main.skipped

    @property
    def ready(self) -> bool:
        return self.main.ready and self.roll.ready
