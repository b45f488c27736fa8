"""Rapidly exponentially stabilizing control Lyapunov function (RES-CLF) of output dynamics.

For outputs with ydd = mu (after the model's a u + b), the error state eta = [y; dy] follows
the double integrator ``eta_dot = F eta + G mu``. With P from the continuous algebraic Riccati
equation ``F'P + P F - P G R^-1 G' P + Q = 0`` and ``I_eps = diag(I / eps, I)`` (Ames et al.,
2014)::

    V(eta)    = eta' P_eps eta,            P_eps = I_eps P I_eps
    V_dot     = L_f V + L_g V mu,          L_f V = eta' (F' P_eps + P_eps F) eta,
                                           L_g V = 2 eta' P_eps G
    c         = lambda_min(Q) / lambda_max(P) / eps

and ``V_dot <= -c V`` makes eta converge exponentially at a rate that grows as 1/eps. A
controller enforces it as a (slack-relaxed) linear constraint on mu, hence on u.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from resadapt.errors import ConfigError


@dataclass(frozen=True)
class RESCLF:
    """The RES-CLF of ``n`` decoupled double integrators. Build with :meth:`design`."""

    n: int
    eps: float
    P: np.ndarray  # 2n x 2n, Riccati solution for eps = 1
    P_eps: np.ndarray  # 2n x 2n
    F: np.ndarray
    G: np.ndarray
    rate: float  # c [1/s]
    K_eps: np.ndarray  # n x 2n: LQR feedback mu = -K_eps eta satisfies V_dot <= -c V

    @classmethod
    def design(cls, n: int, eps: float = 0.1, q_weight: float = 1.0, r_weight: float = 1.0,
               rate_scale: float = 1.0) -> RESCLF:
        """Design for ``n`` outputs; ``rate_scale`` multiplies c (<= 1 keeps the guarantee)."""
        if not (eps > 0.0 and q_weight > 0.0 and r_weight > 0.0 and rate_scale > 0.0):
            raise ConfigError(
                f"RES-CLF needs eps, q_weight, r_weight, rate_scale > 0; got eps={eps}, "
                f"q_weight={q_weight}, r_weight={r_weight}, rate_scale={rate_scale}"
            )
        eye, zero = np.eye(n), np.zeros((n, n))
        F = np.block([[zero, eye], [zero, zero]])
        G = np.vstack([zero, eye])
        Q = q_weight * np.eye(2 * n)
        R = r_weight * eye
        P = scipy.linalg.solve_continuous_are(F, G, Q, R)
        P = 0.5 * (P + P.T)
        i_eps = np.diag(np.concatenate([np.full(n, 1.0 / eps), np.ones(n)]))
        P_eps = i_eps @ P @ i_eps
        rate = rate_scale * q_weight / float(np.max(np.linalg.eigvalsh(P))) / eps
        K = np.linalg.solve(R, G.T @ P)  # LQR gain for eps = 1
        K_eps = K @ i_eps / eps  # mu = -(1/eps) K I_eps eta
        return cls(n, eps, P, P_eps, F, G, rate, K_eps)

    def value(self, eta: np.ndarray) -> float:
        return float(eta @ self.P_eps @ eta)

    def lie_derivatives(self, eta: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(V, L_f V, L_g V) at ``eta``: V_dot = L_f V + L_g V @ mu."""
        pe = self.P_eps @ eta
        v = float(eta @ pe)
        # F' P + P F for the double integrator: L_f V = 2 eta' P_eps F eta = 2 pe . (F eta)
        lfv = 2.0 * float(pe[: self.n] @ eta[self.n :])
        lgv = 2.0 * pe[self.n :]
        return v, lfv, lgv
