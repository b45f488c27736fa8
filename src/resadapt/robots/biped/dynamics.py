"""Nominal output dynamics of RABBIT, stance foot pinned: a_bar = L_g L_f y, b_bar = L_f^2 y.

The controller's model is a separate MuJoCo model with NOMINAL parameters and no contact. At
the measured state (q, qd), with M the inertia, h = C qd + g (``qfrc_bias``), B the actuation
matrix (inputs in stance-relative order, see :mod:`gait`) and the stance foot's rolling
constraint ``J_c qdd + Jdot_c qd = 0`` (x: foot centre minus r times the tibia angle, z: foot
centre)::

    M qdd + h = B u + J_c' lambda
    lambda    = -(J_c M^-1 J_c')^-1 (Jdot_c qd + J_c M^-1 (B u - h))
    qdd       = A_q u + b_q
    ydd       = J_y qdd + Jdot_y qd = a_bar u + b_bar

The terms need M's factor, h and two solves with M: MuJoCo's ``mj_kinematics``, ``mj_comPos``,
``mj_makeM``, ``mj_factorM``, ``mj_comVel`` and ``mj_rne`` (the part of ``mj_forward`` that
computes them; the rest of it, collision, constraints, actuation and sensors, has nothing to
do in this contact-free, unactuated model), then ``mj_solveM`` for ``-M^-1 h`` and for
``M^-1 [B'; J_c']``, all called from one compiled kernel (:func:`nominal_kernel`, through
:mod:`resadapt.sim.mujoco_c`). The results equal ``mj_forward`` + ``mj_solveM`` through the
Python bindings bit for bit (checked once per process before the kernel is used, and in the
tests); where the C library cannot be reached the bindings are used.

:func:`rigid_impact` is the HZD literature's impact model (rigid, plastic, instantaneous; the
old stance foot lifts off), used to verify the gait and the model (tests); the simulated plant
has MuJoCo's soft contact instead (docs/biped.md, Model).
"""

from __future__ import annotations

import mujoco
import numpy as np

from resadapt._compiled import keyed_njit
from resadapt.robots.biped import constants as C
from resadapt.sim import mujoco_c
from resadapt.sim.mujoco_c import call, call_rne, call_solve_m, f64_array

# the files this module's kernels compile in (their disk cache key: resadapt._compiled)
SOURCES = ("robots/biped/dynamics.py", "robots/biped/constants.py", "sim/mujoco_c.py")
_kernel = keyed_njit(*SOURCES)


@_kernel
def stance_foot_kernel(q, qd, stance, l_femur, l_toe, radius, jac_c, jdot_qd):
    """Rolling-foot constraint Jacobian J_c (2 x 7) and Jdot_c qd (2) of the stance foot."""
    hip = 3 if stance == 0 else 5
    knee = hip + 1
    a1 = q[2] + q[hip]
    a2 = a1 + q[knee]
    w1 = qd[2] + qd[hip]
    w2 = w1 + qd[knee]
    c1, s1 = np.cos(a1), np.sin(a1)
    c2, s2 = np.cos(a2), np.sin(a2)
    for i in range(2):
        for j in range(7):
            jac_c[i, j] = 0.0
    jac_c[0, 0] = 1.0
    jac_c[1, 1] = 1.0
    jx1 = -l_femur * c1 - l_toe * c2
    jx2 = -l_toe * c2
    jz1 = l_femur * s1 + l_toe * s2
    jz2 = l_toe * s2
    jac_c[0, 2] = jx1 - radius
    jac_c[0, hip] = jx1 - radius
    jac_c[0, knee] = jx2 - radius
    jac_c[1, 2] = jz1
    jac_c[1, hip] = jz1
    jac_c[1, knee] = jz2
    jdot_qd[0] = l_femur * s1 * w1 * w1 + l_toe * s2 * w2 * w2
    jdot_qd[1] = l_femur * c1 * w1 * w1 + l_toe * c2 * w2 * w2


@_kernel
def prepare_kernel(q, qd, stance, geometry, qpos, qvel, rhs, jc_dqd):
    """Write (q, qd) into the model's ``qpos``, ``qvel`` and the right-hand sides ``rhs``
    (6 x 7) of the solve: B' (4 rows, stance order, ``gear`` at the stance-relative dofs) and
    J_c (2 rows, with ``jc_dqd`` = Jdot_c qd). ``geometry`` = (l_femur, l_toe, radius, gear)."""
    for i in range(7):
        qpos[i] = q[i]
        qvel[i] = qd[i]
    for k in range(4):
        for j in range(7):
            rhs[k, j] = 0.0
    first = 3 if stance == 0 else 5  # stance hip; the swing hip is the other pair
    other = 5 if stance == 0 else 3
    gear = geometry[3]
    rhs[0, first] = gear
    rhs[1, first + 1] = gear
    rhs[2, other] = gear
    rhs[3, other + 1] = gear
    stance_foot_kernel(q, qd, stance, geometry[0], geometry[1], geometry[2], rhs[4:6], jc_dqd)


