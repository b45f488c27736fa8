"""RABBIT's CLF-QP (paper eq. 17, with eq. 18 when a residual is learned).

Decision variables x = [u (4, stance order) [N m]; delta (slack)]::

    minimize    w_u u'u + w_mu |a u + b - mu_t|^2 + w_s |u - u_prev|^2 + p delta^2
    subject to  L_f V + L_g V (a u + b) <= -c V + delta        (C1 with C2 substituted)
                -u_max <= u <= u_max                           (C3)

The paper's cost is u'u (w_mu = 0). At 1 kHz that leaves every output acceleration orthogonal
to L_g V free: near eta = 0 the constraint barely binds, the legs fall for a period and the
sampled system chatters on the constraint boundary with V creeping up. A weight on the
output acceleration mu = a u + b (the min-norm RES-CLF QP of Galloway et al. 2015) removes
that; ``w_u`` keeps the torque term of the paper. ``w_s`` penalises the change from the last
input (``u_prev``, the motors' last torques in the current stance order): without it the
solution, pinned to the constraint, alternates between two torques every period on the heavy
plants and excites the compliant stance contact (measured on mass2x: with the plant's own
parameters in the controller's model the torques still alternate by ~80 N m from one period
to the next; with the learned residual they go bang-bang at +-150 N m for tens of ms, the
stance foot's normal force swings 0-2000 N and labels are off by 10^2 rad/s^2, until it
falls). The acceleration target ``mu_t`` is 0 (min-norm, default) or the RES-CLF's own LQR
feedback -K_eps eta (``accel_target = "lqr"``, which tracks a linear feedback and leaves the
constraint inactive most of the time; measured: with it the nominal controller itself walks
mass2x). All are settable (``clf.torque_weight``, ``clf.accel_weight``, ``clf.smooth_weight``,
``clf.accel_target``).

with (a, b) = (a_bar, b_bar) for the nominal controller and (a_bar + a_res, b_bar + b_res)
with the online residual. The QP is built in place into preallocated arrays
(:class:`~resadapt.control.qp.InPlaceQP`; ``problem`` shows it as a
:class:`~resadapt.control.qp.QuadraticProgram`), then solved; if the solver fails,
:meth:`ClfQp.fallback` gives the clipped input-output linearisation with the RES-CLF's LQR
feedback.
"""

from __future__ import annotations

import math
import time

import daqp
import numpy as np

from resadapt._compiled import keyed_njit, stamp
from resadapt.control import qp as _qp
from resadapt.control.clf import RESCLF
from resadapt.control.qp import (
    D_SIZE,
    D_X,
    InPlaceQP,
    InPlaceQPBuilder,
    QPResult,
    QuadraticProgram,
    daqp_accepted,
    daqp_call,
    daqp_call_table,
)
from resadapt.sim.mujoco_c import f64_array

# the files this module's kernels compile in (their disk cache key: resadapt._compiled)
SOURCES = ("robots/biped/clf_qp.py", *_qp.SOURCES, "_compiled.py")
_kernel = keyed_njit(*SOURCES)


