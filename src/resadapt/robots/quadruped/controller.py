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
import time

import numpy as np

from resadapt._compiled import stamp
from resadapt.control.gait import F_STANCE, PeriodicGait, gait_phase, schedule
from resadapt.control.qp import D_SIZE, daqp_accepted, daqp_call_table
from resadapt.learning._split_kernels import split_kernel
from resadapt.learning._step_kernels import update_kernel
from resadapt.learning._step_layout import (
    EV_FRESH,
    EV_HAVE_YDD,
    EV_HELD,
    EV_USABLE,
    P_EVENT,
    P_HAVE_HELD,
)
from resadapt.learning.accel import FiniteDifferenceAccel, compiled_difference
from resadapt.learning.split import SplitResidualStep, row_orders
from resadapt.learning.step import ResidualStep
from resadapt.sim.mujoco_c import address, bool_matrix, f64_array, f64_matrix, i64_array

from ._jit import kernel
from .actuation import actuate_at
from .body import N_KIN, QuadrupedBody
from .config import QuadrupedConfig
from .constants import GRAVITY
from .estimator import (
    ST_HEIGHT,
    ST_SIZE,
    ST_TWIST,
    ST_YAW,
    BaseState,
    exact_state,
    state_views,
)
from .packed import offsets
from .roll_split import FIVE_ROWS, ROLL
from .stance_qp import (
    Q_EXITFLAG,
    Q_FINITE,
    Q_FORCES,
    Q_G,
    Q_ITERATIONS,
    Q_OUTCOME_PENDING,
    Q_SIZE,
    Q_SOLVE_S,
    StanceForceQP,
    fill_stance_qp_at,
)
from .swing import N_SWING_SETTINGS, swing_leg_torques, swing_settings


@kernel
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


@kernel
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


@kernel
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


@kernel
def stance_torques(contact, jac, rot, forces, out_tau):
    """:func:`stance_leg_torques` of every stance leg (swing legs untouched)."""
    for leg in range(4):
        if contact[leg]:
            stance_leg_torques(leg, jac, rot, forces, out_tau)


@kernel
def leg_torques(contact, phase, start_h, rot, heading, twist, q, qd, jac, forces, g_map,
                swing, kin, out_tau, out_q_des, out_wrench):
    """All 12 joint torques and the wrench the stance forces exert.

    Stance legs: ``J' R' (-f)``; swing legs: PD toward their trajectory points (``swing``, the
    settings of :mod:`.swing`; ``kin`` the body's packed leg geometry), with the trunk
    velocity ``twist[:3]`` in the heading frame for the Raibert targets. ``out_wrench = G f``,
    the residual's input u this step.
    """
    # R' v and the heading rows times it, summed in index order: the bits of the BLAS
    # products they replace on the reference machine (BLAS sums these short dot products in
    # order; every saved run is unchanged), without three BLAS calls (~0.4 us hot)
    vb0 = rot[0, 0] * twist[0] + rot[1, 0] * twist[1] + rot[2, 0] * twist[2]
    vb1 = rot[0, 1] * twist[0] + rot[1, 1] * twist[1] + rot[2, 1] * twist[2]
    vb2 = rot[0, 2] * twist[0] + rot[1, 2] * twist[1] + rot[2, 2] * twist[2]
    vh_x = heading[0, 0] * vb0 + heading[0, 1] * vb1 + heading[0, 2] * vb2
    vh_y = heading[1, 0] * vb0 + heading[1, 1] * vb1 + heading[1, 2] * vb2
    for leg in range(4):
        if not contact[leg]:
            swing_leg_torques(leg, phase[leg], start_h[leg], vh_x, vh_y, twist[5], swing, kin,
                              heading, q, qd, out_tau, out_q_des)
    for leg in range(4):
        if contact[leg]:
            stance_leg_torques(leg, jac, rot, forces, out_tau)
    np.dot(g_map, forces, out_wrench)  # BLAS: its blocked sums are the wrench's bits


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
_clock = time.perf_counter


@kernel
def nominal_terms(state, ctrl):
    """The nominal model (:func:`nominal_model`) and the desired accelerations
    (:func:`desired_accel`) at the :class:`~.estimator.BaseState` buffer ``state``, on the
    controller's buffer (``C_*``)."""
    rot, _, _, twist, _, _, _, _, _, _ = state_views(state)
    nominal_model(rot, ctrl[C_INV_MASS], ctrl[C_INV_INERTIA:C_INV_INERTIA + 9].reshape((3, 3)),
                  ctrl[C_A_BAR:C_A_BAR + 36].reshape((6, 6)), ctrl[C_B_BAR:C_B_BAR + 6])
    desired_accel(rot, state[ST_HEIGHT], twist, state[ST_YAW], ctrl[C_PD:C_PD + N_PD_SETTINGS],
                  ctrl[C_PDD_DES:C_PDD_DES + 6])


