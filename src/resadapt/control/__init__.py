"""Controller pieces shared by robots: QP build/solve, CLF design, gaits."""

from resadapt import _compiled  # noqa: F401  (locks numba's cache index: see there)
from resadapt.control.qp import InPlaceQP, QPResult, QuadraticProgram, solve_qp

__all__ = ["InPlaceQP", "QuadraticProgram", "QPResult", "solve_qp"]
