"""Controller pieces shared by robots: QP build/solve, CLF design, gaits."""

from resadapt.control.qp import QPResult, QuadraticProgram, solve_qp

__all__ = ["QuadraticProgram", "QPResult", "solve_qp"]
