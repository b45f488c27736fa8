"""Trot controller: gait schedule, swing legs, stance force QP, and the online residual.

Per control step (500 Hz), given the estimated :class:`BaseState`:

1. learn from the last step (residual controller): the sample of step t-1 is
   ``(u_{t-1}, pdd_{t-1} - (a_bar_{t-1} u_{t-1} + b_bar_{t-1}))`` with ``u = G f`` the net
   contact wrench the QP chose at t-1 and ``pdd_{t-1} = (v_t - v_{t-1}) / dt`` the mean
   (linear, angular) world-frame trunk acceleration over [t-1, t] (paper eqs. 22-23);
2. ``pdd_des`` from PD on height, tilt and velocities (motion_imitation's gains), clipped;
3. stance forces from the QP with the nominal single-rigid-body model corrected by the
   residual, ``a = a_bar + D_res``, ``b = b_bar - g_res`` (eq. 24), with the joint-torque
   limit as QP constraints; a corrected gain that fails the gain check (``sym(a - r a_bar)``
   not positive definite, r = ``min_gain_ratio``) is replaced by the nominal gain with the
   corrected model's value at the last input as offset; swing legs follow Raibert targets
   through IK and joint PD;
4. torques ``tau = J' R' (-f)`` on stance legs, PD on swing legs.

``learn="linear"`` learns only the three linear rows (paper IV-C, hardware): the angular rows
keep the nominal model.

The residual's learner sees ``u`` in the units ``covariate_scale`` ([N] for forces, [N m] for
moments; the step's ``input_scale`` is their inverse), so its single ridge constant acts per
column as ``ridge * unit^2`` in physical units; docs/quadruped.md says how both were chosen.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from resadapt.control.gait import F_STANCE, PeriodicGait, gait_phase, schedule
from resadapt.learning.accel import FiniteDifferenceAccel, compiled_difference
from resadapt.learning.step import ResidualStep

from .actuation import actuate_at
from .body import QuadrupedBody
from .config import QuadrupedConfig
from .constants import GRAVITY
from .estimator import ST_HEIGHT, ST_TWIST, ST_YAW, BaseState, exact_state, state_views
from .packed import offsets
from .stance_qp import Q_FORCES, Q_G, StanceForceQP
from .swing import N_SWING_SETTINGS, swing_leg_torques, swing_settings


@njit(cache=True)
def nominal_model(rot, inv_mass, inv_inertia_body, out_a, out_b):
    """a_bar = blockdiag(I/m, R I_b^-1 R'), b_bar = (0, 0, -g, 0, 0, 0) (the nominal model);
    ``inv_mass`` = 1/m [1/kg], ``inv_inertia_body`` = I_b^-1 (3, 3), trunk frame."""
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
    out_b[2] = -GRAVITY


# The trunk PD's settings, in one array for the kernel: commanded height [m], heading-frame
# velocity (vx, vy [m/s], wz [rad/s]), stiffness (6), damping (6) and clip (6) on the
# (x, y, z, roll, pitch, yaw) accelerations.
P_HEIGHT, P_VX, P_VY, P_WZ, P_KP, P_KD, P_MAX = 0, 1, 2, 3, 4, 10, 16
N_PD_SETTINGS = 22


@njit(cache=True)
def desired_accel(rot, height, twist, yaw, settings, out):
    """PD on (x, y, z, tilt, yaw) in world axes; KP on x, y, yaw are zero by default.

    ``twist`` = (v_world, omega_world); ``settings`` see ``P_*``. The tilt error is the
    rotation vector taking world z to trunk z, ``(-R[1,2], R[0,2], 0)`` (roll and pitch for
    small angles, whatever the yaw).
    """
    kp, kd = settings[P_KP:P_KP + 6], settings[P_KD:P_KD + 6]
    vx_cmd, vy_cmd = settings[P_VX], settings[P_VY]
    cy, sy = math.cos(yaw), math.sin(yaw)
    vdx = cy * vx_cmd - sy * vy_cmd
    vdy = sy * vx_cmd + cy * vy_cmd
    out[0] = kd[0] * (vdx - twist[0])
    out[1] = kd[1] * (vdy - twist[1])
    out[2] = kp[2] * (settings[P_HEIGHT] - height) + kd[2] * (0.0 - twist[2])
    out[3] = kp[3] * (0.0 - (-rot[1, 2])) + kd[3] * (0.0 - twist[3])
    out[4] = kp[4] * (0.0 - rot[0, 2]) + kd[4] * (0.0 - twist[4])
    out[5] = kd[5] * (settings[P_WZ] - twist[5])
    for i in range(6):
        limit = settings[P_MAX + i]
        if out[i] > limit:
            out[i] = limit
        elif out[i] < -limit:
            out[i] = -limit


@njit(cache=True)
def stance_leg_torques(leg, jac, rot, forces, out_tau):
    """tau_leg = J' R' (-f_leg) for a stance leg: the foot pushes the ground with -f."""
    fb0 = -(rot[0, 0] * forces[3 * leg] + rot[1, 0] * forces[3 * leg + 1]
            + rot[2, 0] * forces[3 * leg + 2])
    fb1 = -(rot[0, 1] * forces[3 * leg] + rot[1, 1] * forces[3 * leg + 1]
            + rot[2, 1] * forces[3 * leg + 2])
    fb2 = -(rot[0, 2] * forces[3 * leg] + rot[1, 2] * forces[3 * leg + 1]
            + rot[2, 2] * forces[3 * leg + 2])
    for j in range(3):
        out_tau[3 * leg + j] = (jac[leg, 0, j] * fb0 + jac[leg, 1, j] * fb1
                                + jac[leg, 2, j] * fb2)


@njit(cache=True)
def stance_torques(contact, jac, rot, forces, out_tau):
    """:func:`stance_leg_torques` of every stance leg (swing legs untouched)."""
    for leg in range(4):
        if contact[leg]:
            stance_leg_torques(leg, jac, rot, forces, out_tau)


@njit(cache=True)
def leg_torques(contact, phase, start_h, rot, heading, twist, q, qd, jac, forces, g_map,
                swing, kin, out_tau, out_q_des, out_wrench):
    """All 12 joint torques and the wrench the stance forces exert.

    Stance legs: ``J' R' (-f)``; swing legs: PD toward their trajectory points (``swing``, the
    settings of :mod:`.swing`; ``kin`` the body's packed leg geometry), with the trunk
    velocity ``twist[:3]`` in the heading frame for the Raibert targets. ``out_wrench = G f``,
    the residual's input u this step.
    """
    v_body = np.dot(rot.T, twist[:3])  # BLAS products: the rounding of numpy's @
    vh_x = np.dot(heading[0], v_body)
    vh_y = np.dot(heading[1], v_body)
    for leg in range(4):
        if not contact[leg]:
            swing_leg_torques(leg, phase[leg], start_h[leg], vh_x, vh_y, twist[5], swing, kin,
                              heading, q, qd, out_tau, out_q_des)
    for leg in range(4):
        if contact[leg]:
            stance_leg_torques(leg, jac, rot, forces, out_tau)
    np.dot(g_map, forces, out_wrench)


# The controller's buffer (see :mod:`.packed`): a_bar (6, 6), b_bar (6), pdd_des (6), tau (12),
# q_des (12), the swing legs' lift-off points start_h (4, 3), the wrench G f (6), the trunk PD's
# and the swing legs' settings, the nominal inverse inertia (3, 3, trunk frame) and 1 / mass,
# the acceleration of the last labelled sample (6) and whether the last reading was fresh.
(C_A_BAR, C_B_BAR, C_PDD_DES, C_TAU, C_Q_DES, C_START_H, C_WRENCH, C_PD, C_SWING, C_INV_INERTIA,
 C_INV_MASS, C_LAST_ACCEL, C_PREV_FRESH, C_SIZE) = offsets(
    36, 6, 6, 12, 12, 12, 6, N_PD_SETTINGS, N_SWING_SETTINGS, 9, 1, 6, 1)
PLAN_LIFTED, PLAN_ACCEL = 1, 2  # plan_step's flags: a leg lifted off, an acceleration exists
_NONE, _NONE_2D = np.zeros(0), np.zeros((0, 0))  # inputs plan_step goes without
_difference = compiled_difference()  # FiniteDifferenceAccel.update's kernel


@njit(cache=True)
def plan(t, gait_times, gait_flags, state, ctrl):
    """The step's first phases in one call: the gait schedule at ``t``
    (:func:`~resadapt.control.gait.schedule`), the nominal model and the desired
    accelerations, on the buffers of the gait, the :class:`~.estimator.BaseState` and the
    controller (``C_*``). Returns True if some leg lifted off (its swing start is latched by
    the caller)."""
    lifted = schedule(t, gait_times, gait_flags)
    rot, _, _, twist, _, _, _, _, _, _ = state_views(state)
    nominal_model(rot, ctrl[C_INV_MASS], ctrl[C_INV_INERTIA:C_INV_INERTIA + 9].reshape((3, 3)),
                  ctrl[C_A_BAR:C_A_BAR + 36].reshape((6, 6)), ctrl[C_B_BAR:C_B_BAR + 6])
    desired_accel(rot, state[ST_HEIGHT], twist, state[ST_YAW], ctrl[C_PD:C_PD + N_PD_SETTINGS],
                  ctrl[C_PDD_DES:C_PDD_DES + 6])
    return lifted


@njit(cache=True)
def plan_step(t, gait_times, gait_flags, state, ctrl, qpos, qvel, kin, fd_state, fd_last,
              fd_estimate, fd_params, fresh):
    """The step up to the residual's update in one call: the exact state from the simulator's
    ``qpos``, ``qvel`` (:func:`~.estimator.exact_state`; skipped when ``qpos`` is empty: the
    state was estimated before), :func:`plan`, then the residual's label (skipped when
    ``fd_state`` is empty): the finite difference of the estimated twist
    (:meth:`~resadapt.learning.accel.FiniteDifferenceAccel.update` on its ``kernel_arrays``;
    a held reading, ``fresh`` False, enters as NaN so that the next difference spans the gap)
    and the last labelled acceleration ``C_LAST_ACCEL``, as
    :meth:`TrotController._measure_accel` does. Returns the ``PLAN_*`` flags."""
    if qpos.shape[0]:
        exact_state(qpos, qvel, kin, state)
    flags = PLAN_LIFTED if plan(t, gait_times, gait_flags, state, ctrl) else 0
    if fd_state.shape[0] == 0:
        return flags
    if fresh:
        have = _difference(state[ST_TWIST:ST_TWIST + 6], fd_state, fd_last, fd_estimate,
                           fd_params)
    else:
        have = _difference(np.full(6, np.nan), fd_state, fd_last, fd_estimate, fd_params)
    if have:
        flags |= PLAN_ACCEL
        if fresh and ctrl[C_PREV_FRESH] != 0.0:
            ctrl[C_LAST_ACCEL:C_LAST_ACCEL + 6] = fd_estimate
    ctrl[C_PREV_FRESH] = 1.0 if fresh else 0.0
    return flags


@njit(cache=True)
def legs_at(gait_times, gait_flags, state, ctrl, qp, kin, act, out_ctrl):
    """:func:`leg_torques` on the buffers of the gait, the state, the controller and the stance
    QP (its forces and grasp map); then, given a robot's actuation buffer ``act`` (empty:
    none), the motor limits and inputs ``out_ctrl`` (:func:`~.actuation.actuate_at`)."""
    rot, heading, _, twist, q, qd, _, _, jac, _ = state_views(state)
    tau = ctrl[C_TAU:C_TAU + 12]
    leg_torques(gait_flags[F_STANCE], gait_phase(gait_times, gait_flags),
                ctrl[C_START_H:C_START_H + 12].reshape((4, 3)), rot, heading, twist, q, qd, jac,
                qp[Q_FORCES:Q_FORCES + 12], qp[Q_G:Q_G + 72].reshape((6, 12)),
                ctrl[C_SWING:C_SWING + N_SWING_SETTINGS], kin, tau, ctrl[C_Q_DES:C_Q_DES + 12],
                ctrl[C_WRENCH:C_WRENCH + 6])
    if act.shape[0]:
        actuate_at(tau, act, out_ctrl)


class TrotController:
    """Computes joint torques from a :class:`BaseState`; learns through ``residual`` if given.

    ``body`` is the robot as the controller models it (nominal single rigid body, legs);
    ``torque_limit`` (12,) the joints' motor limits [N m] the stance QP respects.
    ``residual`` (a :class:`~resadapt.learning.step.ResidualStep` over the 6 wrench inputs and
    6 accelerations, or None for the nominal controller) holds the sample of the last step
    and corrects the nominal model; ``accel`` turns the estimate into the measured
    acceleration that labels it: it differences the estimated twist or, with
    ``accel_measured``, reads the IMU's ``state.accel_world`` (e.g. a
    :class:`~resadapt.learning.accel.MeasuredAccel`).
    """

    def __init__(self, config: QuadrupedConfig, dt: float, body: QuadrupedBody,
                 torque_limit: np.ndarray, residual: ResidualStep | None = None, accel=None,
                 accel_measured: bool = False):
        gains, gait = config.gains, config.gait
        self.config = config
        self.body = body
        self.dt = float(dt)
        self.gait = PeriodicGait.trot(gait.period, gait.duty)
        self._gait_times, self._gait_flags = self.gait.times, self.gait.flags
        buf = self.buf = np.zeros(C_SIZE)  # the work arrays below are views of it (C_*)
        self._inv_mass = buf[C_INV_MASS] = 1.0 / body.nominal_mass
        self._inv_inertia = buf[C_INV_INERTIA:C_INV_INERTIA + 9].reshape(3, 3)
        self._inv_inertia[:] = np.linalg.inv(body.nominal_inertia)
        self._kin = body.kinematics
        weight_n = body.nominal_mass * GRAVITY
        self.qp = StanceForceQP(gains.q_weight, gains.r_weight, gains.mu,
                                gains.fz_min_ratio * weight_n, gains.fz_max_ratio * weight_n,
                                weight_n, torque_limit if gains.torque_in_qp else math.inf)
        cmd = config.command
        self.pd_settings = buf[C_PD:C_PD + N_PD_SETTINGS]
        self.pd_settings[:P_KP] = (config.height, cmd.vx, cmd.vy, cmd.wz)
        self.pd_settings[P_KP:P_KD] = gains.kp
        self.pd_settings[P_KD:P_MAX] = gains.kd
        self.pd_settings[P_MAX:] = gains.max_accel
        target_z = -(config.height - body.foot_radius) - 0.01  # 1 cm into the ground
        self.swing_settings = buf[C_SWING:C_SWING + N_SWING_SETTINGS]
        self.swing_settings[:] = swing_settings(
            self.gait.stance_duration_s, gait.raibert_gain, target_z, gait.swing_height,
            (cmd.vx, cmd.vy), cmd.wz, np.full(3, gait.swing_kp),
            np.array([gait.swing_kd * 0.5, gait.swing_kd, gait.swing_kd]))
        # work arrays
        self.a_bar = buf[C_A_BAR:C_A_BAR + 36].reshape(6, 6)
        self.b_bar = buf[C_B_BAR:C_B_BAR + 6]
        self.a, self.b = self.a_bar, self.b_bar  # the model the QP used this step
        self.pdd_des = buf[C_PDD_DES:C_PDD_DES + 6]
        self.tau = buf[C_TAU:C_TAU + 12]
        self.q_des = buf[C_Q_DES:C_Q_DES + 12]
        self.start_h = buf[C_START_H:C_START_H + 12].reshape(4, 3)
        self.wrench = buf[C_WRENCH:C_WRENCH + 6]  # u = G f of this step
        # True: run the phases as separate calls (what profiling times); False: the fused
        # kernels (docs/quadruped.md, "Speed"), the same arithmetic in fewer calls
        self.phase_by_phase = False
        self._act = self._out_ctrl = np.zeros(0)  # the motors, once ``drive`` names them
        self.qp_failures = 0
        # the acceleration of the last labelled sample
        self.last_accel = buf[C_LAST_ACCEL:C_LAST_ACCEL + 6]
        self.last_accel[:] = np.nan
        buf[C_PREV_FRESH] = 1.0
        self.residual = residual
        self.accel = accel
        self.adapter = None  # an adaptive-control baseline (see use_baseline)
        self.accel_measured = bool(accel_measured)
        self._nan6 = np.full(6, np.nan)
        # the residual's finite difference of the twist runs inside plan_step
        self._fd = None
        if (residual is not None and isinstance(accel, FiniteDifferenceAccel)
                and not self.accel_measured):
            self._fd = accel.kernel_arrays
        self._reading = None  # see read_exact_state
        self._plan_inputs = (_NONE, _NONE, _NONE_2D) + (self._fd or (_NONE,) * 4)

    @property
    def model_fallback(self) -> bool:
        """This step's corrected gain failed the gain check (the QP used the nominal gain)."""
        return self.residual is not None and self.residual.fallback

    def use_baseline(self, adapter, accel=None) -> None:
        """Control with an adaptive-control baseline instead of the residual
        (:mod:`resadapt.robots.quadruped.baselines`): ``adapter`` sets the QP's model, shifts
        the desired accelerations and sees each step's wrench; ``accel`` differences the
        estimated twist when the adapter learns from measured accelerations."""
        self.adapter = adapter
        self.accel = accel

    def read_exact_state(self, qpos: np.ndarray, qvel: np.ndarray, kin: np.ndarray) -> None:
        """From now on, the fused step fills the state itself from the simulator's ``qpos``,
        ``qvel`` (the ground-truth estimator's arrays and kernel, ``kin`` the body's leg
        geometry) in its first compiled call; its caller skips the estimator's update while
        :attr:`reads_state`."""
        self._reading = (qpos, qvel, kin)
        self._plan_inputs = self._reading + self._plan_inputs[3:]

    @property
    def reads_state(self) -> bool:
        """:meth:`compute` reads the exact state itself (see :meth:`read_exact_state`)."""
        return self._reading is not None and not self.phase_by_phase

    def drive(self, act: np.ndarray, out_ctrl: np.ndarray) -> None:
        """From now on, each :meth:`compute` also clips its torques at the motors' limits and
        sets the motor inputs ``out_ctrl``, in the legs' compiled call: ``act`` is the robot's
        actuation buffer (limits, command, applied torque; :mod:`.actuation`)."""
        self._act, self._out_ctrl = act, out_ctrl

    def reset_swing_starts(self, state: BaseState) -> None:
        self.start_h[:] = state.foot_body @ state.heading_from_body.T

    def _measure_accel(self, state: BaseState, sample_ok: bool = True):
        """The (linear, angular) trunk acceleration over the last step: the difference of the
        estimated twist, or (``accel_measured``) the estimator's IMU reading ``accel_world``
        through ``accel`` (None until it has readings, or after a held one).

        ``sample_ok`` False: this step's reading was held (sensor fault); it is not
        differenced, so the next difference spans the gap.
        """
        reading = state.accel_world if self.accel_measured else state.twist_world
        acc = self.accel.update(reading if sample_ok else self._nan6)
        if acc is not None and sample_ok and self.buf[C_PREV_FRESH]:
            self.last_accel[:] = acc
        self.buf[C_PREV_FRESH] = float(sample_ok)
        return acc

    def _learn_and_correct(self, acc, sample_ok: bool = True) -> None:
        """Learn the held sample with the measured acceleration ``acc`` and set this step's
        corrected, gain-checked model ``a``, ``b``; the residual skips the samples whose
        acceleration spans a held reading (``sample_ok`` False)."""
        self.a, self.b = self.residual.update(acc, self.a_bar, self.b_bar, sample_ok)

    def _schedule(self, t: float, state: BaseState) -> None:
        """Gait phase at ``t``; latch the lift-off foot positions of legs starting a swing."""
        if self.gait.update(t):
            self._latch(state)

    def _latch(self, state: BaseState) -> None:
        """The swing start (heading frame) of the legs that just lifted off."""
        lifted = state.foot_body @ state.heading_from_body.T
        lift_off = self.gait.lift_off
        self.start_h[lift_off] = lifted[lift_off]

    def _nominal(self, state: BaseState) -> None:
        """Nominal single-rigid-body terms ``a_bar``, ``b_bar`` at the trunk's orientation."""
        nominal_model(state.rot, self._inv_mass, self._inv_inertia, self.a_bar, self.b_bar)

    def _legs(self, state: BaseState) -> None:
        """Swing-leg PD to the Raibert targets, stance torques ``J' R' (-f)``, wrench G f (and
        the motors, see :meth:`drive`)."""
        legs_at(self._gait_times, self._gait_flags, state.buf, self.buf, self.qp.buf, self._kin,
                self._act, self._out_ctrl)

    def compute(self, t: float, state: BaseState, sample_ok: bool = True) -> np.ndarray:
        """Torques (12,) [N m], before the actuator limit (applied too after :meth:`drive`).

        ``sample_ok`` False says ``state`` comes from a held sensor reading (a fault): the
        controller acts on it but does not learn from it (see :meth:`_measure_accel`).
        """
        phased, fd = self.phase_by_phase, self._fd
        acc = None
        if phased:
            self._schedule(t, state)
            self._nominal(state)
        else:  # (the state,) gait, nominal model, desired accelerations (, label) in one call
            flags = plan_step(t, self._gait_times, self._gait_flags, state.buf, self.buf,
                              *self._plan_inputs, sample_ok)
            if flags & PLAN_LIFTED:
                self._latch(state)
            if flags & PLAN_ACCEL:
                acc = fd[2]  # the difference's estimate, read before the next step
        if self.accel is not None and (phased or fd is None):
            acc = self._measure_accel(state, sample_ok)
        contact = self.gait.in_stance
        residual, adapter = self.residual, self.adapter
        if residual is not None:
            self._learn_and_correct(acc, sample_ok)
        elif adapter is not None:
            self.a, self.b = adapter.model(state, acc, self.a_bar, self.b_bar, sample_ok)
        if phased:
            desired_accel(state.rot, state.height_m, state.twist_world, state.yaw,
                          self.pd_settings, self.pdd_des)
        if adapter is not None:
            adapter.shift(state, self.pdd_des)
        result = self.qp.solve(self.a, self.b, state, contact, self.pdd_des)
        if not result.found:
            self.qp_failures += 1
        if phased:
            self._legs(state)
        else:
            legs_at(self._gait_times, self._gait_flags, state.buf, self.buf, self.qp.buf,
                    self._kin, self._act, self._out_ctrl)
        if residual is not None:
            residual.hold(self.wrench)  # learned at the next step, once its pdd is measured
        elif adapter is not None:
            adapter.hold(self.wrench, self.a_bar, self.b_bar)
        return self.tau
