"""Stance force QP (paper eqs. 20 and 24), world frame, 12 foot forces.

The model of the trunk's 6-D acceleration (linear, angular; world frame) is control-affine in
the net contact wrench ``u = G f``::

    pdd = a u + b,   nominal a_bar = blockdiag(I/m, R I_b^-1 R'),  b_bar = -g_bar = (0,0,-g,0,0,0)

with grasp map ``G = [[I, I, I, I], [r1 x, r2 x, r3 x, r4 x]]`` (``r_i`` = foot minus trunk
origin, world frame). With the residual, ``a = a_bar + D_res`` and ``b = b_bar - g_res``.
The QP is::

    minimize   || a G f + b - pdd_des ||_Q^2 + R ||f||^2
    subject to |f_x|, |f_y| <= mu f_z                          (friction pyramid, 16 rows)
               fz_min <= f_z <= fz_max  on stance feet,  f_z = 0 on swing feet
                                                              (hence f = 0 on swing feet)
               |J_i' R' f_i| <= tau_max  per stance leg joint (joint torques, 12 rows)

The torque rows (``torque_limit`` finite: one limit for all joints, or one per joint) make
the commanded stance torques ``tau_i = J_i' R' (-f_i)`` respect the motor limits instead of
being clipped after the fact; they change with the leg Jacobians, so they are refilled every
step. With ``torque_limit=inf`` they are left out (the paper's unlimited simulation).

``StanceForceQP`` fills the preallocated arrays of an :class:`~resadapt.control.qp.InPlaceQP`
in compiled kernels and solves them with DAQP as they are; ``problem`` shows them as a
:class:`~resadapt.control.qp.QuadraticProgram`, and ``build_qp`` builds one for given inputs.
A failed solve returns ``found=False`` and the nominal weight split over the stance feet.
"""

from __future__ import annotations

import time

import daqp
import numpy as np

from resadapt.control.qp import (
    InPlaceQP,
    InPlaceQPBuilder,
    QPResult,
    QuadraticProgram,
    daqp_call,
)
from resadapt.errors import ConfigError, ShapeError

from ._jit import kernel
from .estimator import state_views
from .packed import offsets

_INF = np.inf  # an absent bound


@kernel
def fill_grasp_map(r_world, out_g):
    """G (6, 12): net force and moment about the trunk origin of the four foot forces."""
    for leg in range(4):
        c = 3 * leg
        for i in range(3):
            for j in range(3):
                out_g[i, c + j] = 1.0 if i == j else 0.0
        x, y, z = r_world[leg, 0], r_world[leg, 1], r_world[leg, 2]
        out_g[3, c + 0] = 0.0
        out_g[3, c + 1] = -z
        out_g[3, c + 2] = y
        out_g[4, c + 0] = z
        out_g[4, c + 1] = 0.0
        out_g[4, c + 2] = -x
        out_g[5, c + 0] = -y
        out_g[5, c + 1] = x
        out_g[5, c + 2] = 0.0


@kernel
def fill_qp(a, b, g_map, contact, pdd_des, q_weight, r_weight, fz_min, fz_max, out_m, out_h,
            out_g, out_bu, out_bl):
    """Cost and bounds of the stance QP (constraint matrix is constant, see ``friction_rows``)."""
    # M = a G  (6 x 12)
    for i in range(6):
        for j in range(12):
            s = 0.0
            for k in range(6):
                s += a[i, k] * g_map[k, j]
            out_m[i, j] = s
    # residual offset e = b - pdd_des
    for j in range(12):
        for k in range(j, 12):
            s = 0.0
            for i in range(6):
                s += out_m[i, j] * q_weight[i] * out_m[i, k]
            out_h[j, k] = s
            out_h[k, j] = s
        out_h[j, j] += r_weight
        s = 0.0
        for i in range(6):
            s += out_m[i, j] * q_weight[i] * (b[i] - pdd_des[i])
        out_g[j] = s
    for leg in range(4):
        for ax in range(2):
            out_bu[3 * leg + ax] = _INF
            out_bl[3 * leg + ax] = -_INF
        if contact[leg]:
            out_bl[3 * leg + 2] = fz_min
            out_bu[3 * leg + 2] = fz_max
        else:
            out_bl[3 * leg + 2] = 0.0
            out_bu[3 * leg + 2] = 0.0
    for row in range(16):
        out_bu[12 + row] = 0.0
        out_bl[12 + row] = -_INF