@kernel
def plan(t, gait_times, gait_flags, state, ctrl):
    """The step's first phases in one call: the gait schedule at ``t``
    (:func:`~resadapt.control.gait.schedule`), the nominal model and the desired
    accelerations (:func:`nominal_terms`), on the buffers of the gait, the
    :class:`~.estimator.BaseState` and the controller (``C_*``). Returns True if some leg
    lifted off (its swing start is latched by the caller)."""
    lifted = schedule(t, gait_times, gait_flags)
    nominal_terms(state, ctrl)
    return lifted


@kernel
def label_difference(state, ctrl, fd_state, fd_last, fd_estimate, fd_params, fresh):
    """The residual's label: the finite difference of the estimated twist
    (:meth:`~resadapt.learning.accel.FiniteDifferenceAccel.update` on its ``kernel_arrays``;
    a held reading, ``fresh`` False, enters as NaN so that the next difference spans the gap)
    and the last labelled acceleration ``C_LAST_ACCEL``, as
    :meth:`TrotController._measure_accel` does. Returns whether ``fd_estimate`` holds an
    estimate (False when ``fd_state`` is empty: no difference)."""
    if fd_state.shape[0] == 0:
        return False
    if fresh:
        have = _difference(state[ST_TWIST:ST_TWIST + 6], fd_state, fd_last, fd_estimate,
                           fd_params)
    else:
        have = _difference(np.full(6, np.nan), fd_state, fd_last, fd_estimate, fd_params)
    if have and fresh and ctrl[C_PREV_FRESH] != 0.0:
        ctrl[C_LAST_ACCEL:C_LAST_ACCEL + 6] = fd_estimate
    ctrl[C_PREV_FRESH] = 1.0 if fresh else 0.0
    return have


@kernel
def plan_step(t, gait_times, gait_flags, state, ctrl, qpos, qvel, kin, fd_state, fd_last,
              fd_estimate, fd_params, fresh):
    """The step up to the residual's update in one call: the exact state from the simulator's
    ``qpos``, ``qvel`` (:func:`~.estimator.exact_state`; skipped when ``qpos`` is empty: the
    state was estimated before), the residual's label (:func:`label_difference`, skipped when
    ``fd_state`` is empty), then :func:`plan` (the label depends on the state only, the plan
    does not touch what it writes). Returns the ``PLAN_*`` flags."""
    if qpos.shape[0]:
        exact_state(qpos, qvel, kin, state)
    flags = PLAN_ACCEL if label_difference(state, ctrl, fd_state, fd_last, fd_estimate,
                                           fd_params, fresh) else 0
    if plan(t, gait_times, gait_flags, state, ctrl):
        flags |= PLAN_LIFTED
    return flags


@kernel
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


# The fused step's address table (int64, see :mod:`resadapt.sim.mujoco_c`): where each array
# of the step lives and its size, so that each compiled call takes this one array instead of a
# dozen (unboxing an array argument costs a numba call about 0.15 us when hot and several
# times that in the closed loop, after the physics step). Absent arrays (no exact state read,
# no finite difference, no motors) have address 0 and size 0. Entries: the state, controller
# and QP buffers; the gait's times (and their count) and flags (3 x legs, and the legs); the
# leg geometry (4 x N_KIN); the actuation buffer and the motor inputs (and their counts); the
# simulator's qpos, qvel (and counts) with the geometry the exact state reads; the finite
# difference's state, last value, estimate (and their counts) and settings (and count); the
# QP's H, g, A (and its rows), bupper, blower; the model (a, b) the QP uses; DAQP's own
# table (``D_SIZE`` entries, :meth:`~resadapt.control.qp.InPlaceQP.direct_table`).
(T_STATE, T_CTRL, T_QP, T_GAIT_TIMES, T_N_GAIT_TIMES, T_GAIT_FLAGS, T_N_LEGS, T_KIN, T_ACT,
 T_N_ACT, T_OUT_CTRL, T_N_OUT_CTRL, T_QPOS, T_N_QPOS, T_QVEL, T_N_QVEL, T_READ_KIN, T_FD_STATE,
 T_N_FD_STATE, T_FD_LAST, T_FD_ESTIMATE, T_N_FD, T_FD_PARAMS, T_N_FD_PARAMS, T_H, T_G, T_A,
 T_N_ROWS, T_BU, T_BL, T_MODEL_A, T_MODEL_B, T_DAQP, T_SIZE) = offsets(*(1,) * 32, D_SIZE)


@kernel
def _gait_at(table):
    """The gait's (times, flags) from the step's table."""
    return (f64_array(table[T_GAIT_TIMES], table[T_N_GAIT_TIMES]),
            bool_matrix(table[T_GAIT_FLAGS], 3, table[T_N_LEGS]))