@_kernel
def build_kernel(eta, a, b, p_eps, rate, torque_weight, accel_weight, slack_weight, u_prev,
                 smooth_weight, k_target, H, g, A, upper, work):
    """Fill H (m+1 square), g, A (1 x m+1), upper (1); return (V, L_f V).

    ``k_target`` (m x 2m): the acceleration target is mu_t = -k_target eta (zeros: min-norm).
    ``work`` (3m): scratch for P_eps eta and b - mu_t (passed in: an allocation per step costs
    more than the arithmetic).
    """
    m = a.shape[0]
    n2 = 2 * m
    pe = work[:n2]
    for i in range(n2):
        acc = 0.0
        for j in range(n2):
            acc += p_eps[i, j] * eta[j]
        pe[i] = acc
    v = 0.0
    for i in range(n2):
        v += eta[i] * pe[i]
    lfv = 0.0
    for i in range(m):
        lfv += 2.0 * pe[i] * eta[m + i]
    lgv_b = 0.0
    for i in range(m):
        lgv_b += 2.0 * pe[m + i] * b[i]
    for k in range(m):
        acc = 0.0
        for i in range(m):
            acc += 2.0 * pe[m + i] * a[i, k]
        A[0, k] = acc
    A[0, m] = -1.0
    upper[0] = -rate * v - lfv - lgv_b
    for r in range(m + 1):
        for c in range(m + 1):
            H[r, c] = 0.0
        g[r] = 0.0
    w = 2.0 * accel_weight
    b_t = work[n2:n2 + m]  # b - mu_t
    for i in range(m):
        acc = b[i]
        for j in range(n2):
            acc += k_target[i, j] * eta[j]
        b_t[i] = acc
    for r in range(m):
        for c in range(m):
            acc = 0.0
            for i in range(m):
                acc += a[i, r] * a[i, c]
            H[r, c] = w * acc
        H[r, r] += 2.0 * (torque_weight + smooth_weight)
        acc = 0.0
        for i in range(m):
            acc += a[i, r] * b_t[i]
        g[r] = w * acc - 2.0 * smooth_weight * u_prev[r]
    H[m, m] = 2.0 * slack_weight
    return v, lfv


# layout of ClfQp.ws: the scalars, then u_prev (m), P_eps (2m x 2m), k_target (m x 2m), the
# build's scratch (3m)
Q_RATE, Q_TORQUE_WEIGHT, Q_ACCEL_WEIGHT, Q_SLACK_WEIGHT, Q_SMOOTH_WEIGHT, Q_V, Q_LFV = range(7)
Q_U_PREV = 7


@_kernel
def build_ws_kernel(eta, a, b, ws, H, g, A, upper):
    """:func:`build_kernel` with its settings, u_prev, P_eps and k_target read from one
    workspace ``ws`` (layout ``Q_*``), V and L_f V written into it."""
    m = a.shape[0]
    n2 = 2 * m
    o_p = Q_U_PREV + m
    o_k = o_p + n2 * n2
    o_w = o_k + m * n2
    v, lfv = build_kernel(eta, a, b, ws[o_p:o_k].reshape((n2, n2)), ws[Q_RATE],
                          ws[Q_TORQUE_WEIGHT], ws[Q_ACCEL_WEIGHT], ws[Q_SLACK_WEIGHT],
                          ws[Q_U_PREV:o_p], ws[Q_SMOOTH_WEIGHT],
                          ws[o_k:o_w].reshape((m, n2)), H, g, A, upper, ws[o_w:o_w + 3 * m])
    ws[Q_V] = v
    ws[Q_LFV] = lfv


@_kernel
def build_and_solve_kernel(eta, a, b, ws, H, g, A, upper, addresses, result_words, x):
    """:func:`build_ws_kernel`, then DAQP on the QP just built
    (:func:`~resadapt.control.qp.daqp_call`): (exit flag, iterations, x finite)."""
    build_ws_kernel(eta, a, b, ws, H, g, A, upper)
    return daqp_call(addresses, result_words, x)


@_kernel
def take_input(x, stance, u, u_prev, torque):
    """The first four entries of ``x`` become this step's input ``u`` and the QP's last input
    ``u_prev`` (stance order), and ``torque`` (motor order); returns the slack ``x[4]`` (NaN
    when ``x`` has only the four inputs)."""
    for k in range(4):
        u[k] = x[k]
        u_prev[k] = x[k]
    if stance == 0:
        for k in range(4):
            torque[k] = x[k]
    else:  # stance order [left hip, left knee, right hip, right knee]
        for k in range(4):
            torque[k] = x[(k + 2) % 4]
    return x[4] if x.shape[0] > 4 else math.nan


# the addresses of ClfQp's step table (ClfQp.solve_and_take): the CLF state, the QP's arrays,
# the controller's input (stance order) and motor torques
S_ETA, S_H, S_G, S_A, S_UPPER, S_U, S_TORQUE, S_SIZE = range(8)