@kernel
def fill_torque_rows(jac, rot, contact, torque_limit, out_a, out_bu, out_bl, first_row,
                     first_bound):
    """Rows ``J_i' R'`` (leg i's joint torques per unit foot force) and their +-limit bounds
    (``torque_limit`` (12,) [N m], per joint).

    ``out_a[first_row + 3 i + j, 3 i:3 i + 3] = (R J_i)[:, j]'``: joint j of leg i needs
    ``-(R J_i)[:, j] . f_i`` [N m] to produce the ground force ``f_i`` (the foot pushes with
    ``-f_i``). Swing legs carry f = 0, so their rows are left unbounded.
    """
    for leg in range(4):
        for j in range(3):
            row = first_row + 3 * leg + j
            for c in range(3):
                s = 0.0
                for k in range(3):
                    s += rot[c, k] * jac[leg, k, j]
                out_a[row, 3 * leg + c] = s
            if contact[leg]:
                out_bu[first_bound + 3 * leg + j] = torque_limit[3 * leg + j]
                out_bl[first_bound + 3 * leg + j] = -torque_limit[3 * leg + j]
            else:
                out_bu[first_bound + 3 * leg + j] = _INF
                out_bl[first_bound + 3 * leg + j] = -_INF


@kernel
def fill_stance_qp(a, b, r_world, contact, pdd_des, jac, rot, q_weight, r_weight, fz_min,
                   fz_max, torque_limit, limits_torque, out_g_map, out_m, out_h, out_g, out_a,
                   out_bu, out_bl):
    """The whole build in one call: grasp map, cost and bounds, and (``limits_torque``) the
    torque rows 16-27 with their bounds."""
    fill_grasp_map(r_world, out_g_map)
    fill_qp(a, b, out_g_map, contact, pdd_des, q_weight, r_weight, fz_min, fz_max, out_m, out_h,
            out_g, out_bu, out_bl)
    if limits_torque:
        fill_torque_rows(jac, rot, contact, torque_limit, out_a, out_bu, out_bl, 16, 28)


# StanceForceQP's buffer (see :mod:`.packed`): the grasp map G (6, 12) and M = a G (6, 12) of
# the last build, the forces (12, DAQP's solution), the cost weights Q (6), the joint-torque
# limits (12), then R, fz_min, fz_max and whether the torque rows are on (1.0 / 0.0); last, the
# outcome of a solve a controller's compiled step made (Q_OUTCOME_PENDING 1.0 until ``result``
# is read: DAQP's exit flag, iterations, whether x is finite, the solve time [s], NaN untimed).
(Q_G, Q_M, Q_FORCES, Q_WEIGHT, Q_TORQUE_LIMIT, Q_R_WEIGHT, Q_FZ_MIN, Q_FZ_MAX, Q_LIMITS_TORQUE,
 Q_OUTCOME_PENDING, Q_EXITFLAG, Q_ITERATIONS, Q_FINITE, Q_SOLVE_S,
 Q_SIZE) = offsets(72, 72, 12, 6, 12, 1, 1, 1, 1, 1, 1, 1, 1, 1)