@kernel
def plan_step_at(t, table, fresh):
    """:func:`plan_step` on the arrays of the step's table (``T_*``)."""
    times, flags = _gait_at(table)
    n_fd = table[T_N_FD]
    return plan_step(t, times, flags, f64_array(table[T_STATE], ST_SIZE),
                     f64_array(table[T_CTRL], C_SIZE),
                     f64_array(table[T_QPOS], table[T_N_QPOS]),
                     f64_array(table[T_QVEL], table[T_N_QVEL]),
                     f64_matrix(table[T_READ_KIN], 4, N_KIN),
                     f64_array(table[T_FD_STATE], table[T_N_FD_STATE]),
                     f64_array(table[T_FD_LAST], n_fd), f64_array(table[T_FD_ESTIMATE], n_fd),
                     f64_array(table[T_FD_PARAMS], table[T_N_FD_PARAMS]), fresh)


@kernel
def solve_and_drive_at(table):
    """The step after the residual's update in one call, on the arrays of the step's table
    (``T_*``): the stance QP of the model at ``T_MODEL_A``, ``T_MODEL_B`` built and solved
    (:func:`~.stance_qp.fill_and_solve_at`'s work), then :func:`legs_at` on its forces.
    Returns DAQP's (exit flag, iterations, x finite); when the solve is not accepted, the
    caller sets the fallback forces and runs :func:`legs_at` again (the legs are a function
    of the forces and the state only, so the second call replaces all the first wrote)."""
    times, flags = _gait_at(table)
    state = f64_array(table[T_STATE], ST_SIZE)
    ctrl = f64_array(table[T_CTRL], C_SIZE)
    qbuf = f64_array(table[T_QP], Q_SIZE)
    _fill_qp_at(table, state, ctrl, qbuf, flags[F_STANCE])
    outcome = daqp_call_table(table[T_DAQP:T_DAQP + D_SIZE])
    _legs_at(table, times, flags, state, ctrl, qbuf)
    return outcome


@kernel
def _fill_qp_at(table, state, ctrl, qbuf, stance):
    """The stance QP of the model at ``T_MODEL_A``, ``T_MODEL_B`` built into the QP's arrays
    of the step's table (:func:`~.stance_qp.fill_stance_qp_at`)."""
    n_rows = table[T_N_ROWS]
    n_bounds = 12 + n_rows
    fill_stance_qp_at(f64_matrix(table[T_MODEL_A], 6, 6), f64_array(table[T_MODEL_B], 6), state,
                      stance, ctrl[C_PDD_DES:C_PDD_DES + 6], qbuf,
                      f64_matrix(table[T_H], 12, 12), f64_array(table[T_G], 12),
                      f64_matrix(table[T_A], n_rows, 12), f64_array(table[T_BU], n_bounds),
                      f64_array(table[T_BL], n_bounds))


@kernel
def _legs_at(table, times, flags, state, ctrl, qbuf):
    """:func:`legs_at` on the leg geometry and motors of the step's table."""
    legs_at(times, flags, state, ctrl, qbuf, f64_matrix(table[T_KIN], 4, N_KIN),
            f64_array(table[T_ACT], table[T_N_ACT]),
            f64_array(table[T_OUT_CTRL], table[T_N_OUT_CTRL]))


# The whole step's table (``TrotController.whole_table``): the step's table (T_*), then the
# residual's block: which compiled update it makes (W_KIND, K_*); each group's workspace ws,
# window state f and s (address, length) and held input (one group for a ResidualStep, the
# five rows then the roll row for the roll split); the split's workspace; the address of the
# phase stamps (0: none).
(W_KIND, W_WS0, W_N_WS0, W_F0, W_N_F0, W_S0, W_N_S0, W_U0, W_WS1, W_N_WS1, W_F1, W_N_F1, W_S1,
 W_N_S1, W_U1, W_SW, W_N_SW, W_STAMPS, W_END) = range(T_SIZE, T_SIZE + 19)
# the residual's update in the whole step: none (the nominal controller), a ResidualStep
# learning all six rows or (``learn=linear``) the three linear ones, or the roll split
# (:class:`~.roll_split.RollSplitResidual`, ``roll_unit`` > 0)
K_NOMINAL, K_FULL, K_LINEAR, K_SPLIT = 0, 1, 2, 3
# The compiled updates the whole step makes, for the shapes of the A1's residuals (checked by
# identity when it binds: ``ResidualStep.compiled_update()``,
# ``SplitResidualStep.compiled_update()``). Module globals, so that the whole step caches on
# disk (a kernel reached through a closure cell would key the cache on that cell, and a kernel
# object pickles with a per-process id: the step would compile again in every process).
RESIDUAL_FULL = update_kernel(6, 6, 6)
RESIDUAL_LINEAR = update_kernel(6, 6, 3)
ROLL_SPLIT_UPDATE = split_kernel(6, 6, (len(FIVE_ROWS), 1), row_orders((FIVE_ROWS, (ROLL,)), 6))
_KINDS = {RESIDUAL_FULL: K_FULL, RESIDUAL_LINEAR: K_LINEAR}
# whole_step_at's answer: the step was made (torques and motors set; else nothing was done and
# the caller makes the two-call step); DAQP's solution was accepted (its legs, the input held;
# else the caller sets the fallback forces, redoes the legs and holds their wrench); a leg
# lifted off (nothing after the plan was done: the caller latches the swing starts, then
# calls rest_step_at with this answer); the step has an acceleration estimate (for rest_step_at)
W_DONE, W_ACCEPTED, W_LATCH, W_HAVE = 1, 2, 4, 8
# The phases whole_step_at stamps with ``profile=true`` (resadapt.sim.profile.StampProfiler),
# in order: estimation (the exact state read from the simulator, when the step reads it, and
# the label's difference), gait, nominal_model (a_bar, b_bar and the desired accelerations),
# learner (the residual's update), qp_build, qp_solve (DAQP's call alone), legs (swing PD,
# stance torques, the wrench, the motors, the held input).
STAMPED_PHASES = ("estimation", "gait", "nominal_model", "learner", "qp_build", "qp_solve",
                  "legs")
