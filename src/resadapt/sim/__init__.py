"""One loop that steps a plant and a controller, records, and detects falls."""

from resadapt import _compiled  # noqa: F401  (locks numba's cache index: see there)
from resadapt.sim.loop import LoopResult, Robot, run_loop

__all__ = ["LoopResult", "Robot", "run_loop"]
