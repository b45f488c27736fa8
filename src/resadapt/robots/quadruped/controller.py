"""Trot controller: gait schedule, swing legs, stance force QP, and the online residual.

Per control step (500 Hz), given the estimated :class:`BaseState`:

1. learn from the last step (residual controller): label = pdd - (a_bar u + b_bar) with
   ``u = G f`` the last net contact wrench and pdd the finite-differenced (linear, angular)
   world-frame trunk velocity (paper eqs. 22-23);
2. ``pdd_des`` from PD on height, tilt and velocities (motion_imitation's gains), clipped;
3. stance forces from the QP with the nominal single-rigid-body model, corrected by the
   residual (eq. 24); swing legs follow Raibert targets through IK and joint PD;
4. torques ``tau = J' R' (-f)`` on stance legs, PD on swing legs, clipped to the limit.

``learn="linear"`` learns only the three linear rows (paper IV-C, hardware): the angular rows
keep the nominal model.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from resadapt.control.gait import PeriodicGait

from .config import QuadrupedConfig
from .constants import FOOT_RADIUS_M, GRAVITY, NOMINAL_INERTIA_BODY, NOMINAL_MASS_KG
from .estimator import BaseState, MovingAverage
from .stance_qp import StanceForceQP
from .swing import NEUTRAL_FEET_BODY, swing_torques


@njit(cache=True)
def nominal_model(rot, inv_mass, inv_inertia_body, gravity, out_a, out_b):
    """a_bar = blockdiag(I/m, R I_b^-1 R'), b_bar = (0, 0, -g, 0, 0, 0)."""
    for i in range(6):
        out_b[i] = 0.0
        for j in range(6):
            out_a[i, j] = 0.0
    for i in range(3):
        out_a[i, i] = inv_mass
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += rot[i, k] * inv_inertia_body[k, m] * rot[j, m]
            out_a[3 + i, 3 + j] = s
    out_b[2] = -gravity


@njit(cache=True)
def desired_accel(rot, height, v_world, omega_world, yaw, height_cmd, v_cmd_h, wz_cmd, kp, kd,
                  max_acc, out):
    """PD on (x, y, z, tilt, yaw) in world axes; KP on x, y, yaw are zero by default.

    The tilt error is the rotation vector taking world z to trunk z, ``(-R[1,2], R[0,2], 0)``
    (roll and pitch for small angles, whatever the yaw).
    """
    cy, sy = math.cos(yaw), math.sin(yaw)
    vdx = cy * v_cmd_h[0] - sy * v_cmd_h[1]
    vdy = sy * v_cmd_h[0] + cy * v_cmd_h[1]
    out[0] = kd[0] * (vdx - v_world[0])
    out[1] = kd[1] * (vdy - v_world[1])
    out[2] = kp[2] * (height_cmd - height) + kd[2] * (0.0 - v_world[2])
    out[3] = kp[3] * (0.0 - (-rot[1, 2])) + kd[3] * (0.0 - omega_world[0])
    out[4] = kp[4] * (0.0 - rot[0, 2]) + kd[4] * (0.0 - omega_world[1])
    out[5] = kd[5] * (wz_cmd - omega_world[2])
    for i in range(6):
        if out[i] > max_acc[i]:
            out[i] = max_acc[i]
        elif out[i] < -max_acc[i]:
            out[i] = -max_acc[i]


@njit(cache=True)
def stance_torques(contact, jac, rot, forces, out_tau):
    """tau_leg = J' R' (-f_leg) for stance legs: the foot pushes the ground with -f."""
    for leg in range(4):
        if not contact[leg]:
            continue
        fb0 = -(rot[0, 0] * forces[3 * leg] + rot[1, 0] * forces[3 * leg + 1]
                + rot[2, 0] * forces[3 * leg + 2])
        fb1 = -(rot[0, 1] * forces[3 * leg] + rot[1, 1] * forces[3 * leg + 1]
                + rot[2, 1] * forces[3 * leg + 2])
        fb2 = -(rot[0, 2] * forces[3 * leg] + rot[1, 2] * forces[3 * leg + 1]
                + rot[2, 2] * forces[3 * leg + 2])
        for j in range(3):
            out_tau[3 * leg + j] = (jac[leg, 0, j] * fb0 + jac[leg, 1, j] * fb1
                                    + jac[leg, 2, j] * fb2)


class TrotController:
    """Computes joint torques from a :class:`BaseState`; holds the residual when learning."""

    def __init__(self, config: QuadrupedConfig, dt: float, residual=None, accel=None,
                 learn_rows: int = 6, label_window: int = 1):
        gains, gait = config.gains, config.gait
        self.config = config
        self.dt = float(dt)
        self.gait = PeriodicGait.trot(gait.period, gait.duty)
        weight_n = NOMINAL_MASS_KG * GRAVITY
        self.qp = StanceForceQP(gains.q_weight, gains.r_weight, gains.mu,
                                gains.fz_min_ratio * weight_n, gains.fz_max_ratio * weight_n,
                                weight_n)
        self.kp = np.array(gains.kp, dtype=float)
        self.kd = np.array(gains.kd, dtype=float)
        self.max_acc = np.array(gains.max_accel, dtype=float)
        self.swing_kp = np.full(3, gait.swing_kp)
        self.swing_kd = np.array([gait.swing_kd * 0.5, gait.swing_kd, gait.swing_kd])
        self.inv_mass = 1.0 / NOMINAL_MASS_KG
        self.inv_inertia_body = np.linalg.inv(NOMINAL_INERTIA_BODY)
        self._sqrt_mass = math.sqrt(NOMINAL_MASS_KG)
        evals, evecs = np.linalg.eigh(NOMINAL_INERTIA_BODY)
        self._sqrt_inertia_body = evecs @ np.diag(np.sqrt(evals)) @ evecs.T
        self._sqrt_nominal = np.zeros((6, 6))
        self.height_cmd = float(config.height)
        self.v_cmd_h = np.array([config.command.vx, config.command.vy])
        self.wz_cmd = float(config.command.wz)
        self.target_z = -(self.height_cmd - FOOT_RADIUS_M) - 0.01
        self.residual = residual
        self.accel = accel
        self.learn_rows = int(learn_rows)
        # The residual sees u in scaled units (force / force_scale, moment / moment_scale), so
        # one ridge constant regularizes force and moment columns alike.
        self.u_scale = np.array([1.0 / config.force_scale] * 3 + [1.0 / config.moment_scale] * 3)
        self._a_scaled = np.zeros((6, 6))
        self._u_scaled = np.zeros(6)
        # work arrays
        self.a_bar = np.zeros((6, 6))
        self.b_bar = np.zeros(6)
        self.a = np.zeros((6, 6))
        self.b = np.zeros(6)
        self.pdd_des = np.zeros(6)
        self.velocity6 = np.zeros(6)
        self.tau = np.zeros(12)
        self.q_des = np.zeros(12)
        self.start_h = np.zeros((4, 3))
        self.v_h = np.zeros(2)
        self.swing = np.zeros(4, dtype=bool)
        self.wrench = np.zeros(6)  # u = G f of this step
        self._prev_u = np.zeros(6)
        self._prev_a = np.zeros((6, 6))
        self._prev_b = np.zeros(6)
        self._have_prev = False
        cutoff = float(config.label_cutoff_hz)
        self._alpha = 1.0 if cutoff <= 0 else dt / (dt + 1.0 / (2.0 * math.pi * cutoff))
        self._u_f = np.zeros(6)
        self._acc_f = np.zeros(6)
        self._pred_f = np.zeros(6)
        self._b_eff = np.zeros(6)
        self._filter_started = False
        # When the velocity estimate is a moving average (Kalman estimator), its difference is
        # the window's mean acceleration: average u and the nominal prediction alike.
        self._avg_u = MovingAverage(6, label_window) if label_window > 1 else None
        self._avg_pred = MovingAverage(6, label_window) if label_window > 1 else None
        self.last_accel = np.full(6, np.nan)
        self.qp_failures = 0
        self.rejected_models = 0  # steps where D_bar + D_res was not positive definite
        self.min_gain_ratio = float(config.min_gain_ratio)
        self._sym = np.zeros((6, 6))

    def _sensible(self, a, rot) -> bool:
        """Is D_bar + D_res still a positive definite gain, measured against the nominal?

        Checks the smallest eigenvalue of the symmetric part of ``S a S`` with
        ``S = a_bar^(-1/2) = blockdiag(sqrt(m) I, R sqrt(I_b) R')`` (unit-free: 1 for the nominal
        model) against ``min_gain_ratio``. The paper requires positive definiteness.
        """
        if self.min_gain_ratio <= 0:
            return True
        sc = self._sqrt_nominal
        sc[:3, :3] = self._sqrt_mass * np.eye(3)
        sc[3:, 3:] = rot @ self._sqrt_inertia_body @ rot.T
        m = sc @ a @ sc
        np.add(m, m.T, out=self._sym)
        self._sym *= 0.5
        return bool(np.linalg.eigvalsh(self._sym)[0] > self.min_gain_ratio)

    def reset_swing_starts(self, state: BaseState) -> None:
        self.start_h[:] = state.foot_body @ state.heading_from_body.T

    def _learn(self, state: BaseState) -> None:
        self.velocity6[:3] = state.v_world
        self.velocity6[3:] = state.omega_world
        acc = self.accel.update(self.velocity6)
        if acc is None or not self._have_prev:
            return
        self.last_accel[:] = acc
        r = self.learn_rows
        if self._avg_u is not None:
            pred = self._prev_a @ self._prev_u + self._prev_b
            u_avg = self._avg_u.push(self._prev_u)
            pred_avg = self._avg_pred.push(pred)
            self._b_eff[:] = pred_avg - self._prev_a @ u_avg
            np.multiply(u_avg, self.u_scale, out=self._u_scaled)
            np.divide(self._prev_a, self.u_scale, out=self._a_scaled)
            self.residual.learn(self._u_scaled, acc[:r], self._a_scaled[:r], self._b_eff[:r])
            return
        if self._alpha >= 1.0:
            np.multiply(self._prev_u, self.u_scale, out=self._u_scaled)
            np.divide(self._prev_a, self.u_scale, out=self._a_scaled)
            self.residual.learn(self._u_scaled, acc[:r], self._a_scaled[:r], self._prev_b[:r])
            return
        # Same low-pass on both sides of  pdd = a u + b:  label = LPF(pdd) - LPF(a_bar u + b_bar),
        # covariate LPF(u); passed as (u_f, pdd_f, a_bar, b_eff) with a_bar u_f + b_eff = LPF(pred).
        pred = self._prev_a @ self._prev_u + self._prev_b
        if not self._filter_started:
            self._u_f[:] = self._prev_u
            self._acc_f[:] = acc
            self._pred_f[:] = pred
            self._filter_started = True
        else:
            al = self._alpha
            self._u_f += al * (self._prev_u - self._u_f)
            self._acc_f += al * (acc - self._acc_f)
            self._pred_f += al * (pred - self._pred_f)
        self._b_eff[:] = self._pred_f - self._prev_a @ self._u_f
        np.multiply(self._u_f, self.u_scale, out=self._u_scaled)
        np.divide(self._prev_a, self.u_scale, out=self._a_scaled)
        self.residual.learn(self._u_scaled, self._acc_f[:r], self._a_scaled[:r], self._b_eff[:r])

    def compute(self, t: float, state: BaseState) -> np.ndarray:
        """Torques (12,) [N m], before the actuator limit."""
        gait = self.gait
        gait.update(t)
        contact = gait.in_stance
        if gait.lift_off.any():
            lifted = state.foot_body @ state.heading_from_body.T
            self.start_h[gait.lift_off] = lifted[gait.lift_off]
        if self.residual is not None:
            self._learn(state)
        nominal_model(state.rot, self.inv_mass, self.inv_inertia_body, GRAVITY, self.a_bar,
                      self.b_bar)
        if self.residual is not None:
            r = self.learn_rows
            np.divide(self.a_bar, self.u_scale, out=self._a_scaled)
            a_r, b_r = self.residual.correct(self._a_scaled[:r], self.b_bar[:r])
            self.a[:] = self.a_bar
            self.b[:] = self.b_bar
            np.multiply(a_r, self.u_scale, out=self.a[:r])
            self.b[:r] = b_r
            if not self._sensible(self.a, state.rot):
                # D_bar + D_res lost positive definiteness: keep the nominal gain and use the
                # residual's value at the last operating point as a pure bias (first order).
                self.rejected_models += 1
                self.b[:r] += self.a[:r] @ self._prev_u - self.a_bar[:r] @ self._prev_u
                self.a[:] = self.a_bar
            a, b = self.a, self.b
        else:
            a, b = self.a_bar, self.b_bar
        desired_accel(state.rot, state.height_m, state.v_world, state.omega_world, state.yaw,
                      self.height_cmd, self.v_cmd_h, self.wz_cmd, self.kp, self.kd, self.max_acc,
                      self.pdd_des)
        result = self.qp.solve(a, b, state.foot_world, contact, self.pdd_des)
        if not result.found:
            self.qp_failures += 1
        forces = self.qp.forces
        self.wrench[:] = self.qp.G @ forces
        # Swing legs.
        np.logical_not(contact, out=self.swing)
        hfb = state.heading_from_body
        self.v_h[0] = hfb[0] @ (state.rot.T @ state.v_world)
        self.v_h[1] = hfb[1] @ (state.rot.T @ state.v_world)
        swing_torques(self.swing, gait.phase, self.start_h, self.v_h, state.omega_world[2],
                      self.v_cmd_h, self.wz_cmd, gait.stance_duration_s,
                      self.config.gait.raibert_gain, self.target_z, self.config.gait.swing_height,
                      hfb.T, state.q, state.qd, self.swing_kp, self.swing_kd, NEUTRAL_FEET_BODY,
                      self.tau, self.q_des)
        stance_torques(contact, state.jac, state.rot, forces, self.tau)
        # Remember this step's sample for learning at the next step.
        if self.residual is not None:
            self._prev_u[:] = self.wrench
            self._prev_a[:] = self.a_bar
            self._prev_b[:] = self.b_bar
            self._have_prev = True
        return self.tau