N_STAMPS = len(STAMPED_PHASES) + 1


@kernel
def _holds_sample(table):
    """Every group of the residual holds a sample (from its second update on): the whole
    step then forms its update's event itself (a hold every step since)."""
    kind = table[W_KIND]
    if kind == K_NOMINAL:
        return True
    if f64_array(table[W_WS0], table[W_N_WS0])[P_HAVE_HELD] == 0.0:
        return False
    return kind != K_SPLIT or f64_array(table[W_WS1], table[W_N_WS1])[P_HAVE_HELD] != 0.0


@kernel
def whole_step_at(t, table, fresh):
    """The A1's whole control step in one call, on the whole step's table (``T_*``, then
    ``W_*``): what :func:`plan_step_at` does (the exact state and the label's difference,
    the gait, the nominal model and desired accelerations), then (no leg lifting off)
    :func:`rest_step_at`. Returns its ``W_*`` answer; 0 (nothing done) while the residual
    holds no sample yet (its first two updates: ``begin_update`` knows whether a hold came
    before). Keyed on every source it compiles in (:mod:`._jit`)."""
    if not _holds_sample(table):
        return 0
    stamps = table[W_STAMPS]
    stamp(stamps, 0)
    state = f64_array(table[T_STATE], ST_SIZE)
    ctrl = f64_array(table[T_CTRL], C_SIZE)
    n_qpos = table[T_N_QPOS]
    if n_qpos:
        exact_state(f64_array(table[T_QPOS], n_qpos),
                    f64_array(table[T_QVEL], table[T_N_QVEL]),
                    f64_matrix(table[T_READ_KIN], 4, N_KIN), state)
    n_fd = table[T_N_FD]
    code = W_HAVE if label_difference(
        state, ctrl, f64_array(table[T_FD_STATE], table[T_N_FD_STATE]),
        f64_array(table[T_FD_LAST], n_fd), f64_array(table[T_FD_ESTIMATE], n_fd),
        f64_array(table[T_FD_PARAMS], table[T_N_FD_PARAMS]), fresh) else 0
    stamp(stamps, 1)
    times, flags = _gait_at(table)
    lifted = schedule(t, times, flags)
    stamp(stamps, 2)
    nominal_terms(state, ctrl)
    stamp(stamps, 3)
    if lifted:
        for i in range(4, N_STAMPS):  # the rest of the step in rest_step_at's call
            _copy_stamp(stamps, i)
        return code | W_LATCH
    return rest_step_at(table, code, fresh)


