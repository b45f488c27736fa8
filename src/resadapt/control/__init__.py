"""Controller pieces shared by robots: QP build/solve, CLF design, gaits."""

from resadapt.control.qp import InPlaceQP, QPResult, QuadraticProgram, solve_qp

__all__ = ["InPlaceQP", "QuadraticProgram", "QPResult", "solve_qp"]
