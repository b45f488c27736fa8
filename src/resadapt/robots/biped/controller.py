"""RABBIT's controller: virtual constraints, nominal model, online residual, CLF-QP, speed limit.

Each control period (1 kHz), :meth:`BipedController.update` takes the joint readings (q, qd)
and returns motor torques:

1. ``outputs`` (:class:`~resadapt.robots.biped.gait.VirtualConstraints`): y, dy, J_y of the
   Bezier virtual constraints in force, and ydd_measured, the finite difference of dy over
   the last period (in which the last u was held);
2. ``residual`` (a :class:`~resadapt.learning.step.ResidualStep`, residual controller only)
   learns the last period's sample: label = ydd_measured - (a_bar u + b_bar) of the last step,
   covariate u the torque the plant applied (the QP keeps |u| within the limit the plant
   clips at, so commanded = applied). Samples whose difference straddles an impact or a held
   reading, or that fall in the ``impact_skip_steps`` after an impact (the soft impact settles
   in ~20-30 ms), are not learned from. Covariate and label pass through the same low-pass
   (``sample_cutoff_hz``, :mod:`~resadapt.robots.biped.stance_residual`);
3. ``nominal`` (:class:`~resadapt.robots.biped.dynamics.NominalDynamics`): a_bar, b_bar at the
   measured state, corrected by the residual (a = a_bar + a_res, b = b_bar + b_res, eq. 18).
   Gain check (:class:`~resadapt.learning.step.HurwitzGainCheck`): if ``a_bar^-1 a`` has an
   eigenvalue with real part below ``min_gain_ratio``, the step uses the nominal gain with the
   residual's prediction at the last input as offset, ``a = a_bar``, ``b = b_bar + a_res u_prev
   + b_res`` (counted in the residual step's ``fallbacks``). Relative to the nominal gain,
   G = a_bar^-1 a is I where the residual adds nothing and 1/s along an input direction that is
   s times heavier or weaker: the shipped plants' own models give min Re eig(G) >= 0.24, a
   heavier or weaker plant scales directions down, never reverses them; an eigenvalue near or
   below 0 means a window the torques did not excite (docs/biped.md). Steps 2 and 3 are one
   call, :meth:`ResidualStep.update`;
4. ``qp`` (:class:`~resadapt.robots.biped.clf_qp.ClfQp`): the CLF-QP gives u (stance order);
   if it fails, its fallback law (counted in ``qp_failures``). Mapped to the motors.

At a touchdown (:meth:`BipedController.touchdown`; the robot detects it) the stance label
swaps, ``speed`` (:class:`~resadapt.robots.biped.speed.OverspeedLimiter`) sets the new step's
swing-hip coefficients, the last input is re-ordered for the new stance (the QP's smoothing
term and the gain check's offset compare motor with motor), the acceleration estimate and the
sample filter restart, the hold-off begins and ``windows``
(:class:`~resadapt.robots.biped.stance_residual.WindowRestore`) may hand the residual the first
window of this leg's last stance.

Inputs and outputs are stance-relative ([stance hip, stance knee, swing hip, swing knee]);
torques returned are in motor order [right hip, right knee, left hip, left knee].
"""

from __future__ import annotations

import math
import time

import numpy as np

from resadapt._compiled import keyed_njit, stamp
from resadapt.control.clf import RESCLF
from resadapt.control.qp import daqp_accepted
from resadapt.learning import _step_kernels, make_learner
from resadapt.learning._step_kernels import update_kernel
from resadapt.learning._step_layout import (
    EV_FRESH,
    EV_HAVE_YDD,
    EV_HELD,
    EV_USABLE,
    P_EVENT,
    P_HAVE_HELD,
)
from resadapt.learning.step import HurwitzGainCheck, ResidualStep, trust_options
from resadapt.robots.biped import clf_qp, dynamics, gait
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.clf_qp import (
    S_U,
    T_STEP,
    ClfQp,
    step_table_kernel,
    take_input,
)
from resadapt.robots.biped.dynamics import (
    W_A,
    W_B,
    W_SIZE,
    W_WORK,
    NominalDynamics,
    nominal_kernel,
)
from resadapt.robots.biped.gait import (
    V_ACCEL,
    V_JAC_Y,
    V_JY_DQD,
    V_SIZE,
    Gait,
    VirtualConstraints,
    load_gait,
    outputs_ws_kernel,
)
from resadapt.robots.biped.model import PlantParameters, build_controller_model
from resadapt.robots.biped.scenarios import BipedConfig
from resadapt.robots.biped.speed import OverspeedLimiter
from resadapt.robots.biped.stance_residual import WindowRestore
from resadapt.robots.spec import check_controller
from resadapt.sim.mujoco_c import f64_array, i64_array

# the files this module's kernels compile in (their disk cache key: resadapt._compiled): the
# biped's outputs, model and CLF-QP kernels, the residual step's update, the profiler's stamps
SOURCES = ("robots/biped/controller.py", "robots/biped/constants.py", *gait.SOURCES,
           *dynamics.SOURCES, *clf_qp.SOURCES, *_step_kernels.SOURCES, "_compiled.py")
_kernel = keyed_njit(*SOURCES)

BIPED_CONTROLLERS = ("nominal", "residual", "oracle", "l1", "rl")

# the last input in the new stance order after a touchdown: the motors keep their torques
SWAP_LEGS = (2, 3, 0, 1)