@_kernel
def constrained_kernel(minv_rhs, qacc_free, jac_c, jc_dqd, jac_y, jy_dqd, a_out, b_out, work):
    """a_bar (4x4), b_bar (4) from the rows of M^-1 [B' (4 rows, stance order); J_c (2 rows)]
    (``minv_rhs``, 6 x 7) and ``qacc_free`` = -M^-1 h, the acceleration at zero input without
    the stance constraint. ``work`` (7 x 5) receives [A_q | b_q], qdd = A_q u + b_q (passed in:
    an allocation per step costs more than the arithmetic)."""
    # Lambda^-1 = J_c M^-1 J_c'  (2x2)
    l00 = 0.0
    l01 = 0.0
    l10 = 0.0
    l11 = 0.0
    for j in range(7):
        l00 += jac_c[0, j] * minv_rhs[4, j]
        l01 += jac_c[0, j] * minv_rhs[5, j]
        l10 += jac_c[1, j] * minv_rhs[4, j]
        l11 += jac_c[1, j] * minv_rhs[5, j]
    det = l00 * l11 - l01 * l10
    i00 = l11 / det
    i01 = -l01 / det
    i10 = -l10 / det
    i11 = l00 / det
    # columns 0..3: M^-1 B e_k; column 4: -M^-1 h; constraint rhs r = -(Jdot qd + J_c col)
    for k in range(5):
        r0 = 0.0
        r1 = 0.0
        if k < 4:
            for j in range(7):
                r0 -= jac_c[0, j] * minv_rhs[k, j]
                r1 -= jac_c[1, j] * minv_rhs[k, j]
            for j in range(7):
                work[j, k] = minv_rhs[k, j]
        else:
            r0 = -jc_dqd[0]
            r1 = -jc_dqd[1]
            for j in range(7):
                r0 -= jac_c[0, j] * qacc_free[j]
                r1 -= jac_c[1, j] * qacc_free[j]
            for j in range(7):
                work[j, k] = qacc_free[j]
        lam0 = i00 * r0 + i01 * r1
        lam1 = i10 * r0 + i11 * r1
        for j in range(7):
            work[j, k] = work[j, k] + minv_rhs[4, j] * lam0 + minv_rhs[5, j] * lam1
    for i in range(4):
        for k in range(4):
            acc = 0.0
            for j in range(7):
                acc += jac_y[i, j] * work[j, k]
            a_out[i, k] = acc
        acc = jy_dqd[i]
        for j in range(7):
            acc += jac_y[i, j] * work[j, 4]
        b_out[i] = acc


# layout of NominalDynamics.ws (one float array, so the compiled call takes one argument)
# (the last block: constrained_kernel's [A_q | b_q], 7 x 5)
W_GEOMETRY, W_RHS, W_MINV_RHS, W_JC_DQD, W_A, W_B, W_WORK, W_SIZE = 0, 4, 46, 88, 90, 106, 110, 145
# the data arrays of NominalDynamics.table, after its functions
T_QPOS, T_QVEL, T_QFRC_BIAS, T_QFRC_SMOOTH, T_QACC_SMOOTH = range(mujoco_c.FIRST_ARRAY,
                                                                  mujoco_c.FIRST_ARRAY + 5)
TABLE_ARRAYS = ("qpos", "qvel", "qfrc_bias", "qfrc_smooth", "qacc_smooth")


