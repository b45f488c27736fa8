"""``identification``: online identification of the trunk's mass, CoM offset and inertia.

The model the QP uses is the rigid-body model of
:func:`resadapt.control.adaptive.rigid_body_model` with identified parameters instead of the
nominal ones (mass 11.02 kg, CoM at the trunk origin, diag(0.068, 0.228, 0.256)). The ten
inertial parameters pi = (m, m c, I_O) in the trunk frame are linear in the Newton-Euler
equations about the trunk origin (:func:`resadapt.control.adaptive.rigid_body_regressor`):
each control step the last step's wrench u = G f (the QP's), the measured acceleration over
that step (finite difference of the estimated twist, the residual's label source) and the
angular velocity give six equations, weighted by their noise (``force_noise``,
``moment_noise``), and exponentially weighted recursive least squares updates pi (forgetting
``forgetting``, the prior N(pi_nominal, diag(prior std^2)) as P_0: the recursive form of the
ridge-regularised least squares that parameter-identification papers such as Haack et al.
2025 run on a Go2, there with a Kalman filter on the same parameters). The estimate is
projected onto physically meaningful values before it enters the model (mass >= 20 % of the
nominal, |c| <= ``max_com_offset``, I_c's eigenvalues >= 10 % of the nominal's smallest).
A trace cap on P stops it from growing without bound in directions the gait does not excite
(the classic covariance wind-up of forgetting-factor RLS).
"""

from __future__ import annotations

import numpy as np

from resadapt.control.adaptive.rigid_body import rigid_body_model, rigid_body_regressor
from resadapt.learning.step import MovingAverage

from .._jit import kernel
from ..constants import GRAVITY, NOMINAL_INERTIA_BODY, NOMINAL_MASS_KG
from .settings import IdentificationConfig

_GRAVITY_WORLD = np.array([0.0, 0.0, -GRAVITY])


@kernel
def weighted_rls_update(y_rows, target, row_weight, forgetting, trace_cap, theta, p, pphi):
    """One vector sample as sequential scalar updates (row r scaled by ``row_weight[r]``): P
    stays symmetric and no matrix is inverted; the forgetting ``forgetting`` is spread over
    the rows and skipped while trace(P) exceeds ``trace_cap`` (no covariance wind-up)."""
    n = theta.shape[0]
    lam = forgetting ** (1.0 / y_rows.shape[0])
    for r in range(y_rows.shape[0]):
        w = row_weight[r]
        denom = lam
        err = target[r] * w
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += p[i, j] * y_rows[r, j]
            pphi[i] = s * w
            denom += y_rows[r, i] * w * pphi[i]
            err -= y_rows[r, i] * w * theta[i]
        for i in range(n):
            theta[i] += pphi[i] / denom * err
        trace = 0.0
        for i in range(n):
            for j in range(n):
                p[i, j] -= pphi[i] * pphi[j] / denom
            trace += p[i, i]
        if trace < trace_cap:
            for i in range(n):
                for j in range(n):
                    p[i, j] /= lam