@kernel
def fill_stance_qp_at(a, b, state, contact, pdd_des, qbuf, out_h, out_g, out_a, out_bu, out_bl):
    """:func:`fill_stance_qp` at a :class:`~.estimator.BaseState` buffer ``state`` (foot
    vectors, Jacobians, rotation) with the settings and outputs of the QP's buffer ``qbuf``."""
    rot, _, _, _, _, _, _, foot_world, jac, _ = state_views(state)
    fill_stance_qp(a, b, foot_world, contact, pdd_des, jac, rot, qbuf[Q_WEIGHT:Q_WEIGHT + 6],
                   qbuf[Q_R_WEIGHT], qbuf[Q_FZ_MIN], qbuf[Q_FZ_MAX],
                   qbuf[Q_TORQUE_LIMIT:Q_TORQUE_LIMIT + 12], qbuf[Q_LIMITS_TORQUE] != 0.0,
                   qbuf[Q_G:Q_G + 72].reshape((6, 12)), qbuf[Q_M:Q_M + 72].reshape((6, 12)), out_h,
                   out_g, out_a, out_bu, out_bl)


@kernel
def fill_and_solve_at(a, b, state, contact, pdd_des, qbuf, out_h, out_g, out_a, out_bu, out_bl,
                      addresses, result_words, x):
    """:func:`fill_stance_qp_at`, then DAQP on the QP just built
    (:func:`~resadapt.control.qp.daqp_call`): (exit flag, iterations, x finite)."""
    fill_stance_qp_at(a, b, state, contact, pdd_des, qbuf, out_h, out_g, out_a, out_bu, out_bl)
    return daqp_call(addresses, result_words, x)


_clock = time.perf_counter


def friction_rows(mu: float) -> np.ndarray:
    """A (16, 12) with A f <= 0 the friction pyramid: +-f_x - mu f_z <= 0, +-f_y - mu f_z <= 0."""
    a = np.zeros((16, 12))
    for leg in range(4):
        r, c = 4 * leg, 3 * leg
        a[r, c], a[r, c + 2] = 1.0, -mu
        a[r + 1, c], a[r + 1, c + 2] = -1.0, -mu
        a[r + 2, c + 1], a[r + 2, c + 2] = 1.0, -mu
        a[r + 3, c + 1], a[r + 3, c + 2] = -1.0, -mu
    return a