@_kernel
def model_kernel(q, qd, stance, fresh, alpha, outputs_ws, nominal_ws, table):
    """The step's outputs and nominal model in one compiled call: y, dy, J_y, Jdot_y qd, the
    phase s and the finite-difference ydd into ``outputs_ws``
    (:func:`~resadapt.robots.biped.gait.outputs_ws_kernel`), then a_bar, b_bar at the same
    reading into ``nominal_ws`` (:func:`~resadapt.robots.biped.dynamics.nominal_kernel`).
    Returns (s, whether ydd is a new estimate)."""
    s, ready = outputs_ws_kernel(q, qd, stance, fresh, alpha, outputs_ws)
    nominal_kernel(q, qd, stance, outputs_ws[V_JAC_Y:V_JY_DQD].reshape((4, q.shape[0])),
                   outputs_ws[V_JY_DQD:V_ACCEL], nominal_ws, table)
    return s, ready


# the addresses model_table_kernel reads, after the nominal model's table: the reading q, qd,
# the outputs' workspace, the Bezier coefficients (4 x cols), the nominal model's workspace
M_Q, M_QD, M_OUTPUTS, M_ALPHA, M_COLS, M_NOMINAL = range(6)


@_kernel
def model_table_kernel(stance, fresh, table, first, stamps):
    """:func:`model_kernel` on arrays read through their addresses in ``table`` (from
    ``first`` on, ``M_*``; the nominal model's MuJoCo table before it): one argument array
    instead of six. ``stamps`` (a profiler's stamp array, 0 = none): the outputs' end goes
    into its entry 1 (:data:`STAMPED_PHASES`)."""
    nq = C.NQ
    q = f64_array(table[first + M_Q], nq)
    qd = f64_array(table[first + M_QD], nq)
    cols = table[first + M_COLS]
    alpha = f64_array(table[first + M_ALPHA], 4 * cols).reshape((4, cols))
    outputs_ws = f64_array(table[first + M_OUTPUTS], V_SIZE)
    # model_kernel's two calls, a stamp between them
    s, ready = outputs_ws_kernel(q, qd, stance, fresh, alpha, outputs_ws)
    stamp(stamps, 1)
    nominal_kernel(q, qd, stance, outputs_ws[V_JAC_Y:V_JY_DQD].reshape((4, nq)),
                   outputs_ws[V_JY_DQD:V_ACCEL], f64_array(table[first + M_NOMINAL], W_SIZE),
                   table)
    return s, ready


# The whole step's table, after the model's block (M_*): the residual step's arrays (its
# workspace, the learner's flat state f and s, each address and length; the corrected a and b;
# the outputs' ydd; the held input), whether the step forms its event itself (R_OWN), the
# profiler's stamp array (R_STAMPS: its address, 0 when not profiling), then the QP's
# (clf_qp.T_*). The nominal controller leaves R_* at 0 but R_STAMPS.
M_SIZE = 6
(R_WS, R_WS_N, R_F, R_F_N, R_S, R_S_N, R_A, R_B, R_YDD, R_U_HELD, R_OWN,
 R_STAMPS) = range(M_SIZE, M_SIZE + 12)
R_END = M_SIZE + 12

# The phases the whole-step kernels stamp (resadapt.sim.profile.StampProfiler), in order:
# stamp 0 as the kernel starts, stamp i + 1 where phase i ends. outputs: y, dy, J_y, Jdot_y
# qd, s and the finite-difference ydd; nominal_model: a_bar, b_bar; learner: the residual
# step's event and update (label, learn, corrected and gain-checked a, b; an empty interval
# for the nominal controller); qp_build: the CLF-QP into its arrays; qp_solve: DAQP's call
# alone; take_input: the solution into u, u_prev, the motor torques and the held input.
STAMPED_PHASES = ("outputs", "nominal_model", "learner", "qp_build", "qp_solve", "take_input")

# The residual step's compiled update for RABBIT's shape (4 inputs, 4 outputs, every row
# learned), the kernel ``ResidualStep.compiled_update()`` gives the biped's step (checked by
# identity when the step binds). A module global rather than a closure cell, so that the
# kernels below cache on disk: numba keys a closure's cache on its cells, and a kernel object
# pickles with a per-process id, which would compile the step again in every process.
RESIDUAL_UPDATE = update_kernel(4, 4, 4)


@_kernel
def nominal_step_kernel(stance, fresh, table, first):
    """The nominal controller's whole step in one compiled call: :func:`model_table_kernel`
    (outputs, a_bar, b_bar), then the CLF-QP on (a_bar, b_bar)
    (:func:`~resadapt.robots.biped.clf_qp.step_table_kernel`: build, DAQP, the solution into
    u, u_prev and the motor torques). Returns (s, ydd ready, exit flag, iterations, x finite,
    slack)."""
    stamps = table[first + R_STAMPS]
    stamp(stamps, 0)
    s, ready = model_table_kernel(stance, fresh, table, first, stamps)
    stamp(stamps, 2)
    if stamps != 0:  # no learner: an empty interval
        st = i64_array(stamps, 4)
        st[3] = st[2]
    nominal = f64_array(table[first + M_NOMINAL], W_SIZE)
    exitflag, iterations, finite, slack = step_table_kernel(
        nominal[W_A:W_B].reshape((4, 4)), nominal[W_B:W_WORK], table, first + R_END, stance,
        stamps, 4)
    stamp(stamps, 6)
    return s, ready, exitflag, iterations, finite, slack