@kernel
def rest_step_at(table, code, fresh):
    """The step after its plan. The residual's update (W_KIND's kernel on the nominal model,
    labelled with the difference's estimate; the event formed as ``begin_update`` forms it
    after a hold: fresh reading, usable, an estimate if ``code`` has W_HAVE; the shapes were
    checked when the table was made), the stance QP of the corrected model (T_MODEL_A,
    T_MODEL_B: the residual's a, b) built and solved with DAQP; when DAQP's solution is
    accepted (``InPlaceQP.record_direct``'s test), the legs and motors on it
    (:func:`legs_at`) and the wrench G f held by every group (``ResidualStep.hold``). The
    solve's outcome goes to the QP's buffer (``Q_OUTCOME_PENDING``: ``StanceForceQP.result``
    records it when read; its solve time is DAQP's call as stamped, NaN unprofiled)."""
    stamps = table[W_STAMPS]
    if code & W_LATCH:  # a call of its own, after the latch: the plan's phases are empty
        stamp(stamps, 0)
        for i in range(1, 4):
            _copy_stamp(stamps, i)
    ctrl = f64_array(table[T_CTRL], C_SIZE)
    kind = table[W_KIND]
    if kind != K_NOMINAL:
        event = EV_HELD + EV_USABLE
        if fresh:
            event += EV_FRESH
        if code & W_HAVE:
            event += EV_HAVE_YDD
        ydd = f64_array(table[T_FD_ESTIMATE], 6)
        a_bar = ctrl[C_A_BAR:C_A_BAR + 36].reshape((6, 6))
        b_bar = ctrl[C_B_BAR:C_B_BAR + 6]
        ws0 = f64_array(table[W_WS0], table[W_N_WS0])
        f0 = f64_array(table[W_F0], table[W_N_F0])
        s0 = i64_array(table[W_S0], table[W_N_S0])
        ws0[P_EVENT] = event
        if kind == K_SPLIT:
            ws1 = f64_array(table[W_WS1], table[W_N_WS1])
            ws1[P_EVENT] = event
            ROLL_SPLIT_UPDATE(ydd, a_bar, b_bar, (ws0, ws1),
                              (f0, f64_array(table[W_F1], table[W_N_F1])),
                              (s0, i64_array(table[W_S1], table[W_N_S1])),
                              f64_array(table[W_SW], table[W_N_SW]))
        elif kind == K_FULL:
            RESIDUAL_FULL(ydd, a_bar, b_bar, ws0, f0, s0)
        else:
            RESIDUAL_LINEAR(ydd, a_bar, b_bar, ws0, f0, s0)
    stamp(stamps, 4)
    times, flags = _gait_at(table)
    state = f64_array(table[T_STATE], ST_SIZE)
    qbuf = f64_array(table[T_QP], Q_SIZE)
    _fill_qp_at(table, state, ctrl, qbuf, flags[F_STANCE])
    stamp(stamps, 5)
    exitflag, iterations, finite = daqp_call_table(table[T_DAQP:T_DAQP + D_SIZE])
    stamp(stamps, 6)
    qbuf[Q_OUTCOME_PENDING] = 1.0
    qbuf[Q_EXITFLAG] = exitflag
    qbuf[Q_ITERATIONS] = iterations
    qbuf[Q_FINITE] = 1.0 if finite else 0.0
    qbuf[Q_SOLVE_S] = np.nan
    if stamps != 0:
        qbuf[Q_SOLVE_S] = (i64_array(stamps, N_STAMPS)[6]
                           - i64_array(stamps, N_STAMPS)[5]) * 1e-9
    if not daqp_accepted(exitflag, finite):
        _copy_stamp(stamps, 7)  # the caller makes the fallback's legs
        return code | W_DONE
    _legs_at(table, times, flags, state, ctrl, qbuf)
    if kind != K_NOMINAL:
        wrench = ctrl[C_WRENCH:C_WRENCH + 6]
        u0 = f64_array(table[W_U0], 6)
        for k in range(6):
            u0[k] = wrench[k]
        if kind == K_SPLIT:
            u1 = f64_array(table[W_U1], 6)
            for k in range(6):
                u1[k] = wrench[k]
    stamp(stamps, 7)
    return code | W_DONE | W_ACCEPTED


@kernel
def _copy_stamp(address, i):
    """Entry ``i`` of the stamps = entry ``i - 1``: an empty phase."""
    if address != 0:
        stamps = i64_array(address, N_STAMPS)
        stamps[i] = stamps[i - 1]


class _NoStep:
    """Pads the whole step's guard where the residual has fewer than two steps."""

    learner = None


_NO_STEP, _NO_DICT = _NoStep(), {}  # (the padding dict is never written)


