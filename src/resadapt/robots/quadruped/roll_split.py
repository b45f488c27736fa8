"""The single-rigid-body residual with the roll row in a window of its own (``roll_unit``).

The learner's covariate units (``covariate_scale``) set its ridge per column, the same in every
row. At 12 kg the roll row needs a roll gain a third of the nominal one (the plant's I_xx is
0.215 kg m^2 against the nominal 0.068), which the 1.5 N m roll-moment unit's ridge does not
let the window learn; a smaller unit for every row lets the other rows' weights on the roll
moment loose too (measured: the no-payload A1 then falls under 60-100 N lateral pushes).
Here the roll row is fitted by its own sliding window, with the roll moment in ``roll_unit``
and the other columns in the shared units; the other five rows by one window in the shared
units. One gain check acts on the assembled model (docs/results/roll.md). The mechanics are
the library's :class:`~resadapt.learning.split.SplitResidualStep` (one compiled call per step).
"""

from __future__ import annotations

from resadapt.learning.split import SplitResidualStep
from resadapt.learning.step import ResidualStep

ROLL = 3
FIVE_ROWS = (0, 1, 2, 4, 5)


class RollSplitResidual(SplitResidualStep):
    """A :class:`SplitResidualStep` of two groups: ``main`` the five rows (x, y, z, pitch, yaw
    accelerations) and ``roll`` the roll row, both built without a gain check; ``gain_check``
    acts on the assembled model.

    ``min_roll_gain`` > 0: a heavier or wider-loaded trunk only lowers the roll gain 1 / I_xx,
    by at most the inertia ratio ever carried; a learned gain below ``min_roll_gain`` x nominal
    is a push or a stale reading mistaken for dynamics, so the roll row alone falls back (its
    nominal gain, the corrected row's value at the held input as offset)."""

    def __init__(self, main: ResidualStep, roll: ResidualStep, gain_check,
                 min_roll_gain: float = 0.0, backend: str = "auto"):
        self.min_roll_gain = min_roll_gain
        super().__init__((main, roll), (FIVE_ROWS, (ROLL,)), gain_check,
                         floors=(0.0, min_roll_gain), backend=backend)

    @property
    def main(self) -> ResidualStep:
        """The step of the five rows (its learner's units: ``covariate_scale``)."""
        return self.steps[0]

    @property
    def roll(self) -> ResidualStep:
        """The roll row's step (the roll moment in ``roll_unit``)."""
        return self.steps[1]

    @property
    def roll_fallback(self) -> bool:
        """This step's learned roll gain was below ``min_roll_gain`` x nominal."""
        return self.floor_fallback[1]

    @property
    def roll_fallbacks(self) -> int:
        """Steps whose learned roll gain was below ``min_roll_gain`` x nominal."""
        return self.floor_fallbacks[1]