@_kernel
def residual_step_kernel(stance, fresh, usable, table, first):
    """:func:`nominal_step_kernel` with the residual step's update between model and QP
    (:data:`RESIDUAL_UPDATE` on the arrays at ``R_*``: label and learn the held sample, the
    corrected, gain-checked a, b), the QP on that (a, b).

    The update's event (``ws[P_EVENT]``: fresh reading, usable sample, an acceleration
    estimate, an input held since the last update): with ``R_OWN`` set, formed here as
    ``ResidualStep.begin_update`` forms it, from ``fresh``, ``usable``, whether the outputs'
    call gave an estimate, and a hold since the last update (the caller makes this call only
    while the step holds a sample and the last step held its input); then, when the QP found
    a solution, its input is held as ``ResidualStep.hold`` holds it (``u_held = u``; the
    caller holds any other input). Without ``R_OWN`` the caller called ``begin_update``,
    told there is an estimate; when the outputs' call gave none (the first reading, a held
    one, or the first after a touchdown) that flag is taken out of the event. Returns what
    :func:`nominal_step_kernel` returns."""
    stamps = table[first + R_STAMPS]
    stamp(stamps, 0)
    s, ready = model_table_kernel(stance, fresh, table, first, stamps)
    stamp(stamps, 2)
    nominal = f64_array(table[first + M_NOMINAL], W_SIZE)
    ws = f64_array(table[first + R_WS], table[first + R_WS_N])
    own = table[first + R_OWN] != 0
    if own:
        event = EV_HELD
        if fresh:
            event += EV_FRESH
        if usable:
            event += EV_USABLE
        if ready:
            event += EV_HAVE_YDD
        ws[P_EVENT] = event
    elif not ready:
        event = int(ws[P_EVENT])
        if event & EV_HAVE_YDD:
            ws[P_EVENT] = event - EV_HAVE_YDD
    RESIDUAL_UPDATE(f64_array(table[first + R_YDD], 4), nominal[W_A:W_B].reshape((4, 4)),
                    nominal[W_B:W_WORK], ws,
                    f64_array(table[first + R_F], table[first + R_F_N]),
                    i64_array(table[first + R_S], table[first + R_S_N]))
    stamp(stamps, 3)
    o = first + R_END
    exitflag, iterations, finite, slack = step_table_kernel(
        f64_array(table[first + R_A], 16).reshape((4, 4)), f64_array(table[first + R_B], 4),
        table, o, stance, stamps, 4)
    if own and daqp_accepted(exitflag, finite):
        u = f64_array(table[o + T_STEP + S_U], 4)
        u_held = f64_array(table[first + R_U_HELD], 4)
        for k in range(4):
            u_held[k] = u[k]
    stamp(stamps, 6)
    return s, ready, exitflag, iterations, finite, slack


_clock = time.perf_counter


class SpanAcceleration:
    """The output acceleration over the last ``n`` periods, ``(dy_k - dy_{k-n}) / (n dt)``:
    the mean of the n one-period accelerations, so the residual pairs it with the mean input
    and mean nominal prediction of the same n periods (``ResidualStep(label_average=n)``).

    Why: with encoder-differenced velocities the one-period difference of dy is a second
    difference of the angle noise (std ~ sqrt(6) sigma_q / dt^2, hundreds of rad/s^2 at 1 kHz);
    over n periods the noise of the difference telescopes to its two ends and shrinks as 1/n
    while the label and its input stay describing the same interval (a low-pass would lag
    the label behind the input). A held or non-finite reading restarts it, as does
    :meth:`restart` (an impact).
    """

    def __init__(self, n: int, dt: float = C.CONTROL_PERIOD_S):
        self.n = int(n)
        self.dt = float(dt)
        self._ring = np.zeros((self.n + 1, 4))
        # [head, count, n, n dt, ydd (4)]: one array for the compiled update
        self._state = np.zeros(_SPAN_YDD + 4)
        self._state[_SPAN_N] = self.n
        self._state[_SPAN_SPAN] = self.n * self.dt
        self.ydd = self._state[_SPAN_YDD:]

    def update(self, dy: np.ndarray, fresh: bool = True) -> bool:
        """Take this step's dy; True when ``ydd`` holds a new estimate."""
        return span_kernel(dy, fresh, self._ring, self._state)

    def restart(self) -> None:
        self._state[_SPAN_COUNT] = 0.0


_SPAN_HEAD, _SPAN_COUNT, _SPAN_N, _SPAN_SPAN, _SPAN_YDD = range(5)


@_kernel
def span_kernel(dy, fresh, ring, state):
    """:meth:`SpanAcceleration.update` on its ring buffer and ``state`` (``_SPAN_*``)."""
    ok = fresh
    for i in range(dy.shape[0]):
        if not math.isfinite(dy[i]):
            ok = False
    if not ok:
        state[_SPAN_COUNT] = 0.0
        return False
    rows = int(state[_SPAN_N]) + 1
    head = (int(state[_SPAN_HEAD]) + 1) % rows
    state[_SPAN_HEAD] = head
    for i in range(dy.shape[0]):
        ring[head, i] = dy[i]
    count = min(int(state[_SPAN_COUNT]) + 1, rows)
    state[_SPAN_COUNT] = count
    if count < rows:
        return False
    oldest = (head + 1) % rows
    for i in range(dy.shape[0]):
        state[_SPAN_YDD + i] = (dy[i] - ring[oldest, i]) / state[_SPAN_SPAN]
    return True