@_kernel
def nominal_kernel(q, qd, stance, jac_y, jy_dqd, ws, table):
    """:meth:`NominalDynamics.terms` in one compiled call: a_bar, b_bar into ``ws`` (layout
    ``W_*``), with MuJoCo's C functions called through ``table`` (:mod:`resadapt.sim.mujoco_c`).

    The MuJoCo part is what ``mj_forward`` does that these terms read: kinematics, centres of
    mass, M and its factor, velocities, and the bias h (``mj_rne`` without accelerations, into
    ``qfrc_bias``); then, as ``mj_fwdAcceleration`` does, ``qfrc_smooth = qfrc_passive - h +
    qfrc_applied + qfrc_actuator`` (all but h zero in this model: no passive element, no
    applied force, no control; ``0 - h`` is that sum exactly) and ``qacc_smooth = M^-1
    qfrc_smooth``.
    """
    nq = q.shape[0]
    geometry = ws[W_GEOMETRY:W_GEOMETRY + 4]
    rhs = ws[W_RHS:W_MINV_RHS].reshape((6, nq))
    minv_rhs = ws[W_MINV_RHS:W_JC_DQD].reshape((6, nq))
    jc_dqd = ws[W_JC_DQD:W_A]
    qpos = f64_array(table[T_QPOS], nq)
    qvel = f64_array(table[T_QVEL], nq)
    bias = f64_array(table[T_QFRC_BIAS], nq)
    smooth = f64_array(table[T_QFRC_SMOOTH], nq)
    qacc_free = f64_array(table[T_QACC_SMOOTH], nq)
    prepare_kernel(q, qd, stance, geometry, qpos, qvel, rhs, jc_dqd)
    m, d = table[mujoco_c.MODEL], table[mujoco_c.DATA]
    call(table[mujoco_c.F_KINEMATICS], m, d)
    call(table[mujoco_c.F_COM_POS], m, d)
    call(table[mujoco_c.F_MAKE_M], m, d)
    call(table[mujoco_c.F_FACTOR_M], m, d)
    call(table[mujoco_c.F_COM_VEL], m, d)
    call_rne(table[mujoco_c.F_RNE], m, d, 0, table[T_QFRC_BIAS])
    for i in range(nq):
        smooth[i] = 0.0 - bias[i]
    call_solve_m(table[mujoco_c.F_SOLVE_M], m, d, qacc_free, smooth, 1)
    call_solve_m(table[mujoco_c.F_SOLVE_M], m, d, minv_rhs, rhs, 6)
    constrained_kernel(minv_rhs, qacc_free, rhs[4:6], jc_dqd, jac_y, jy_dqd,
                       ws[W_A:W_B].reshape((4, 4)), ws[W_B:W_WORK],
                       ws[W_WORK:W_SIZE].reshape((7, 5)))


