"""One loop that steps a plant and a controller, records, and detects falls."""

from resadapt.sim.loop import LoopResult, Robot, run_loop

__all__ = ["LoopResult", "Robot", "run_loop"]
