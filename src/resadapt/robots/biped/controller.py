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

import numba
import numpy as np

from resadapt.control.clf import RESCLF
from resadapt.learning import make_learner
from resadapt.learning.step import HurwitzGainCheck, ResidualStep, trust_options
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.clf_qp import ClfQp, take_input
from resadapt.robots.biped.dynamics import W_SIZE, NominalDynamics, nominal_kernel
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
from resadapt.sim.mujoco_c import f64_array

BIPED_CONTROLLERS = ("nominal", "residual", "oracle", "l1", "rl")

# the last input in the new stance order after a touchdown: the motors keep their torques
SWAP_LEGS = (2, 3, 0, 1)


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def model_table_kernel(stance, fresh, table, first):
    """:func:`model_kernel` on arrays read through their addresses in ``table`` (from
    ``first`` on, ``M_*``; the nominal model's MuJoCo table before it): one argument array
    instead of six."""
    nq = C.NQ
    q = f64_array(table[first + M_Q], nq)
    qd = f64_array(table[first + M_QD], nq)
    cols = table[first + M_COLS]
    alpha = f64_array(table[first + M_ALPHA], 4 * cols).reshape((4, cols))
    return model_kernel(q, qd, stance, fresh, alpha, f64_array(table[first + M_OUTPUTS], V_SIZE),
                        f64_array(table[first + M_NOMINAL], W_SIZE), table)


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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _all_finite(x):
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@numba.njit(cache=True)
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

    def torques_into(self, motors: np.ndarray) -> None:
        """From now on write the motor torques straight into ``motors`` (4, float64; e.g. the
        plant's ``ctrl``, which then needs no copy each step): ``torque`` becomes it."""
        if motors.shape != (4,) or motors.dtype != np.float64 or not motors.flags.c_contiguous:
            raise ValueError("motors must be a contiguous float64 array of 4")
        motors[:] = self.torque
        self.torque = motors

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
                                                      self._model_first)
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

        The returned array is reused by the next call.
        """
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
            self.qp_failures += 1
            self.slack = take_input(qp.fallback(out.eta, a, b), stance, self.u, qp.u_prev,
                                    self.torque)
            self.found = False
        if observer is not None:
            observer.hold(a, b, self.u)
        if residual is not None:
            residual.hold(self.u)
        elif adaptive is not None:
            adaptive.hold(self.u, a_bar, b_bar)
        return self.torque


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