def rigid_impact(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray, qd: np.ndarray,
                 new_stance: int) -> tuple[np.ndarray, np.ndarray]:
    """Velocity just after a rigid plastic touchdown of leg ``new_stance``, and the impulse.

    Solves ``M (qd+ - qd-) = J' F``, ``J qd+ = 0`` with M the inertia of ``model`` at q and J
    the new stance foot's rolling-contact Jacobian (2 x 7). Returns (qd+ (7), F (2) [N s]:
    x, z impulse on the foot). Coordinates are not relabelled (qpos is physical; the stance
    label is the robot's). ``data`` is scratch space for ``model``.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    data.qpos[:] = q
    data.qvel[:] = qd
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    jac = np.zeros((2, 7))
    stance_foot_kernel(q, qd, new_stance, C.FEMUR_LENGTH_M, C.TIBIA_LENGTH_M - C.FOOT_RADIUS_M,
                       C.FOOT_RADIUS_M, jac, np.zeros(2))
    kkt = np.zeros((9, 9))
    kkt[:7, :7] = mass
    kkt[:7, 7:] = -jac.T
    kkt[7:, :7] = jac
    sol = np.linalg.solve(kkt, np.concatenate([mass @ qd, np.zeros(2)]))
    return sol[:7], sol[7:]


def swap_legs(x: np.ndarray) -> np.ndarray:
    """qpos or qvel with the right and left legs' joints exchanged (the relabelling that maps
    a left-stance state to the mirror right-stance one)."""
    x = np.asarray(x)
    return x[[0, 1, 2, 5, 6, 3, 4]]


def stance_dofs(stance: int) -> tuple[int, int, int, int]:
    """qpos/qvel indices of [stance hip, stance knee, swing hip, swing knee]."""
    return (3, 4, 5, 6) if stance == C.RIGHT else (5, 6, 3, 4)


class NominalDynamics:
    """The controller's RABBIT model: stance-pinned output dynamics at a measured state.

    ``mj_forward`` of the contact-free nominal model would factor M and give, with no control
    and no passive force in that model, ``qacc_smooth = -M^-1 h``; ``mj_solveM`` gives
    M^-1 [B'; J_c']. :meth:`terms` computes exactly that in one compiled call
    (:func:`nominal_kernel`) when MuJoCo's C library can be called from compiled code
    (``fused``), else through the Python bindings (:meth:`terms_bindings`, also the
    reference the compiled call is checked against).

    ``ws`` holds every array of the terms (``W_*`` offsets; ``a``, ``b``, ``jac_c``,
    ``jc_dqd`` are views of it); ``table`` the pointers of the compiled call (None: not
    fused).
    """

    def __init__(self, model: mujoco.MjModel, fused: bool = True):
        self.model = model
        self.data = mujoco.MjData(model)
        self.l_femur = C.FEMUR_LENGTH_M
        self.radius = C.FOOT_RADIUS_M
        self.l_toe = C.TIBIA_LENGTH_M - C.FOOT_RADIUS_M
        self.gear = float(model.actuator_gear[0, 0])
        nv = model.nv
        ws = self.ws = np.zeros(W_SIZE)
        self._geometry = ws[W_GEOMETRY:W_GEOMETRY + 4]
        self._geometry[:] = (self.l_femur, self.l_toe, self.radius, self.gear)
        self._rhs = ws[W_RHS:W_MINV_RHS].reshape(6, nv)  # [B'; J_c]
        self._minv_rhs = ws[W_MINV_RHS:W_JC_DQD].reshape(6, nv)
        self.jac_c = self._rhs[4:6]  # the stance foot's rolling-contact Jacobian (2 x 7)
        self.jc_dqd = ws[W_JC_DQD:W_A]
        self.a = ws[W_A:W_B].reshape(4, 4)
        self.b = ws[W_B:W_WORK]
        self._work = ws[W_WORK:W_SIZE].reshape(7, 5)
        d = self.data
        self._qpos, self._qvel, self._qacc_free = d.qpos, d.qvel, d.qacc_smooth
        self.table = None
        if fused and fused_terms_available():
            self.table = mujoco_c.pointer_table(model, d, TABLE_ARRAYS)

    @property
    def fused(self) -> bool:
        """:meth:`terms` is one compiled call (MuJoCo's C functions called from it)."""
        return self.table is not None

    def terms(self, q, qd, stance: int, jac_y, jy_dqd) -> tuple[np.ndarray, np.ndarray]:
        """(a_bar, b_bar) with ydd = a_bar u + b_bar, u in stance order [N m] -> [rad/s^2].

        The returned arrays are reused by the next call; copy them to keep them.
        """
        if self.table is None:
            return self.terms_bindings(q, qd, stance, jac_y, jy_dqd)
        nominal_kernel(q, qd, stance, jac_y, jy_dqd, self.ws, self.table)
        return self.a, self.b

    def terms_bindings(self, q, qd, stance: int, jac_y,
                       jy_dqd) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`terms` through the Python bindings: ``mj_forward``, ``mj_solveM``."""
        prepare_kernel(q, qd, stance, self._geometry, self._qpos, self._qvel, self._rhs,
                       self.jc_dqd)
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_solveM(self.model, self.data, self._minv_rhs, self._rhs)
        constrained_kernel(self._minv_rhs, self._qacc_free, self.jac_c, self.jc_dqd, jac_y,
                           jy_dqd, self.a, self.b, self._work)
        return self.a, self.b


_FUSED_OK: list[bool] = []  # decided once per process


def fused_terms_available() -> bool:
    """Can :func:`nominal_kernel` run here, and does it give what the bindings give, bit for
    bit (a_bar, b_bar, and the data's M factor and h), on probe states of the nominal model?
    Guards against a MuJoCo build whose functions differ from what the kernel assumes."""
    if not _FUSED_OK:
        ok = mujoco_c.library() is not None
        if ok:
            from resadapt.robots.biped.model import PlantParameters, build_model

            model = build_model(PlantParameters(), contact=False)
            fused = NominalDynamics(model, fused=False)
            fused.table = mujoco_c.pointer_table(model, fused.data, TABLE_ARRAYS)
            reference = NominalDynamics(model, fused=False)
            rng = np.random.default_rng(0)
            for stance in (C.RIGHT, C.LEFT, C.RIGHT):
                q, qd = rng.normal(size=model.nq), 3.0 * rng.normal(size=model.nv)
                jac_y, jy_dqd = rng.normal(size=(4, model.nv)), rng.normal(size=4)
                a, b = fused.terms(q, qd, stance, jac_y, jy_dqd)
                a_ref, b_ref = reference.terms_bindings(q, qd, stance, jac_y, jy_dqd)
                f, r = fused.data, reference.data
                ok = ok and all(np.array_equal(x, y) for x, y in (
                    (a, a_ref), (b, b_ref), (f.qLD, r.qLD), (f.qfrc_bias, r.qfrc_bias),
                    (f.qacc_smooth, r.qacc_smooth)))
        _FUSED_OK.append(bool(ok))
    return _FUSED_OK[0]
