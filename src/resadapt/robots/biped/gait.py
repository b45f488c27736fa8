"""RABBIT's gait: Bezier virtual constraints of a phase variable, in stance-relative outputs.

Outputs are ordered relative to the stance leg, FROST style::

    y = [q_hip_stance, q_knee_stance, q_hip_swing, q_knee_swing] - h_d(s)

with the phase ``theta = torso_pitch + q_hip_stance + 0.5 q_knee_stance`` [rad] (in our joint
convention, FROST's theta minus pi) and ``s = (theta - theta_start) / (theta_end - theta_start)``.
The polynomial is extended a little past both ends (s in [S_MIN, S_MAX]) and held constant
beyond, so a post-impact s slightly below 0 meets no jump in the desired velocity.
Because ds/dq is constant, with ``c`` the phase row and ``H`` the output selector::

    y   = H q - h_d(s)
    dy  = J_y qd,          J_y = H - h_d'(s) c' / (theta_end - theta_start)
    ydd = J_y qdd - h_d''(s) sdot^2

At impact the stance label swaps (right <-> left) and the same coefficients apply to the new
stance leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from resadapt._compiled import keyed_njit
from resadapt.control.bezier import bezier_eval
from resadapt.robots.biped import constants as C

# the files this module's kernels compile in (their disk cache key: resadapt._compiled)
SOURCES = ("robots/biped/gait.py", "robots/biped/constants.py", "control/bezier.py")
_kernel = keyed_njit(*SOURCES)

S_MIN, S_MAX = -0.1, 1.1


@dataclass(frozen=True)
class Gait:
    """A periodic one-step gait in our joint convention (hips: FROST minus pi)."""

    alpha: np.ndarray  # 4 x (M+1) Bezier coefficients [rad], rows as the outputs
    theta_start: float  # phase variable at s = 0 [rad]
    theta_end: float  # phase variable at s = 1 [rad]
    q0: np.ndarray  # post-impact configuration, right stance (7)
    qd0: np.ndarray  # post-impact velocity (7)
    step_time_s: float
    speed_mps: float
    name: str = ""

    @classmethod
    def from_json(cls, data: dict, name: str = "") -> Gait:
        alpha = np.array(data["alpha"], dtype=float)
        alpha[0] -= math.pi  # stance hip
        alpha[2] -= math.pi  # swing hip
        p_end, p_start = data["p"]
        return cls(
            alpha=np.ascontiguousarray(alpha),
            theta_start=float(p_start) - math.pi,
            theta_end=float(p_end) - math.pi,
            q0=C.from_frost(data["x0"]),
            qd0=np.array(data["dx0"], dtype=float),
            step_time_s=float(data["step_time_s"]),
            speed_mps=float(data["average_speed_mps"]),
            name=name,
        )

    def to_json(self) -> dict:
        """FROST-convention dict loadable by :meth:`from_json`."""
        alpha = self.alpha.copy()
        alpha[0] += math.pi
        alpha[2] += math.pi
        q0 = self.q0.copy()
        q0[3] += math.pi
        q0[5] += math.pi
        return {
            "alpha": alpha.round(6).tolist(),
            "p": [self.theta_end + math.pi, self.theta_start + math.pi],
            "x0": q0.round(6).tolist(),
            "dx0": np.asarray(self.qd0).round(6).tolist(),
            "step_time_s": self.step_time_s,
            "average_speed_mps": self.speed_mps,
        }


GAIT_FILES = {"reference": C.REFERENCE_GAIT_FILE}


def load_gait(name: str = "reference") -> Gait:
    """A shipped gait: ``reference`` is the FROST gait of ``data/``, verified on this model."""
    from resadapt.errors import UnknownChoiceError

    files = GAIT_FILES
    if name not in files:
        raise UnknownChoiceError("biped gait", name, files)
    return Gait.from_json(C.load_json(files[name]), name)


@_kernel
def output_kernel(q, qd, stance, alpha, theta_start, theta_end, y, dy, jac_y, jdot_qd, work):
    """Fill y, dy (4), J_y (4x7), Jdot_y qd (4); return (s, sdot). ``work``: 3 x 4 scratch."""
    if stance == 0:
        hs, ks, hw, kw = 3, 4, 5, 6
    else:
        hs, ks, hw, kw = 5, 6, 3, 4
    span = theta_end - theta_start
    theta = q[2] + q[hs] + 0.5 * q[ks]
    theta_dot = qd[2] + qd[hs] + 0.5 * qd[ks]
    s = (theta - theta_start) / span
    sdot = theta_dot / span
    hd = work[0]
    hd1 = work[1]
    hd2 = work[2]
    bezier_eval(alpha, s, hd, hd1, hd2, S_MIN, S_MAX)
    idx = (hs, ks, hw, kw)
    for i in range(4):
        for j in range(7):
            jac_y[i, j] = 0.0
        jac_y[i, idx[i]] = 1.0
        g = hd1[i] / span
        jac_y[i, 2] -= g
        jac_y[i, hs] -= g
        jac_y[i, ks] -= 0.5 * g
        y[i] = q[idx[i]] - hd[i]
        dy[i] = qd[idx[i]] - hd1[i] * sdot
        jdot_qd[i] = -hd2[i] * sdot * sdot
    return s, sdot


# layout of the finite-difference state (VirtualConstraints.accel_state)
_A_LAST, _A_EST, _A_HAVE_LAST, _A_HAVE_EST, _A_GAP, _A_SIZE = 0, 4, 8, 9, 10, 11


@_kernel
def difference_kernel(v, fresh, dt, tau, state):
    """One step of :class:`resadapt.learning.FiniteDifferenceAccel` on a flat ``state``.

    ``v`` (4) is this step's velocity; a held (``fresh`` False) or non-finite one is skipped
    and the next valid one is differenced over the longer interval. The estimate
    ``(v - v_last) / h``, through the first-order low-pass of time constant ``tau`` [s]
    (``tau < 0``: none), lands in ``state[4:8]``; returns True when a new estimate exists.
    """
    ok = fresh
    if ok:
        for i in range(4):
            if not math.isfinite(v[i]):
                ok = False
    if not ok:
        state[_A_GAP] += 1.0
        return False
    if state[_A_HAVE_LAST] == 0.0:
        for i in range(4):
            state[_A_LAST + i] = v[i]
        state[_A_HAVE_LAST] = 1.0
        state[_A_GAP] = 0.0
        return False
    h = dt * (state[_A_GAP] + 1.0)
    smooth = tau >= 0.0 and state[_A_HAVE_EST] != 0.0
    for i in range(4):
        raw = (v[i] - state[_A_LAST + i]) / h
        state[_A_LAST + i] = v[i]
        if smooth:
            est = state[_A_EST + i]
            state[_A_EST + i] = est + (h / (h + tau)) * (raw - est)
        else:
            state[_A_EST + i] = raw
    state[_A_HAVE_EST] = 1.0
    state[_A_GAP] = 0.0
    return True


@_kernel
def outputs_kernel(q, qd, stance, fresh, alpha, params, eta, jac_y, jdot_qd, accel_state,
                   work):
    """:func:`output_kernel` into ``eta = [y; dy]``, then :func:`difference_kernel` on dy.

    ``params`` = (theta_start, theta_end, dt, tau); ``work``: output_kernel's 3 x 4 scratch
    (passed in: an allocation per step costs more than the arithmetic). Returns (s, True if a
    new ydd estimate).
    """
    s, _ = output_kernel(q, qd, stance, alpha, params[0], params[1], eta[:4], eta[4:], jac_y,
                         jdot_qd, work)
    ready = difference_kernel(eta[4:], fresh, params[2], params[3], accel_state)
    return s, ready


# layout of VirtualConstraints.ws (one float array, so a compiled call takes it as one argument)
V_PARAMS, V_ETA, V_JAC_Y, V_JY_DQD, V_ACCEL, V_WORK = 0, 4, 12, 40, 44, 44 + _A_SIZE
V_SIZE = V_WORK + 12


@_kernel
def outputs_ws_kernel(q, qd, stance, fresh, alpha, ws):
    """:func:`outputs_kernel` on the arrays of one workspace ``ws`` (layout ``V_*``)."""
    return outputs_kernel(q, qd, stance, fresh, alpha, ws[V_PARAMS:V_ETA], ws[V_ETA:V_JAC_Y],
                          ws[V_JAC_Y:V_JY_DQD].reshape((4, q.shape[0])), ws[V_JY_DQD:V_ACCEL],
                          ws[V_ACCEL:V_WORK], ws[V_WORK:V_SIZE].reshape((3, 4)))


class VirtualConstraints:
    """The controller's outputs part: y, dy, J_y, Jdot_y qd, the phase s, and the measured
    output acceleration ydd, at a measured state.

    ``alpha`` is the Bezier coefficient array in force (4 x (M+1)); the overspeed limiter
    edits it in place at touchdowns, so it is held by reference. ``y`` and ``dy`` [rad, rad/s]
    are views of ``eta = [y; dy]``, the CLF's state, so no copy joins them each step.

    ``ydd`` [rad/s^2] is the finite difference of dy over the last period, through a
    first-order low-pass with cut-off ``accel_cutoff_hz`` (0: none), exactly as
    :class:`resadapt.learning.FiniteDifferenceAccel` computes it, fused into the outputs'
    compiled call; ``ydd_ready`` says whether this step gave one (not on a held reading, nor
    on the first reading after :meth:`restart_difference`).
    """

    def __init__(self, gait: Gait, alpha: np.ndarray | None = None,
                 dt: float = C.CONTROL_PERIOD_S, accel_cutoff_hz: float = 0.0):
        self.gait = gait
        self.alpha = gait.alpha if alpha is None else alpha
        # every array below is a view of ``ws`` (layout ``V_*``)
        ws = self.ws = np.zeros(V_SIZE)
        self.eta = ws[V_ETA:V_JAC_Y]
        self.y = self.eta[:4]
        self.dy = self.eta[4:]
        self.jac_y = ws[V_JAC_Y:V_JY_DQD].reshape(4, C.NQ)
        self.jy_dqd = ws[V_JY_DQD:V_ACCEL]
        self.s = 0.0  # phase of the last update (0 before the first)
        tau = 1.0 / (2.0 * math.pi * accel_cutoff_hz) if accel_cutoff_hz > 0.0 else -1.0
        self._params = ws[V_PARAMS:V_ETA]
        self._params[:] = (gait.theta_start, gait.theta_end, dt, tau)
        self.accel_state = ws[V_ACCEL:V_WORK]
        self.ydd = self.accel_state[_A_EST:_A_EST + 4]
        self.ydd_ready = False

    def update(self, q: np.ndarray, qd: np.ndarray, stance: int, fresh: bool = True) -> None:
        """Evaluate the outputs at (q, qd) with ``stance`` the stance leg; ``fresh`` False: a
        held reading, not differenced."""
        self.s, self.ydd_ready = outputs_ws_kernel(q, qd, stance, fresh, self.alpha, self.ws)

    def restart_difference(self) -> None:
        """Difference no velocity from before now (e.g. across an impact)."""
        self.accel_state[:] = 0.0
        self.ydd_ready = False