@_kernel
def step_kernel(a, b, ws, table, daqp_table, stance, stamps, at):
    """One control step's QP in one compiled call: :func:`build_ws_kernel` on the arrays at
    the addresses of ``table`` (``S_*``), DAQP on it (:func:`~resadapt.control.qp.
    daqp_call_table`), and, when it found a solution, :func:`take_input` of it into the
    controller's u, u_prev and torques. Returns (exit flag, iterations, x finite, slack).

    ``stamps``: a profiler's stamp array (its address; 0 = not profiling), into which the
    build's end goes at entry ``at`` and DAQP's at ``at + 1``
    (:class:`~resadapt.sim.profile.StampProfiler`)."""
    m = a.shape[0]
    n = m + 1
    H = f64_array(table[S_H], n * n).reshape((n, n))
    A = f64_array(table[S_A], n).reshape((1, n))
    build_ws_kernel(f64_array(table[S_ETA], 2 * m), a, b, ws, H, f64_array(table[S_G], n), A,
                    f64_array(table[S_UPPER], 1))
    stamp(stamps, at)
    exitflag, iterations, finite = daqp_call_table(daqp_table)
    stamp(stamps, at + 1)
    slack = math.nan
    if daqp_accepted(exitflag, finite):
        slack = take_input(f64_array(daqp_table[D_X], n), stance, f64_array(table[S_U], m),
                           ws[Q_U_PREV:Q_U_PREV + m], f64_array(table[S_TORQUE], m))
    return exitflag, iterations, finite, slack


# layout of ClfQp.step_table(): the QP's workspace ``ws`` (address, length), then
# step_kernel's table (S_*), then DAQP's (InPlaceQP.direct_table, D_*)
T_WS, T_WS_N, T_STEP = 0, 1, 2
T_DAQP = T_STEP + S_SIZE
T_SIZE = T_DAQP + D_SIZE


@_kernel
def step_table_kernel(a, b, table, first, stance, stamps, at):
    """:func:`step_kernel` with the workspace and both address tables read from one table
    (``ClfQp.step_table``, from ``first`` on): one array argument instead of three, so that
    another compiled call (the controller's whole step) can make the QP's part."""
    ws = f64_array(table[first + T_WS], table[first + T_WS_N])
    return step_kernel(a, b, ws, table[first + T_STEP:first + T_DAQP],
                       table[first + T_DAQP:first + T_SIZE], stance, stamps, at)


def _ws_scalar(index: int, doc: str) -> property:
    def get(self) -> float:
        return float(self.ws[index])

    def put(self, value: float) -> None:
        self.ws[index] = value

    return property(get, put, doc=doc)


_clock = time.perf_counter