def accel_window(config: BipedConfig) -> int:
    """The periods the measured ydd spans: ``accel_window``, or (0, auto) 1 with exact
    velocities and ``NOISY_ACCEL_WINDOW`` with encoder-differenced ones (``sensor_noise``)."""
    if config.accel_window > 0:
        return int(config.accel_window)
    return NOISY_ACCEL_WINDOW if config.sensor_noise > 0.0 else 1


# 20 ms: the differenced-encoder noise of the n-period difference is 2 sigma_q / (n dt) per
# velocity, ~10 rad/s^2 at sensor_noise=1, against output accelerations of ~5-10 rad/s^2 rms
# and a residual that changes over a step (~0.35 s); see docs/biped.md.
NOISY_ACCEL_WINDOW = 20


class OutputObserver:
    """The output velocity the CLF-QP feeds back, from the measured outputs y and the model's
    own prediction of their acceleration (``velocity_observer_hz``, on with sensor noise).

    Why: with encoder-differenced joint velocities, dy carries ~0.16 rad/s of blue noise per
    joint; the RES-CLF's velocity gain (~2 / eps = 100 1/s) turns it into tens of N m of
    torque chatter that saturates the motors on the heavier plants (measured: exact
    velocities to the QP with noisy labels walk; exact labels with noisy velocities to the QP
    fall as before). A model-free filter (low-pass, alpha-beta) lags dy by ~2 zeta / w and the
    CLF loop loses its margin. This is an extended state observer per output: state (y, dy, d),
    y'' = a u + b + d with ``a u + b`` the corrected model the QP itself used and d the rest
    (a random walk), corrected by the measured y with three poles at -w. A constant model error
    is absorbed by d instead of lagging dy (the two-state version without d made torso4x fall
    at 1.5 s: its model error is large until the residual has learned); y's noise (the angle
    quantisation, 1e-4 rad) enters dy through the low-pass loop, not divided by dt.
    The learner keeps the raw differenced dy (its labels span 20 ms, so their noise
    telescopes, and they stay independent of the model they correct).
    """

    def __init__(self, hz: float, dt: float = C.CONTROL_PERIOD_S):
        w = 2.0 * math.pi * float(hz)
        self.dt = float(dt)
        # one array for the compiled update: the gains, dt, ready, then y, dy, d, accel
        st = self._state = np.zeros(_OBS_ACCEL + 4)
        # (s + w)^3: the correction gains per period
        st[_OBS_GAIN_Y] = self.gain_y = 3.0 * w * self.dt
        st[_OBS_GAIN_DY] = self.gain_dy = 3.0 * w * w * self.dt
        st[_OBS_GAIN_D] = self.gain_d = w * w * w * self.dt
        st[_OBS_DT] = self.dt
        self.y = st[_OBS_Y:_OBS_DY]
        self.dy = st[_OBS_DY:_OBS_D]
        self.d = st[_OBS_D:_OBS_ACCEL]  # the model's acceleration error [rad/s^2]
        self.accel = st[_OBS_ACCEL:]  # the model's acceleration over the coming period [rad/s^2]

    @property
    def ready(self) -> bool:
        """Started from a reading (False until the first, and after :meth:`restart`)."""
        return bool(self._state[_OBS_READY])

    def restart(self) -> None:
        """Start again from the next reading (a touchdown redefines the outputs)."""
        self._state[_OBS_READY] = 0.0

    def update(self, y: np.ndarray, dy_measured: np.ndarray, fresh: bool) -> np.ndarray:
        """This period's dy estimate, from the reading's y (and, to start, its dy)."""
        return self.dy if observer_kernel(y, dy_measured, fresh, self._state) else dy_measured

    def update_in_place(self, y: np.ndarray, dy: np.ndarray, fresh: bool) -> None:
        """:meth:`update` written over the measured ``dy`` itself."""
        if observer_kernel(y, dy, fresh, self._state):
            dy[:] = self.dy

    def hold(self, a: np.ndarray, b: np.ndarray, u: np.ndarray) -> None:
        """The model and input the QP chose this period: the next prediction's acceleration."""
        np.dot(a, u, out=self.accel)
        self.accel += b


(_OBS_GAIN_Y, _OBS_GAIN_DY, _OBS_GAIN_D, _OBS_DT, _OBS_READY, _OBS_Y, _OBS_DY, _OBS_D,
 _OBS_ACCEL) = (0, 1, 2, 3, 4, 5, 9, 13, 17)


@_kernel
def _all_finite(x):
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@_kernel
def observer_kernel(y, dy_measured, fresh, st):
    """:meth:`OutputObserver.update` on its ``state`` (``_OBS_*``); True when the estimate is
    the observer's dy, False when it is ``dy_measured`` (not started yet)."""
    n = y.shape[0]
    if st[_OBS_READY] == 0.0:
        if fresh and _all_finite(y) and _all_finite(dy_measured):
            for i in range(n):
                st[_OBS_Y + i] = y[i]
                st[_OBS_DY + i] = dy_measured[i]
                st[_OBS_D + i] = 0.0
            st[_OBS_READY] = 1.0
            return True
        return False
    dt = st[_OBS_DT]
    half_dt2 = 0.5 * dt * dt
    for i in range(n):
        acc = st[_OBS_ACCEL + i] + st[_OBS_D + i]
        st[_OBS_Y + i] += dt * st[_OBS_DY + i] + half_dt2 * acc
        st[_OBS_DY + i] += dt * acc
    if fresh and _all_finite(y):
        for i in range(n):
            r = y[i] - st[_OBS_Y + i]
            st[_OBS_Y + i] += st[_OBS_GAIN_Y] * r
            st[_OBS_DY + i] += st[_OBS_GAIN_DY] * r
            st[_OBS_D + i] += st[_OBS_GAIN_D] * r
    return True