@kernel
def inertia_about_com(pi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(m, c, I_c) of pi = (m, m c, I_O entries xx, yy, zz, xy, xz, yz), body frame."""
    m = pi[0]
    c = pi[1:4] / m
    xx, yy, zz, xy, xz, yz = pi[4], pi[5], pi[6], pi[7], pi[8], pi[9]
    i_o = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return m, c, i_o - m * ((c @ c) * np.eye(3) - np.outer(c, c))


@kernel
def projected_parameters(pi, min_mass, max_com, s, s_inv, min_ratio):
    """(m, c, I_c) of ``pi`` projected onto physical values: m >= ``min_mass``, |c| <=
    ``max_com``, I_c >= ``min_ratio`` I_nominal in the Loewner order (S = I_nominal^(-1/2):
    the eigenvalues of S I_c S clamped at ``min_ratio``)."""
    m, c, i_c = inertia_about_com(pi)
    m = max(m, min_mass)
    norm = np.sqrt(c @ c)
    if norm > max_com:
        c = c * (max_com / norm)
    vals, vecs = np.linalg.eigh(s @ (0.5 * (i_c + i_c.T)) @ s)
    vals = np.maximum(vals, min_ratio)
    i_c = s_inv @ ((vecs * vals) @ vecs.T) @ s_inv
    return m, c, i_c


class OnlineIdentification:
    """RLS on the ten rigid-body parameters feeding the QP's model (see module)."""

    needs_accel = True

    def __init__(self, config: IdentificationConfig, label_average: int = 1,
                 nominal_mass: float = NOMINAL_MASS_KG,
                 nominal_inertia: np.ndarray = NOMINAL_INERTIA_BODY):
        self.config = config
        # the Kalman estimator's velocity is a moving average over ``label_average`` steps, so
        # its difference is the window's mean acceleration: the wrench and angular velocity of
        # the equations are averaged over the same window (a linear filter on both sides of
        # the force equations, and to first order of the moment equations)
        self._average = MovingAverage(12, label_average) if label_average > 1 else None
        self._sample = np.zeros(12)
        self.forgetting = float(config.forgetting)
        nominal_inertia = np.asarray(nominal_inertia, dtype=float)
        self.pi = np.array([nominal_mass, 0.0, 0.0, 0.0, nominal_inertia[0, 0],
                            nominal_inertia[1, 1], nominal_inertia[2, 2], nominal_inertia[0, 1],
                            nominal_inertia[0, 2], nominal_inertia[1, 2]])
        std = np.array([config.prior_mass_std] + [config.prior_moment_std] * 3
                       + [config.prior_inertia_std] * 6)
        self.p = np.diag(std ** 2)
        self.trace_cap = 100.0 * float(np.trace(self.p))
        self.row_weight = 1.0 / np.array([config.force_noise] * 3 + [config.moment_noise] * 3)
        self.min_mass = 0.2 * nominal_mass
        self.min_inertia = float(config.min_inertia_ratio)
        vals, vecs = np.linalg.eigh(nominal_inertia)
        self._s = (vecs / np.sqrt(vals)) @ vecs.T  # I_nominal^(-1/2)
        self._s_inv = (vecs * np.sqrt(vals)) @ vecs.T
        self.a = np.zeros((6, 6))
        self.b = np.zeros(6)
        self._y = np.zeros((6, 10))
        self._pphi = np.zeros(10)
        self._rot_prev = np.eye(3)
        self._omega_prev = np.zeros(3)
        self._u_prev = np.zeros(6)
        self._have_prev = False
        self.learned = 0
        self.refused = 0
        self.channels = {"model_mass": np.zeros(1), "model_com": np.zeros(3)}

    def learn(self, acc: np.ndarray) -> None:
        """One sample: the held (rotation, angular velocity, wrench) and the acceleration
        measured over the step that followed."""
        rt = self._rot_prev.T
        lin = rt @ (acc[:3] - _GRAVITY_WORLD)
        alpha = rt @ acc[3:]
        omega = rt @ self._omega_prev
        u = self._u_prev
        wrench = np.concatenate((rt @ u[:3], rt @ u[3:]))
        if self._average is not None:
            self._sample[:6] = wrench
            self._sample[6:9] = omega
            mean = self._average.push(self._sample)
            wrench, omega = mean[:6].copy(), mean[6:9].copy()
        rigid_body_regressor(lin, alpha, omega, self._y)
        if not (np.isfinite(self._y).all() and np.isfinite(wrench).all()):
            self.refused += 1
            return
        weighted_rls_update(self._y, wrench, self.row_weight, self.forgetting, self.trace_cap,
                            self.pi, self.p, self._pphi)
        self.learned += 1

    def parameters(self) -> tuple[float, np.ndarray, np.ndarray]:
        """The identified (m, c, I_c), body frame, projected onto meaningful values."""
        return projected_parameters(self.pi, self.min_mass, self.config.max_com_offset, self._s,
                                    self._s_inv, self.min_inertia)

    def model(self, state, acc, a_bar, b_bar, sample_ok):
        if acc is not None and sample_ok and self._have_prev:
            self.learn(acc)
        m, c, i_c = self.parameters()
        rot = state.rot
        rigid_body_model(m, rot @ c, rot @ i_c @ rot.T, state.omega_world, GRAVITY, self.a,
                         self.b)
        self._rot_prev[:] = rot
        self._omega_prev[:] = state.omega_world
        self.channels["model_mass"][0] = m
        self.channels["model_com"][:] = c
        return self.a, self.b

    def hold(self, wrench, a_bar, b_bar) -> None:
        self._u_prev[:] = wrench
        self._have_prev = True

    def shift(self, state, pdd_des) -> None:
        pass