def _model_entry(array, shape) -> int:
    """The address of a model array the table can hold (C-contiguous float64 of ``shape``),
    else 0."""
    if (array.__class__ is np.ndarray and array.dtype == np.float64 and array.shape == shape
            and array.flags.c_contiguous):
        return address(array)
    return 0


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
        # the whole step's table and what it rests on (_bind_whole), decided once per state
        # object and whenever something it rests on changes
        self._whole = self._whole_state = self._whole_guard = None
        self._phase_by_phase = False
        self._stamps = self._collect = None  # a profiler's stamps (see stamp_phases)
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
        # the fused step's address table (T_*), made for one state object (_bind_table); its
        # QP entries for one model (a, b) and one DAQP table (_bind_model)
        self._table = self._table_state = None
        self._table_model = (None, None, None)

    def _bind_table(self, state: BaseState) -> np.ndarray:
        """The step's address table for ``state`` (the arrays it lists are kept referenced by
        this controller and ``state``, and none is ever rebound)."""
        table = np.zeros(T_SIZE, dtype=np.int64)
        qp = self.qp.in_place
        entries = {
            T_STATE: state.buf, T_CTRL: self.buf, T_QP: self.qp.buf,
            T_GAIT_TIMES: self._gait_times, T_GAIT_FLAGS: self._gait_flags, T_KIN: self._kin,
            T_H: qp.H, T_G: qp.g, T_A: qp.A, T_BU: qp.bupper, T_BL: qp.blower,
        }
        qpos, qvel, read_kin = self._reading or (_NONE, _NONE, _NONE_2D)
        for at, array in ((T_ACT, self._act), (T_OUT_CTRL, self._out_ctrl), (T_QPOS, qpos),
                          (T_QVEL, qvel), (T_READ_KIN, read_kin)):
            if array.size:
                entries[at] = array
        fd_state, fd_last, fd_estimate, fd_params = self._fd or (_NONE,) * 4
        if fd_state.size:
            entries.update({T_FD_STATE: fd_state, T_FD_LAST: fd_last,
                            T_FD_ESTIMATE: fd_estimate, T_FD_PARAMS: fd_params})
        for at, array in entries.items():
            if array.dtype != (bool if at == T_GAIT_FLAGS else np.float64):
                raise TypeError(f"table entry {at}: a {array.dtype} array")
            table[at] = address(array)
        table[T_N_GAIT_TIMES] = self._gait_times.size
        table[T_N_LEGS] = self._gait_flags.shape[1]
        table[T_N_ACT], table[T_N_OUT_CTRL] = self._act.size, self._out_ctrl.size
        table[T_N_QPOS], table[T_N_QVEL] = qpos.size, qvel.size
        table[T_N_FD_STATE], table[T_N_FD] = fd_state.size, fd_last.size
        table[T_N_FD_PARAMS] = fd_params.size
        table[T_N_ROWS] = qp.A.shape[0]
        if not (self._gait_flags.shape[0] == 3 and self._kin.shape == (4, N_KIN)
                and read_kin.shape in ((0, 0), (4, N_KIN))):
            raise TypeError("the gait's flags or the leg geometry have the wrong shape")
        self._table, self._table_state = table, state
        self._table_model = (None, None, None)
        return table

    def _bind_model(self, a, b, daqp_table) -> bool:
        """Point the table's QP entries at the model (a, b) and DAQP's table; False (and no
        entries) when a or b is not an array the table can hold."""
        table = self._table
        entry_a, entry_b = _model_entry(a, (6, 6)), _model_entry(b, (6,))
        if not (entry_a and entry_b):
            self._table_model = (None, None, None)
            return False
        table[T_MODEL_A], table[T_MODEL_B] = entry_a, entry_b
        table[T_DAQP:T_DAQP + D_SIZE] = daqp_table
        self._table_model = (a, b, daqp_table)
        return True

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
        self._whole_state = self._whole = None

    def stamp_phases(self, stamps: np.ndarray | None, collect=None) -> None:
        """From now on the whole step (:func:`whole_step_at`) writes the clock at the
        boundaries of :data:`STAMPED_PHASES` into ``stamps`` (int64, :data:`N_STAMPS`
        entries: a :class:`~resadapt.sim.profile.StampProfiler`'s, kept referenced here), and
        on a step a leg lifts off calls ``collect()`` between its two calls (each stamps every
        phase; the profiler adds them up). None: no stamps (the same machine code, no clock
        call)."""
        if stamps is not None and (stamps.dtype != np.int64 or stamps.shape != (N_STAMPS,)):
            raise ValueError(f"stamps must be an int64 array of {N_STAMPS} entries")
        self._stamps, self._collect = stamps, collect
        self._whole_state = self._whole = None

    @property
    def phase_by_phase(self) -> bool:
        """True: run the phases as separate calls (what profiling times); False (default):
        the fused kernels (docs/quadruped.md, "Speed"), the same arithmetic in fewer calls."""
        return self._phase_by_phase

    @phase_by_phase.setter
    def phase_by_phase(self, value: bool) -> None:
        self._phase_by_phase = bool(value)
        self._whole_state = self._whole = None

    def read_exact_state(self, qpos: np.ndarray, qvel: np.ndarray, kin: np.ndarray) -> None:
        """From now on, the fused step fills the state itself from the simulator's ``qpos``,
        ``qvel`` (the ground-truth estimator's arrays and kernel, ``kin`` the body's leg
        geometry) in its first compiled call; its caller skips the estimator's update while
        :attr:`reads_state`."""
        self._reading = (qpos, qvel, kin)
        self._table = self._table_state = self._whole_state = self._whole = None

    @property
    def reads_state(self) -> bool:
        """:meth:`compute` reads the exact state itself (see :meth:`read_exact_state`)."""
        return self._reading is not None and not self._phase_by_phase

    def drive(self, act: np.ndarray, out_ctrl: np.ndarray) -> None:
        """From now on, each :meth:`compute` also clips its torques at the motors' limits and
        sets the motor inputs ``out_ctrl``, in the legs' compiled call: ``act`` is the robot's
        actuation buffer (limits, command, applied torque; :mod:`.actuation`)."""
        self._act, self._out_ctrl = act, out_ctrl
        self._table = self._table_state = self._whole_state = self._whole = None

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

        One compiled call when :meth:`whole_table` gives a table (the nominal controller, or a
        residual whose update is one compiled call of the A1's shapes; no adapter, input lag,
        hooked part): :func:`whole_step_at`, the exact state or the estimate, gait, nominal
        model, desired accelerations, the label's difference, the residual's update, the
        stance QP and DAQP, the legs and motors, the held input (a second call,
        :func:`rest_step_at`, on the steps a leg lifts off: the swing starts are latched in
        between; the fallback forces and their legs after a failed solve). Otherwise
        :meth:`compute_two_calls`; ``phase_by_phase`` runs the same kernels one call per phase
        (:meth:`_compute_by_phase`). The same numbers every way (tested step by step). Why
        one call: each compiled call made from the loop costs its dispatch and, since the
        plant's step evicts the caches in between, 2-3x its warm time, and each line of Python
        between the calls runs cold as well (docs/quadruped.md, "Speed").
        """
        whole = self._whole
        if state is not self._whole_state:
            whole = self.whole_table(state)
        elif whole is not None:
            # what whole_table's answer rested on, unchanged. A hook (a tool's timer, a
            # recorder, a test's spy) is an instance attribute of the QP, its in-place QP, the
            # residual or a group's step: it changes the size of that object's dict (the
            # methods it replaces are class attributes). The sizes, the learners, DAQP's and
            # InPlaceQP's solve, by identity: no calls, and few objects touched, since the
            # step's Python runs on cold caches after the plant's step.
            (residual, d0, d1, d2, d3, d4, size, s0, l0, s1, l1, solver, solve, cls,
             cls_solve) = self._whole_guard
            if (len(d0) + len(d1) + len(d2) + len(d3) + len(d4) != size
                    or self.residual is not residual or s0.learner is not l0
                    or s1.learner is not l1 or solver.solve is not solve
                    or cls.solve is not cls_solve):
                whole = self.whole_table(state)
        if whole is not None:
            code = whole_step_at(t, whole, sample_ok)
            if code & W_LATCH:
                if self._collect is not None:  # the first call's stamps, before the second's
                    self._collect()
                self._latch(state)
                code = rest_step_at(whole, code, sample_ok)
            if code & W_DONE:
                if not code & W_ACCEPTED:
                    self._fall_back_after_whole(state)
                return self.tau
        return self.compute_two_calls(t, state, sample_ok)

    def _fall_back_after_whole(self, state: BaseState) -> None:
        """The whole step's solve was not accepted: record it (found False), the fallback
        forces, their legs and wrench, held as the residual's input."""
        qp = self.qp
        _ = qp.result  # records the kernel's outcome
        qp.fallback(self.gait.in_stance)
        self.qp_failures += 1
        self._legs(state)
        if self.residual is not None:
            self.residual.hold(self.wrench)

    def whole_table(self, state: BaseState) -> np.ndarray | None:
        """The int64 table with which :func:`whole_step_at` makes the whole step for the state
        object ``state`` (layout: the step's ``T_*``, then ``W_*``), or None when
        :meth:`compute` makes the two-call step (:meth:`compute_two_calls`).

        None for: ``phase_by_phase``; an adaptive-control baseline; a label other than the
        difference of the twist inside :func:`plan_step_at` (the IMU's acceleration); a
        residual whose update is not one compiled call of the A1's shapes
        (:data:`RESIDUAL_FULL`, :data:`RESIDUAL_LINEAR`, :data:`ROLL_SPLIT_UPDATE`: another
        learner, the numpy backend, an external gain check, label averaging), an input lag
        (its held input is a history ``hold`` keeps), or a residual's ``update``, ``hold``,
        ``begin_update`` replaced; the QP without DAQP's direct call, or its ``build``,
        ``solve``, ``step_table``, ``record_step`` replaced (a tool recording the solves, a
        test injecting failures). Decided once per state object; :meth:`compute` checks
        every step that nothing it rested on changed (the sizes of the QP's, the in-place
        QP's and the residual's dicts, where a hook would appear; the residual, its learners,
        ``daqp.solve`` and ``InPlaceQP.solve`` by identity), and asks again if so."""
        self._whole = self._whole_guard = None
        self._whole_state = state
        if self._phase_by_phase or self.adapter is not None:
            return None
        residual = self.residual
        if residual is not None and (self._fd is None or residual.input_lag != 0.0):
            return None
        qp = self.qp
        daqp_table = qp.step_table()
        if daqp_table is None or "step_table" in qp.__dict__ or "record_step" in qp.__dict__:
            return None
        block = np.zeros(W_END - T_SIZE, dtype=np.int64)
        steps: tuple = ()  # the residual's steps, the split's groups
        if residual is None:
            model = (self.a_bar, self.b_bar)
        else:
            model = (residual.a, residual.b)
            if isinstance(residual, SplitResidualStep):
                compiled = residual.compiled_update()
                if compiled is None or compiled[0] is not ROLL_SPLIT_UPDATE:
                    return None
                _, wss, fs, ss, sw = compiled
                steps = residual.steps
                arrays = [(ws, f, s, step.u_held)
                          for ws, f, s, step in zip(wss, fs, ss, steps, strict=True)]
                kind = K_SPLIT
            else:
                compiled = residual.compiled_update()
                kind = None if compiled is None else _KINDS.get(compiled[0])
                if kind is None:
                    return None
                _, ws, f, s = compiled
                arrays, sw, steps = [(ws, f, s, residual.u_held)], None, (residual,)
            if any(name in obj.__dict__ for obj in {residual, *steps}
                   for name in ("update", "hold", "begin_update")):
                return None
            block[W_KIND - T_SIZE] = kind
            at = W_WS0 - T_SIZE
            for ws, f, s, held in arrays:
                if (ws.dtype != np.float64 or f.dtype != np.float64 or s.dtype != np.int64
                        or held.shape != (6,)):
                    return None
                block[at:at + 7] = (address(ws), ws.size, address(f), f.size, address(s),
                                    s.size, address(held))
                at += 7
            if sw is not None:
                block[W_SW - T_SIZE:W_SW - T_SIZE + 2] = (address(sw), sw.size)
        entry_a, entry_b = _model_entry(model[0], (6, 6)), _model_entry(model[1], (6,))
        if not (entry_a and entry_b):
            return None
        table = self._table
        if state is not self._table_state:
            table = self._bind_table(state)
        if self._stamps is not None:
            block[W_STAMPS - T_SIZE] = address(self._stamps)
        whole = np.concatenate([table, block])
        whole[T_MODEL_A], whole[T_MODEL_B] = entry_a, entry_b
        whole[T_DAQP:T_DAQP + D_SIZE] = daqp_table
        qd, ipd, solver, solve, cls, cls_solve = qp.step_guard()
        dicts = [qd, ipd, *(obj.__dict__ for obj in {residual, *steps} - {None})]
        if len(dicts) > 5:
            return None
        dicts += [_NO_DICT] * (5 - len(dicts))
        learners = [(step, step.learner) for step in steps] + [(_NO_STEP, None)] * 2
        self._whole_guard = (residual, *dicts, sum(map(len, dicts)), *learners[0],
                             *learners[1], solver, solve, cls, cls_solve)
        self.a, self.b = model
        self._whole = whole
        return whole

    def compute_two_calls(self, t: float, state: BaseState, sample_ok: bool = True) -> np.ndarray:
        """:meth:`compute` in two compiled calls of its own around the residual's update: (the
        exact state,) gait, nominal model, desired accelerations (and the label's difference)
        in :func:`plan_step_at`; the stance QP, the legs and the motors in
        :func:`solve_and_drive_at`, both on the step's address table. ``phase_by_phase`` runs
        the same kernels one call per phase (:meth:`_compute_by_phase`), and so does the QP
        step when the QP's solve is hooked (a tool recording its solves, a test injecting
        failures: :meth:`~.stance_qp.StanceForceQP.step_table`).
        """
        if self._phase_by_phase:
            return self._compute_by_phase(t, state, sample_ok)
        table = self._table
        if state is not self._table_state:
            table = self._bind_table(state)
        flags = plan_step_at(t, table, sample_ok)
        if flags & PLAN_LIFTED:
            self._latch(state)
        fd = self._fd
        acc = fd[2] if flags & PLAN_ACCEL else None  # the difference's estimate
        if fd is None and self.accel is not None:
            acc = self._measure_accel(state, sample_ok)
        residual, adapter = self.residual, self.adapter
        if residual is not None:
            a, b = self.a, self.b = residual.update(acc, self.a_bar, self.b_bar, sample_ok)
        elif adapter is not None:
            a, b = self.a, self.b = adapter.model(state, acc, self.a_bar, self.b_bar, sample_ok)
            adapter.shift(state, self.pdd_des)
        else:
            a, b = self.a, self.b
        qp = self.qp
        daqp = qp.step_table()
        model = self._table_model
        if daqp is not None and ((a is model[0] and b is model[1] and daqp is model[2])
                                 or self._bind_model(a, b, daqp)):
            t0 = _clock()
            exitflag, iterations, finite = solve_and_drive_at(table)
            if not qp.record_step(exitflag, iterations, finite, _clock() - t0,
                                  self.gait.in_stance).found:
                self.qp_failures += 1
                self._legs(state)  # on the fallback forces
        else:
            if not qp.solve(a, b, state, self.gait.in_stance, self.pdd_des).found:
                self.qp_failures += 1
            self._legs(state)
        if residual is not None:
            residual.hold(self.wrench)  # learned at the next step, once its pdd is measured
        elif adapter is not None:
            adapter.hold(self.wrench, self.a_bar, self.b_bar)
        return self.tau

    def _compute_by_phase(self, t: float, state: BaseState, sample_ok: bool) -> np.ndarray:
        """:meth:`compute` one call per phase (each a method a profiler can time)."""
        self._schedule(t, state)
        self._nominal(state)
        acc = None
        if self.accel is not None:
            acc = self._measure_accel(state, sample_ok)
        residual, adapter = self.residual, self.adapter
        if residual is not None:
            self._learn_and_correct(acc, sample_ok)
        elif adapter is not None:
            self.a, self.b = adapter.model(state, acc, self.a_bar, self.b_bar, sample_ok)
        desired_accel(state.rot, state.height_m, state.twist_world, state.yaw,
                      self.pd_settings, self.pdd_des)
        if adapter is not None:
            adapter.shift(state, self.pdd_des)
        if not self.qp.solve(self.a, self.b, state, self.gait.in_stance, self.pdd_des).found:
            self.qp_failures += 1
        self._legs(state)
        if residual is not None:
            residual.hold(self.wrench)
        elif adapter is not None:
            adapter.hold(self.wrench, self.a_bar, self.b_bar)
        return self.tau