class StanceForceQP(InPlaceQPBuilder):
    """Preallocated stance QP; ``solve(a, b, r_world, contact, pdd_des, jac, rot)`` -> result
    (``r_world`` may be the state: see :meth:`build`).

    ``forces`` (12,) holds the command: the QP's solution, or the fallback when it failed;
    ground reaction forces on the robot, world frame [N]. ``torque_limit`` [N m] (finite; one
    number, or 12 in the legs' joint order) adds the 12 joint-torque rows, which need the leg
    Jacobians ``jac`` (4, 3, 3, trunk frame) and the trunk rotation ``rot`` at ``solve``.
    ``result`` (the last solve's, one object rewritten each step) carries ``problem``, the QP
    as just built.
    """

    def __init__(self, q_weight, r_weight: float, mu: float, fz_min: float, fz_max: float,
                 fallback_weight_n: float, torque_limit=np.inf):
        buf = self.buf = np.zeros(Q_SIZE)  # see Q_*
        self.q_weight = buf[Q_WEIGHT:Q_WEIGHT + 6]
        self.q_weight[:] = np.ascontiguousarray(q_weight, dtype=float)
        self.r_weight = float(r_weight)
        self.mu = float(mu)
        self.fz_min, self.fz_max = float(fz_min), float(fz_max)
        self.fallback_weight_n = float(fallback_weight_n)
        self.torque_limit = buf[Q_TORQUE_LIMIT:Q_TORQUE_LIMIT + 12]
        self.torque_limit[:] = np.broadcast_to(np.asarray(torque_limit, dtype=float), (12,))
        self.limits_torque = bool(np.isfinite(self.torque_limit).all())
        if np.isfinite(self.torque_limit).any() and not self.limits_torque:
            raise ConfigError("the stance QP's torque limits must be all finite or all inf")
        buf[Q_R_WEIGHT], buf[Q_FZ_MIN], buf[Q_FZ_MAX] = self.r_weight, self.fz_min, self.fz_max
        buf[Q_LIMITS_TORQUE] = float(self.limits_torque)
        n_rows = 16 + (12 if self.limits_torque else 0)
        self.forces = buf[Q_FORCES:Q_FORCES + 12]
        self._qp = InPlaceQP(12, n_rows, solution=self.forces)  # DAQP writes the forces
        self._qp.A[:16] = friction_rows(mu)
        self.G = buf[Q_G:Q_G + 72].reshape(6, 12)
        self.M = buf[Q_M:Q_M + 72].reshape(6, 12)
        self._no_jac, self._no_rot = np.zeros((4, 3, 3)), np.eye(3)  # unused placeholders
        qp = self._qp
        self._outputs = (qp.H, qp.g, qp.A, qp.bupper, qp.blower)

    def build(self, a, b, r_world, contact, pdd_des, jac=None, rot=None) -> QuadraticProgram:
        """The QP at this state, built in place (``problem``). ``r_world`` (4, 3) [m, world]:
        the feet relative to the trunk origin; or a :class:`~.estimator.BaseState`, whose
        feet, Jacobians and rotation are used, in one compiled call on the state's buffer (the
        control step's build; ``jac``, ``rot`` are then not given)."""
        qp = self._qp
        if r_world.__class__ is not np.ndarray:
            fill_stance_qp_at(a, b, r_world.buf, contact, pdd_des, self.buf, *self._outputs)
            return qp.problem
        if jac is None or rot is None:
            if self.limits_torque:
                raise ShapeError("a torque-limited stance QP needs the leg Jacobians and rot")
            jac, rot = self._no_jac, self._no_rot
        fill_stance_qp(a, b, r_world, contact, pdd_des, jac, rot, self.q_weight, self.r_weight,
                       self.fz_min, self.fz_max, self.torque_limit, self.limits_torque, self.G,
                       self.M, qp.H, qp.g, qp.A, qp.bupper, qp.blower)
        return qp.problem

    def solve(self, a, b, r_world, contact, pdd_des, jac=None, rot=None) -> QPResult:
        """Build (see :meth:`build`: ``r_world`` may be the state) and solve; on failure
        ``forces`` holds the fallback (weight over stance feet).

        Given the state and DAQP's direct call (:meth:`InPlaceQP.direct_operands`), both are
        one compiled call (:func:`fill_and_solve_at`; ``result.solve_time_s`` then times that
        call, the build included). A replaced ``build`` (a profiler's timer, a test's spy) is
        honoured: then :meth:`build` and the QP's own ``solve``, one after the other.
        """
        qp = self._qp
        self.buf[Q_OUTCOME_PENDING] = 0.0
        operands = None
        if r_world.__class__ is not np.ndarray and "build" not in self.__dict__:
            operands = qp.direct_operands()
        if operands is None:
            self.build(a, b, r_world, contact, pdd_des, jac, rot)
            result = qp.solve()
        else:
            t0 = _clock()
            exitflag, iterations, finite = fill_and_solve_at(
                a, b, r_world.buf, contact, pdd_des, self.buf, *self._outputs, *operands)
            result = qp.record_direct(exitflag, iterations, finite, _clock() - t0)
        if not result.found:
            self.fallback(contact)
        elif result.x is not self.forces:  # DAQP's wrapper returns its own array
            self.forces[:] = result.x
        return result

    def step_table(self) -> np.ndarray | None:
        """DAQP's table (:meth:`~resadapt.control.qp.InPlaceQP.direct_table`) for a
        controller's own compiled call that builds this QP (:func:`fill_stance_qp_at`) and
        solves it (:func:`~resadapt.control.qp.daqp_call_table`) as :meth:`solve` does given
        the state; None when :meth:`solve` would not make that call: this object's ``build``
        or ``solve`` replaced (a profiler's timer, a test's spy), or the QP's direct call
        unavailable or hooked. The caller reports the solve through :meth:`record_step`."""
        own = self.__dict__
        if "build" in own or "solve" in own:
            return None
        return self._qp.direct_table()

    def record_step(self, exitflag: int, iterations: int, finite: bool, solve_time_s: float,
                    contact) -> QPResult:
        """``result`` of a solve made through :meth:`step_table` (what
        :func:`~resadapt.control.qp.daqp_call_table` returned), as :meth:`solve` fills it; on
        failure ``forces`` holds the fallback."""
        self.buf[Q_OUTCOME_PENDING] = 0.0
        result = self._qp.record_direct(exitflag, iterations, finite, solve_time_s)
        if not result.found:
            self.fallback(contact)
        return result

    def step_guard(self) -> tuple:
        """What a :meth:`step_table` answer rests on besides this object's arrays, for a
        caller that keeps DAQP's table and checks every step that nothing changed:
        ``(own_dict, in_place_dict, solver_module, solver_solve, in_place_class, class_solve)``.
        The table stays good while none of ``build``, ``solve``, ``step_table``,
        ``record_step`` is in ``own_dict``, ``solve`` is not in ``in_place_dict``, and
        ``solver_module.solve`` / ``in_place_class.solve`` are still the objects given (then
        DAQP's direct call is the one :meth:`InPlaceQP.solve` makes; call only after
        :meth:`step_table` gave a table)."""
        qp = self._qp
        return self.__dict__, qp.__dict__, daqp, daqp.solve, type(qp), type(qp).solve

    @property
    def result(self) -> QPResult:
        """The last solve's result. A solve made inside a controller's compiled step (which
        writes its outcome into the ``Q_OUTCOME_PENDING`` block of ``buf``, and the fallback
        forces itself when it fails) is recorded here, when first read: the step then spends no
        Python on a result nobody reads. (``in_place.result`` is the same object, brought up
        to date by this read; a tool that needs every solve's result hooks ``solve``, which
        takes the controller's two-call step.)"""
        buf = self.buf
        if buf[Q_OUTCOME_PENDING] != 0.0:
            buf[Q_OUTCOME_PENDING] = 0.0
            self._qp.record_direct(int(buf[Q_EXITFLAG]), int(buf[Q_ITERATIONS]),
                                   buf[Q_FINITE] != 0.0, float(buf[Q_SOLVE_S]))
        return self._qp.result

    def fallback(self, contact) -> None:
        """Safe command: the nominal weight shared equally, vertically, by the stance feet."""
        self.forces[:] = 0.0
        n = int(np.count_nonzero(contact))
        if n:
            for leg in range(4):
                if contact[leg]:
                    self.forces[3 * leg + 2] = self.fallback_weight_n / n


def build_qp(a, b, r_world, contact, pdd_des, q_weight=(1, 1, 1, 10, 10, 1), r_weight=1e-4,
             mu=0.45, fz_min=10.8, fz_max=1080.0, torque_limit=np.inf, jac=None,
             rot=None) -> QuadraticProgram:
    """The stance QP for the given model and state, as an inspectable object (for tests)."""
    solver = StanceForceQP(q_weight, r_weight, mu, fz_min, fz_max, 0.0, torque_limit)
    solver.build(np.ascontiguousarray(a, dtype=float), np.ascontiguousarray(b, dtype=float),
                 np.ascontiguousarray(r_world, dtype=float), np.asarray(contact, dtype=bool),
                 np.ascontiguousarray(pdd_des, dtype=float),
                 None if jac is None else np.ascontiguousarray(jac, dtype=float),
                 None if rot is None else np.ascontiguousarray(rot, dtype=float))
    return solver.problem.copy()