class ClfQp(InPlaceQPBuilder):
    """Builds and solves the CLF-QP for given output terms, in preallocated arrays.

    ``solve`` returns the :class:`~resadapt.control.qp.QPResult` of every step (one object,
    rewritten each solve), whose ``problem`` is the QP as just built: ``result.copy()`` keeps
    one past the next step.
    """

    def __init__(self, clf: RESCLF, torque_limit: float, slack_weight: float,
                 solver: str = "daqp", torque_weight: float = 1.0, accel_weight: float = 0.0,
                 smooth_weight: float = 0.0, accel_target: str = "zero"):
        m = clf.n
        self._qp = InPlaceQP(m + 1, 1, solver)  # an unknown solver raises here
        self.clf = clf
        self.accel_target = accel_target
        # every setting the build reads, in one array (layout Q_*): one argument to the kernel
        n2 = 2 * m
        ws = self.ws = np.zeros(Q_U_PREV + m + n2 * n2 + m * n2 + 3 * m)
        self.u_prev = ws[Q_U_PREV:Q_U_PREV + m]  # last applied input, for the smoothing term
        o_p = Q_U_PREV + m
        ws[o_p:o_p + n2 * n2] = np.asarray(clf.P_eps, dtype=float).reshape(-1)
        self._k_target = ws[o_p + n2 * n2:o_p + n2 * n2 + m * n2].reshape(m, n2)
        if accel_target == "lqr":
            self._k_target[:] = clf.K_eps
        ws[Q_RATE] = clf.rate
        self.smooth_weight = smooth_weight
        self.torque_weight = torque_weight
        self.accel_weight = accel_weight
        self.torque_limit = torque_limit
        self.slack_weight = slack_weight
        self.solver = solver
        # torque box on u, the slack free, the CLF row bounded above only
        self._qp.blower[:m] = -torque_limit
        self._qp.bupper[:m] = torque_limit
        self._upper = self._qp.bupper[m + 1:]  # the CLF row's bound, refilled by build
        self.slack = math.nan  # the slack of solve_and_take's solution (NaN: none)
        # solve_and_take's addresses, and the arrays they are of
        self._table = self._bound_eta = self._bound_u = self._bound_torque = None

    torque_weight = _ws_scalar(Q_TORQUE_WEIGHT, "w_u, the weight of u'u")
    accel_weight = _ws_scalar(Q_ACCEL_WEIGHT, "w_mu, the weight of |a u + b - mu_t|^2")
    slack_weight = _ws_scalar(Q_SLACK_WEIGHT, "p, the weight of the slack's square")
    smooth_weight = _ws_scalar(Q_SMOOTH_WEIGHT, "w_s, the weight of |u - u_prev|^2")
    V = _ws_scalar(Q_V, "the CLF's V at the last build")
    LfV = _ws_scalar(Q_LFV, "L_f V at the last build")

    def build(self, eta: np.ndarray, a: np.ndarray, b: np.ndarray) -> QuadraticProgram:
        """The QP at this state, built in place (``problem``)."""
        qp = self._qp
        build_ws_kernel(eta, a, b, self.ws, qp.H, qp.g, qp.A, self._upper)
        return qp.problem

    def solve(self, eta: np.ndarray, a: np.ndarray, b: np.ndarray) -> QPResult:
        """Build and solve; a solver failure comes back as ``found=False``, never raised.

        With DAQP's direct call (:meth:`InPlaceQP.direct_operands`) both are one compiled
        call (:func:`build_and_solve_kernel`; ``result.solve_time_s`` then times that call,
        the build's ~0.5 us included). A replaced ``build`` (a profiler's timer, a test's
        spy) is honoured: then :meth:`build` and the QP's own ``solve``, one after the other.
        """
        qp = self._qp
        operands = None if "build" in self.__dict__ else qp.direct_operands()
        if operands is None:
            self.build(eta, a, b)
            return qp.solve()
        t0 = _clock()
        exitflag, iterations, finite = build_and_solve_kernel(
            eta, a, b, self.ws, qp.H, qp.g, qp.A, self._upper, *operands)
        return qp.record_direct(exitflag, iterations, finite, _clock() - t0)

    def solve_and_take(self, eta: np.ndarray, a: np.ndarray, b: np.ndarray, stance: int,
                       u: np.ndarray, torque: np.ndarray) -> QPResult:
        """:meth:`solve`, then, when it found a solution, its inputs into ``u`` (stance order),
        ``u_prev`` and ``torque`` (motor order) (:func:`take_input`; ``slack`` its slack).

        One compiled call (:func:`step_table_kernel`) when :meth:`step_table` gives a table
        (DAQP's direct call, neither :meth:`solve` nor :meth:`build` replaced: a profiler's
        timers, the bench's recorder, a test's spy are honoured: then those calls, one after
        the other)."""
        table = self.step_table(eta, u, torque)
        if table is None:
            return self._solve_then_take(eta, a, b, stance, u, torque)
        t0 = _clock()
        exitflag, iterations, finite, slack = step_table_kernel(a, b, table, 0, stance, 0, 0)
        return self.record_step(exitflag, iterations, finite, slack, _clock() - t0)

    def step_table(self, eta: np.ndarray, u: np.ndarray, torque: np.ndarray) -> np.ndarray | None:
        """The int64 table (layout ``T_*``) with which :func:`step_table_kernel` makes the step
        :meth:`solve_and_take` would make for these arrays, or None when that would be the
        separate calls (DAQP's direct call unavailable or replaced, :meth:`solve` or
        :meth:`build` replaced). ``eta``, ``u``, ``torque``: the same arrays every step (their
        addresses are kept; ``eta`` must be a view of an array that outlives this object, as
        the controller's outputs are). After the call, :meth:`record_step` with what it
        returned."""
        daqp_table = self._qp.direct_table()
        d = self.__dict__
        if daqp_table is None or "solve" in d or "build" in d:
            return None
        if eta is not self._bound_eta or u is not self._bound_u or torque is not self._bound_torque:
            self._bind_step(eta, u, torque, daqp_table)
        return self._table

    def step_guard(self) -> tuple:
        """What a :meth:`step_table` answer rests on besides this object's arrays, for a
        caller that keeps the table and checks every step that nothing changed:
        ``(own_dict, in_place_dict, solver_module, solver_solve, in_place_class, class_solve)``.
        The table stays good while ``solve``/``build`` are not in ``own_dict``, ``solve`` is not
        in ``in_place_dict``, and ``solver_module.solve`` / ``in_place_class.solve`` are still
        the objects given (then DAQP's direct call is the one :meth:`InPlaceQP.solve` makes; call
        only after :meth:`step_table` gave a table)."""
        qp = self._qp
        return self.__dict__, qp.__dict__, daqp, daqp.solve, type(qp), type(qp).solve

    def record_step(self, exitflag: int, iterations: int, finite: bool, slack: float,
                    solve_time_s: float) -> QPResult:
        """``result`` and ``slack`` after a call of :func:`step_table_kernel` (what it returned,
        and the time the caller measured, which then times that whole call)."""
        self.slack = slack
        return self._qp.record_direct(exitflag, iterations, finite, solve_time_s)

    def _solve_then_take(self, eta, a, b, stance, u, torque) -> QPResult:
        result = self.solve(eta, a, b)
        self.slack = math.nan
        if result.found:
            self.slack = take_input(result.x, stance, u, self.u_prev, torque)
        return result

    def _bind_step(self, eta: np.ndarray, u: np.ndarray, torque: np.ndarray,
                   daqp_table: np.ndarray) -> None:
        """The addresses :func:`step_table_kernel` reads (``T_*``), of arrays kept referenced."""
        qp = self._qp
        arrays = (eta, qp.H, qp.g, qp.A, self._upper, u, torque)
        for x in arrays:
            if x.dtype != np.float64 or not x.flags.c_contiguous:
                raise ValueError("solve_and_take needs contiguous float64 arrays")
        self._table = np.array([self.ws.ctypes.data, self.ws.shape[0],
                                *(x.ctypes.data for x in arrays), *daqp_table], dtype=np.int64)
        self._bound_eta, self._bound_u, self._bound_torque = eta, u, torque

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        # addresses: rebuilt in the new process
        state["_table"] = state["_bound_eta"] = state["_bound_u"] = state["_bound_torque"] = None
        return state

    def vdot(self, eta: np.ndarray, a: np.ndarray, b: np.ndarray, u: np.ndarray) -> float:
        """V_dot under the model (a, b) for input ``u``."""
        _, lfv, lgv = self.clf.lie_derivatives(eta)
        return lfv + float(lgv @ (a @ u + b))

    def fallback(self, eta: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Clipped I/O linearisation u = a^-1 (-b - K eta); zeros if a is singular."""
        mu = -self.clf.K_eps @ eta
        try:
            u = np.linalg.solve(a, mu - b)
        except np.linalg.LinAlgError:
            return np.zeros(self.clf.n)
        if not np.all(np.isfinite(u)):
            return np.zeros(self.clf.n)
        return np.clip(u, -self.torque_limit, self.torque_limit)