def velocity_observer_hz(config: BipedConfig) -> float:
    """The observer's bandwidth: ``velocity_observer_hz``, or (-1, auto) 0 (off) with exact
    readings and ``NOISY_OBSERVER_HZ`` with ``sensor_noise``."""
    if config.velocity_observer_hz >= 0.0:
        return float(config.velocity_observer_hz)
    return NOISY_OBSERVER_HZ if config.sensor_noise > 0.0 else 0.0


NOISY_OBSERVER_HZ = 40.0


def lowpass_alpha(cutoff_hz: float, dt: float = C.CONTROL_PERIOD_S) -> float:
    """First-order low-pass gain per period ``dt`` [s] for ``cutoff_hz`` (0: no filter)."""
    if cutoff_hz <= 0.0:
        return 1.0
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))


class BipedController:
    """Torques [N m] from joint readings, with the online residual when given one (see module).

    Parts: ``outputs`` (which also measure ydd), ``nominal``, ``residual`` (None: the nominal
    controller), ``windows`` (None: no window restore), ``qp``, ``speed``. ``stance`` is the
    stance leg (``constants.RIGHT`` / ``LEFT``).
    """

    def __init__(self, config: BipedConfig, gait: Gait, residual: ResidualStep | None = None,
                 windows: WindowRestore | None = None, model: PlantParameters | None = None):
        self.config = config
        sc = config.speed
        self.speed = OverspeedLimiter(gait, sc.gain, sc.max_mps, sc.max_offset_rad)
        self.outputs = VirtualConstraints(gait, self.speed.alpha, C.CONTROL_PERIOD_S,
                                          config.accel_cutoff_hz)
        # the controller's model: the nominal parameters, or (oracle) the plant's own
        self.nominal = NominalDynamics(build_controller_model(model or PlantParameters()))
        cc = config.clf
        clf = RESCLF.design(4, cc.eps, rate_scale=cc.rate_scale)
        self.qp = ClfQp(clf, config.torque_limit, cc.slack_weight, cc.solver, cc.torque_weight,
                        cc.accel_weight, cc.smooth_weight, cc.accel_target)
        self.residual = residual
        self.adaptive = None  # the l1 baseline (robots/biped/l1.py), or None
        self.windows = windows
        self.stance = C.RIGHT
        self.u = np.zeros(4)  # this step's input, stance order [N m]
        self.torque = np.zeros(4)  # the same in motor order [N m]
        self.slack = 0.0  # the QP's slack (NaN when it failed)
        self.found = True  # the QP found a solution this step
        self.qp_failures = 0
        self.hold_off = 0  # control steps still not learned from after the last impact
        n_span = accel_window(config)
        self.span = SpanAcceleration(n_span) if residual is not None and n_span > 1 else None
        hz = velocity_observer_hz(config)
        self.observer = OutputObserver(hz) if hz > 0.0 else None
        # model_terms' reading arrays: the last seen, and those whose addresses it keeps
        self._last_q = self._last_qd = None
        self._bound_q = self._bound_qd = self._bound_alpha = self._model_table = None
        self._model_first = 0
        # the whole step's table (model_table + R_* + the QP's T_*) and what it was made of
        self._whole = self._whole_learner = self._whole_qp = None
        self._whole_guard = self._whole_record = self._whole_ws = None
        self._whole_own = False
        # True: always the parts one by one (a run with profile=phases sets it)
        self.by_phase = False
        self._stamps: np.ndarray | None = None  # the profiler's stamp array (profile=true)

    def torques_into(self, motors: np.ndarray) -> None:
        """From now on write the motor torques straight into ``motors`` (4, float64; e.g. the
        plant's ``ctrl``, which then needs no copy each step): ``torque`` becomes it."""
        if motors.shape != (4,) or motors.dtype != np.float64 or not motors.flags.c_contiguous:
            raise ValueError("motors must be a contiguous float64 array of 4")
        motors[:] = self.torque
        self.torque = motors
        self._whole = None  # the whole step's table has the old array's address

    def stamp_into(self, stamps: np.ndarray | None) -> None:
        """From now on the whole-step call writes the clock at its phase boundaries into
        ``stamps`` (int64, ``len(STAMPED_PHASES) + 1``: a
        :class:`~resadapt.sim.profile.StampProfiler`'s ``stamps``, kept referenced); None:
        no more stamps. The phase-by-phase path (:meth:`update_by_phase`) writes none."""
        if stamps is not None and (stamps.dtype != np.int64 or not stamps.flags.c_contiguous
                                   or stamps.shape != (len(STAMPED_PHASES) + 1,)):
            raise ValueError(f"stamps must be a contiguous int64 array of "
                             f"{len(STAMPED_PHASES) + 1}")
        self._stamps = stamps
        self._whole = None  # the table holds the stamps' address

    # -- counters --------------------------------------------------------------------------
    @property
    def model_fallback(self) -> bool:
        """This step's corrected gain failed the gain check."""
        return self.residual is not None and self.residual.fallback

    # -- events ----------------------------------------------------------------------------
    def touchdown(self, t_s: float, hip_x_m: float) -> None:
        """The swing foot landed at time ``t_s`` [s] with the hip at ``hip_x_m`` [m]: a step."""
        self.stance = 1 - self.stance
        self.speed.touchdown(t_s, hip_x_m)  # edits outputs.alpha in place
        if self.adaptive is not None:
            self.adaptive.touchdown()
        # the motors keep their torques; in the new stance order the halves swap
        up = self.qp.u_prev
        up[:] = (up[2], up[3], up[0], up[1])
        if self.observer is not None:
            self.observer.restart()
        residual = self.residual
        if residual is not None:
            self.hold_off = self.config.impact_skip_steps
            self.outputs.restart_difference()  # no difference across the impact
            if self.span is not None:
                self.span.restart()
            residual.permute_held_input(SWAP_LEGS)
            residual.restart_filter()
            if self.windows is not None:
                self.windows.touchdown(self.stance, residual)

    # -- the control step ------------------------------------------------------------------
    def model_terms(self, q: np.ndarray, qd: np.ndarray,
                    fresh: bool) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate ``outputs`` at the reading (q, qd) and return the nominal (a_bar, b_bar)
        there: one compiled call (:func:`model_kernel`) when the nominal model is fused (see
        :class:`~resadapt.robots.biped.dynamics.NominalDynamics`), else ``outputs.update``
        then ``nominal.terms``. The same numbers either way."""
        out, nominal = self.outputs, self.nominal
        if nominal.table is None:
            out.update(q, qd, self.stance, fresh)
            return nominal.terms(q, qd, self.stance, out.jac_y, out.jy_dqd)
        if q is self._bound_q and qd is self._bound_qd and out.alpha is self._bound_alpha:
            out.s, out.ydd_ready = model_table_kernel(self.stance, fresh, self._model_table,
                                                      self._model_first, 0)
            return nominal.a, nominal.b
        if q is self._last_q and qd is self._last_qd:  # the same arrays again: keep them
            self._bind_model(q, qd)
        self._last_q, self._last_qd = q, qd
        out.s, out.ydd_ready = model_kernel(q, qd, self.stance, fresh, out.alpha, out.ws,
                                            nominal.ws, nominal.table)
        return nominal.a, nominal.b

    def _bind_model(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Keep the addresses of the reading arrays (a robot passes the same ones every
        step) and of the parts' arrays for :func:`model_table_kernel`; the arrays are kept
        referenced, and checked by identity every step."""
        out, nominal = self.outputs, self.nominal
        arrays = (q, qd, out.ws, out.alpha, out.ws, nominal.ws)  # M_COLS's slot: filled below
        if any(x.dtype != np.float64 or not x.flags.c_contiguous for x in arrays) or (
                q.shape != (C.NQ,) or qd.shape != (C.NQ,) or out.alpha.shape[0] != 4):
            return
        extra = [x.ctypes.data for x in arrays]
        extra[M_COLS] = out.alpha.shape[1]
        self._model_first = nominal.table.shape[0]
        self._model_table = np.concatenate([nominal.table, np.array(extra, dtype=np.int64)])
        self._bound_q, self._bound_qd, self._bound_alpha = q, qd, out.alpha

    def learn_and_correct(self, fresh: bool, a_bar: np.ndarray,
                          b_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Label the last period's sample with the outputs' ydd (the difference of dy across
        it), learn it, and return this step's corrected, gain-checked model.

        ``fresh`` False: this step's reading is held; its dy is not differenced, and the
        samples whose difference spans it (this one and the next) are skipped (the residual
        counts them, unless the impact hold-off leaves them out anyway).
        """
        usable = self.hold_off == 0
        if not usable:
            self.hold_off -= 1
        out = self.outputs
        residual = self.residual
        span = self.span
        if span is None:
            ydd = out.ydd if out.ydd_ready else None
        else:
            ydd = span.ydd if span.update(out.dy, fresh) else None
        a, b = residual.update(ydd, a_bar, b_bar, fresh, usable)
        windows = self.windows
        if windows is not None and not windows.full[self.stance] and residual.learned_now:
            windows.collect(self.stance, residual.covariate, residual.label)
        return a, b

    def update(self, q: np.ndarray, qd: np.ndarray, fresh: bool = True) -> np.ndarray:
        """Motor torques [N m] for the readings (q, qd) (``fresh`` False: a held reading).

        The returned array is reused by the next call. One compiled call
        (:func:`residual_step_kernel`, :func:`nominal_step_kernel`) when :meth:`step_table`
        gives a table, else (and always with ``by_phase``) :meth:`update_by_phase`: the same
        numbers either way (tested step by step). Why one call: each compiled call made from
        the loop costs its dispatch and, since the plant's step evicts the caches in between,
        2-3x its warm time, and each line of Python between the calls runs cold as well
        (docs/biped.md, "Speed of the control step").
        """
        residual = self.residual
        whole = self._whole
        if whole is not None:
            # what step_table's answer rested on, unchanged (identity checks, no calls: the
            # step's Python runs on cold caches after the plant's step)
            cd, rd, qpd, ipd, solver, solve, cls, cls_solve = self._whole_guard
            if (q is not self._bound_q or qd is not self._bound_qd
                    or "model_terms" in cd or "learn_and_correct" in cd or "update" in rd
                    or "hold" in rd or "begin_update" in rd
                    or "solve" in qpd or "build" in qpd or "solve" in ipd
                    or solver.solve is not solve or cls.solve is not cls_solve
                    or self.adaptive is not None or self.nominal.table is None or self.by_phase
                    or self.outputs.alpha is not self._bound_alpha
                    or (residual is not None and residual.learner is not self._whole_learner)):
                whole = None
        if whole is None:
            whole = None if self.by_phase else self.step_table(q, qd)
            if whole is None:
                return self.update_by_phase(q, qd, fresh)
        out = self.outputs
        if residual is None:
            t0 = _clock()
            out.s, out.ydd_ready, exitflag, iterations, finite, slack = nominal_step_kernel(
                self.stance, fresh, whole, self._model_first)
        else:
            own = self._whole_own
            # the kernel forms the update's event itself only once the step holds a sample
            # (then the last step held its input); before that, begin_update knows
            if own and self._whole_ws[P_HAVE_HELD] == 0.0:
                return self.update_by_phase(q, qd, fresh)
            usable = self.hold_off == 0
            if not usable:
                self.hold_off -= 1
            if not own:
                residual.begin_update(out.ydd, fresh, usable)
            t0 = _clock()
            out.s, out.ydd_ready, exitflag, iterations, finite, slack = residual_step_kernel(
                self.stance, fresh, usable, whole, self._model_first)
        self.qp.slack = slack
        found = self._whole_record(exitflag, iterations, finite, _clock() - t0).found
        if found:
            self.slack = slack
            self.found = True
        elif residual is None:
            self._fall_back(self.nominal.a, self.nominal.b)
        else:
            self._fall_back(residual.a, residual.b)
        if residual is not None:
            windows = self.windows
            if windows is not None and not windows.full[self.stance] and residual.learned_now:
                windows.collect(self.stance, residual.covariate, residual.label)
            if not (own and found):  # else the kernel held it
                residual.hold(self.u)
        return self.torque

    def update_by_phase(self, q: np.ndarray, qd: np.ndarray, fresh: bool = True) -> np.ndarray:
        """:meth:`update` one part after the other: :meth:`model_terms`,
        :meth:`learn_and_correct` (or the l1 baseline's model), the observer, the QP's
        ``solve_and_take``, holding the sample (the path of a profiled run, of the sensor-noise
        parts, and of any replaced part)."""
        out = self.outputs
        stance = self.stance
        a_bar, b_bar = self.model_terms(q, qd, fresh)
        residual = self.residual
        adaptive = self.adaptive
        if adaptive is not None:
            a, b = adaptive.model(out.dy, a_bar, b_bar, fresh)
        elif residual is None:
            a, b = a_bar, b_bar
        else:
            a, b = self.learn_and_correct(fresh, a_bar, b_bar)
        qp = self.qp
        observer = self.observer
        if observer is not None:  # the learner and l1 above used the measured dy
            observer.update_in_place(out.y, out.dy, fresh)
        # solve, and take a found solution into u, u_prev and the torques, in one call
        if qp.solve_and_take(out.eta, a, b, stance, self.u, self.torque).found:
            self.slack = qp.slack
            self.found = True
        else:
            self._fall_back(a, b)
        if observer is not None:
            observer.hold(a, b, self.u)
        if residual is not None:
            residual.hold(self.u)
        elif adaptive is not None:
            adaptive.hold(self.u, a_bar, b_bar)
        return self.torque

    def _fall_back(self, a: np.ndarray, b: np.ndarray) -> None:
        """The QP failed: its fallback law on (a, b) becomes u and the torques (counted)."""
        self.qp_failures += 1
        self.slack = take_input(self.qp.fallback(self.outputs.eta, a, b), self.stance, self.u,
                                self.qp.u_prev, self.torque)
        self.found = False

    def step_table(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        """The int64 table with which one compiled call makes the whole step for the reading
        arrays (q, qd) (layout: ``nominal.table``, then ``M_*``, ``R_*``, ``clf_qp.T_*``), or
        None when :meth:`update` takes the parts one by one (:meth:`update_by_phase`).

        None for: reading arrays not yet seen twice (a robot passes the same ones every step;
        their addresses are kept), the nominal model through the bindings, the l1 model, the
        output observer or the span acceleration (sensor noise), a residual step without a
        compiled update (:meth:`ResidualStep.compiled_update`: another learner, the numpy
        backend), the QP without its one-call step (:meth:`ClfQp.step_table`), or a replaced
        ``model_terms``, ``learn_and_correct``, or residual ``update``/``begin_update``/``hold``
        (a profiler's timers, a recorder, a test's spy are honoured). :meth:`update` checks
        every step that nothing of this changed; the table is rebuilt when the residual step's
        learner (a restored window) or the QP's table changed."""
        # the cheap tests first: a run profiled by phase meets its timers here every step
        if not self._parts_fuse():
            return None
        residual = self.residual
        qp_table = self.qp.step_table(self.outputs.eta, self.u, self.torque)
        if qp_table is None:
            return None
        table = self._whole
        if (table is None or q is not self._bound_q or qd is not self._bound_qd
                or self.outputs.alpha is not self._bound_alpha or qp_table is not self._whole_qp
                or (residual is not None and residual.learner is not self._whole_learner)):
            table = self._bind_step(q, qd, qp_table)
        return table

    def _parts_fuse(self) -> bool:
        """No part of the step that only :meth:`update_by_phase` makes: the nominal model's
        bindings, the l1 model, the observer, the span acceleration, a replaced
        ``model_terms``, ``learn_and_correct`` or residual ``update``/``begin_update``/``hold``."""
        d = self.__dict__
        if ("model_terms" in d or "learn_and_correct" in d or self.nominal.table is None
                or self.adaptive is not None or self.observer is not None
                or self.span is not None):
            return False
        residual = self.residual
        return residual is None or not any(
            name in residual.__dict__ for name in ("update", "begin_update", "hold"))

    def fuses(self) -> bool:
        """Whether :meth:`update` makes its steps in one compiled call (given the same
        reading arrays every step, as a robot passes): not ``by_phase``, no part only the
        phase-by-phase path makes (:meth:`step_table`), the residual step's compiled update
        (:data:`RESIDUAL_UPDATE`) and the QP's one-call step. A profiled run asks it to choose
        between the stamped whole step and the timed parts."""
        if self.by_phase or not self._parts_fuse():
            return False
        residual = self.residual
        if residual is not None:
            compiled = residual.compiled_update()
            if compiled is None or compiled[0] is not RESIDUAL_UPDATE:
                return False
        return self.qp.step_table(self.outputs.eta, self.u, self.torque) is not None

    def _bind_step(self, q: np.ndarray, qd: np.ndarray,
                   qp_table: np.ndarray) -> np.ndarray | None:
        """The table of :meth:`step_table` (kept, with what it was made of), or None."""
        self._whole = None
        if q is not self._bound_q or qd is not self._bound_qd or (
                self.outputs.alpha is not self._bound_alpha):
            if q is not self._last_q or qd is not self._last_qd:
                return None  # model_terms keeps the addresses once it sees the same arrays
            self._bind_model(q, qd)
            if self._bound_q is not q:
                return None
        residual = self.residual
        block = np.zeros(R_END - M_SIZE, dtype=np.int64)
        learner = ws = None
        own = False
        if residual is not None:
            compiled = residual.compiled_update()
            if compiled is None or compiled[0] is not RESIDUAL_UPDATE:
                return None
            _, ws, f, s = compiled
            a, b, ydd, held = residual.a, residual.b, self.outputs.ydd, residual.u_held
            if s.dtype != np.int64 or any(x.dtype != np.float64 or not x.flags.c_contiguous
                                          for x in (ws, f, a, b, ydd, held)):
                return None
            # with an input lag, hold() keeps a history: then begin_update and hold themselves
            own = residual.input_lag == 0.0
            block[:R_STAMPS - M_SIZE] = (ws.ctypes.data, ws.shape[0], f.ctypes.data, f.shape[0],
                                         s.ctypes.data, s.shape[0], a.ctypes.data, b.ctypes.data,
                                         ydd.ctypes.data, held.ctypes.data, own)
            learner = residual.learner
        if self._stamps is not None:
            block[R_STAMPS - M_SIZE] = self._stamps.ctypes.data
        self._whole_learner, self._whole_qp = learner, qp_table
        self._whole_guard = (self.__dict__, {} if residual is None else residual.__dict__,
                             *self.qp.step_guard())
        self._whole_record = self.qp.in_place.record_direct
        self._whole_ws, self._whole_own = ws, own
        self._whole = np.concatenate([self._model_table, block, qp_table])
        return self._whole


def plant_parameters(config: BipedConfig) -> PlantParameters:
    """The simulated plant's parameters for ``config`` (its scenario's scales)."""
    return PlantParameters(
        body_scale=config.mass_scale.body_scale(),
        input_scale=config.input_scale,
        friction=config.friction,
        torque_limit=config.torque_limit,
    )


def oracle_model(config: BipedConfig) -> PlantParameters:
    """The model the oracle controls with: the plant's masses, inertias and motor gear (the
    contact-free controller model has no friction; the torque limit is the QP's box)."""
    plant = plant_parameters(config)
    return PlantParameters(body_scale=plant.body_scale, input_scale=plant.input_scale)


def build(config: BipedConfig, name: str, gait: Gait | None = None) -> BipedController:
    """The ``name`` controller for ``config`` (one of :data:`BIPED_CONTROLLERS`); an unknown
    name raises UnknownChoiceError naming the valid ones.

    ``nominal``: the CLF-QP on the nominal model; ``residual``: with the online residual;
    ``oracle``: the CLF-QP on the plant's own model (what a perfectly learned model would
    give: the upper bound of the comparison); ``l1``: L1 adaptive control on the CLF-QP's
    model (:mod:`~resadapt.robots.biped.l1`); ``rl``: the nominal
    CLF-QP plus a trained policy's torque (:mod:`~resadapt.robots.biped.policy`,
    ``rl.policy``).
    """
    check_controller("biped", name, BIPED_CONTROLLERS)
    gait = gait if gait is not None else load_gait(config.gait)
    if name == "nominal":
        return BipedController(config, gait)
    if name == "oracle":
        return BipedController(config, gait, model=oracle_model(config))
    if name == "l1":
        from resadapt.robots.biped.l1 import L1OutputAdaptation

        controller = BipedController(config, gait)
        controller.adaptive = L1OutputAdaptation(config.l1, C.CONTROL_PERIOD_S)
        return controller
    if name == "rl":
        from resadapt.robots.biped.policy import PolicyController, load_policy

        return PolicyController(config, gait, load_policy(config.rl.policy))
    lc = config.learner
    ratio = config.min_gain_ratio
    residual = ResidualStep(
        make_learner(lc, 4, 4), n_inputs=4, n_outputs=4,
        gain_check=None if ratio == -math.inf else HurwitzGainCheck(ratio),
        filter_alpha=lowpass_alpha(config.sample_cutoff_hz),
        input_lag=config.delay.input_lag(C.CONTROL_PERIOD_S),
        label_average=accel_window(config), **trust_options(lc),
    )
    windows = None
    if config.impact_window == "restore" and lc.method == "window":
        windows = WindowRestore(lambda: make_learner(lc, 4, 4), lc.window)
    return BipedController(config, gait, residual, windows)
