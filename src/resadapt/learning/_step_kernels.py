"""Compiled hot path of :class:`resadapt.learning.step.ResidualStep` (numba).

A kernel call from Python costs about 0.3 us of dispatch plus ~0.05 us per array argument (more
per Python scalar), so the step keeps all of its small arrays in one float vector ``ws`` (layout
:func:`resadapt.learning._step_layout.workspace_layout`) and a control step is one call:
:func:`update_kernel` labels the held sample, advances a compiled sliding window on its flat
state, forms the corrected model and applies the gain check. The separate kernels below serve
the other learners and custom gain checks. Each has a pure-numpy twin in ``step.py``.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

from resadapt.learning import _step_layout as L
from resadapt.learning._kernels import window_step
from resadapt.learning._layout import O_B, O_W

_OPTS = {"cache": True, "error_model": "numpy"}


# ------------------------------------------------------------------------------ the pieces

@numba.njit(**_OPTS)
def label_sample(ydd, a_held, b_held, u_held, scale, p, out_u, out_label):
    """Covariate and label of the held sample; False (outputs untouched) if non-finite.

    ``out_u = u_held * scale`` (the learner's units), ``out_label[i] = ydd[i] - (a_held u_held
    + b_held)[i]`` for the first r rows (what the nominal model got wrong). With alpha < 1 both
    pass through the same first-order low-pass (``out_*`` hold the filter state).
    """
    rows = int(p[L.P_ROWS])
    alpha = p[L.P_ALPHA]
    m = u_held.shape[0]
    label = np.empty(rows)
    u = np.empty(m)
    # np.dot rounds as numpy's a @ u does (BLAS), so results do not depend on the backend
    pred = np.dot(np.ascontiguousarray(a_held[:rows]), np.ascontiguousarray(u_held))
    for i in range(rows):
        acc = (ydd[i] - pred[i]) - b_held[i]
        if not math.isfinite(acc):
            return False
        label[i] = acc
    for j in range(m):
        u[j] = u_held[j] * scale[j]
        if not math.isfinite(u[j]):
            return False
    if alpha < 1.0 and p[L.P_HAVE_FILTER] != 0.0:
        for i in range(rows):
            out_label[i] += alpha * (label[i] - out_label[i])
        for j in range(m):
            out_u[j] += alpha * (u[j] - out_u[j])
    else:
        for i in range(rows):
            out_label[i] = label[i]
        for j in range(m):
            out_u[j] = u[j]
    p[L.P_HAVE_FILTER] = 1.0
    return True


@numba.njit(**_OPTS)
def correct_model(a_bar, b_bar, weight, bias, scale, p, u_held, out_a, out_b, keep_a, keep_b):
    """Corrected model of this step; returns True when a built-in gain check failed.

    ``out_a = a_bar + weight * scale``, ``out_b = b_bar + bias`` on the first r rows (the
    nominal terms elsewhere); ``keep_* = a_bar, b_bar`` (the sample being formed). A failed
    built-in check (``p[L.P_CHECK]``) applies the fallback here too.
    """
    d, m = a_bar.shape
    rows = int(p[L.P_ROWS])
    for i in range(d):
        keep_b[i] = b_bar[i]
        out_b[i] = b_bar[i]
        for j in range(m):
            keep_a[i, j] = a_bar[i, j]
            out_a[i, j] = a_bar[i, j]
    for i in range(rows):
        out_b[i] += bias[i]
        for j in range(m):
            out_a[i, j] += weight[i, j] * scale[j]
    if not gain_passes(int(p[L.P_CHECK]), keep_a, out_a, p[L.P_RATIO]):
        fall_back(out_a, keep_a, u_held, rows, out_b)
        return True
    return False


@numba.njit(**_OPTS)
def fall_back(a, a_bar, u_held, rows, out_b):
    """The gain check failed: ``out_b += (a - a_bar) u_held`` (the corrected model's value at
    the last input), then ``a = a_bar``."""
    d, m = a.shape
    diff = np.empty((rows, m))
    for i in range(rows):
        for j in range(m):
            diff[i, j] = a[i, j] - a_bar[i, j]
    offset = np.dot(diff, np.ascontiguousarray(u_held))  # rounds as numpy's (a - a_bar) @ u
    for i in range(rows):
        out_b[i] += offset[i]
    for i in range(d):
        for j in range(m):
            a[i, j] = a_bar[i, j]


# ------------------------------------------------------------------------------ gain checks

@numba.njit(**_OPTS)
def gain_passes(kind, a_bar, a, ratio):
    """The built-in gain check ``kind`` (``CHECK_*``) on the nominal and corrected gains."""
    if kind == L.CHECK_SYMMETRIC:
        return symmetric_gain_passes(a_bar, a, ratio)
    if kind == L.CHECK_HURWITZ:
        return hurwitz_gain_passes(a_bar, a, ratio)
    return True


@numba.njit(**_OPTS)
def symmetric_gain_passes(a_bar, a, ratio):
    """Is ``x' a x > ratio x' a_bar x`` for every x != 0?  (Cholesky of sym(a - ratio a_bar).)

    For a symmetric positive definite ``a_bar`` this equals "the symmetric part of
    ``a_bar^(-1/2) a a_bar^(-1/2)`` exceeds ``ratio`` I" (a congruence), so the test is free of
    the rows' units. ``ratio = -inf``: True. Non-finite entries: False.
    """
    if ratio == -np.inf:
        return True
    n = a.shape[0]
    work = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            v = 0.5 * ((a[i, j] - ratio * a_bar[i, j]) + (a[j, i] - ratio * a_bar[j, i]))
            if not math.isfinite(v):
                return False
            work[i, j] = v
    for j in range(n):
        dj = work[j, j]
        for k in range(j):
            dj -= work[j, k] * work[j, k]
        if not dj > 0.0:
            return False
        dj = math.sqrt(dj)
        work[j, j] = dj
        for i in range(j + 1, n):
            v = work[i, j]
            for k in range(j):
                v -= work[i, k] * work[j, k]
            work[i, j] = v / dj
    return True


@numba.njit(**_OPTS)
def hurwitz_gain_passes(a_bar, a, ratio):
    """Has every eigenvalue of G = a_bar^-1 a a real part > ``ratio``?  (square, any size)

    M = G - ratio I by Gaussian elimination with partial pivoting on [a_bar | a]. For n = 4
    without an eigenvalue solver: the roots -(mu - ratio) of det(s I + M) = s^4 + c1 s^3 +
    c2 s^2 + c3 s + c4 must have negative real parts; the c_k come from the traces of M^1..4
    by Newton's identities and the quartic is tested by Routh-Hurwitz (all c_k > 0,
    c1 c2 > c3, c1 c2 c3 > c3^2 + c1^2 c4): ~1 us against ~7 us through the complex
    eigenvalue solver, which other sizes use. ``ratio = -inf``: True. Non-finite entries or a
    singular ``a_bar``: False.
    """
    if ratio == -np.inf:
        return True
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            if not (math.isfinite(a_bar[i, j]) and math.isfinite(a[i, j])):
                return False
    lu = a_bar.copy()
    m = a.copy()
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(lu[i, k]) > abs(lu[p, k]):
                p = i
        if lu[p, k] == 0.0:
            return False  # singular nominal gain: nothing to compare with
        if p != k:
            for j in range(n):
                lu[k, j], lu[p, j] = lu[p, j], lu[k, j]
                m[k, j], m[p, j] = m[p, j], m[k, j]
        for i in range(k + 1, n):
            f = lu[i, k] / lu[k, k]
            for j in range(k, n):
                lu[i, j] -= f * lu[k, j]
            for j in range(n):
                m[i, j] -= f * m[k, j]
    for k in range(n - 1, -1, -1):
        for j in range(n):
            acc = m[k, j]
            for i in range(k + 1, n):
                acc -= lu[k, i] * m[i, j]
            m[k, j] = acc / lu[k, k]
    for i in range(n):
        m[i, i] -= ratio
    if n != 4:
        eig = np.linalg.eigvals(m.astype(np.complex128))
        for i in range(n):
            if not eig[i].real > 0.0:
                return False
        return True
    m2 = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += m[i, k] * m[k, j]
            m2[i, j] = acc
    p1 = p2 = p3 = p4 = 0.0
    for i in range(4):
        p1 += m[i, i]
        for j in range(4):
            p2 += m[i, j] * m[j, i]  # trace(M^2)
            p3 += m2[i, j] * m[j, i]  # trace(M^3)
            p4 += m2[i, j] * m2[j, i]  # trace(M^4)
    c1 = p1
    c2 = (c1 * p1 - p2) / 2.0
    c3 = (c2 * p1 - c1 * p2 + p3) / 3.0
    c4 = (c3 * p1 - c2 * p2 + c1 * p3 - p4) / 4.0
    return bool(c1 > 0.0 and c2 > 0.0 and c3 > 0.0 and c4 > 0.0 and c1 * c2 > c3
                and c1 * c2 * c3 > c3 * c3 + c1 * c1 * c4)


# ---------------------------------------------------------------------- one call per step

@functools.cache
def update_kernel(m: int, d: int, r: int):
    """``update(ydd, a_bar, b_bar, ws, f, s) -> int``: one control step of a ResidualStep whose
    learner is a compiled ``SlidingWindowRidge`` (flat state f, s), as ``learn`` then
    ``correct`` do it in Python.

    From the event code ``ws[L.P_EVENT]`` (fresh reading, usable sample, ydd given): label the
    held sample with ``ydd`` and learn it, or count it skipped (its difference spans a held
    reading), or drop it; then the corrected model of (a_bar, b_bar) into the workspace, the
    built-in gain check and its fallback, a_bar and b_bar kept as the forming sample. Counters
    and this step's outcome go to the workspace head. Returns 0, or -1 for wrong sizes (then
    nothing changed). The sizes are compile-time constants, as in the learner's own kernel.
    """
    m, d, r = int(m), int(d), int(r)
    lay = L.workspace_layout(m, d, r)
    o_scale, o_u, o_a, o_b = lay["scale"], lay["u_held"], lay["a"], lay["b"]
    o_cov, o_label = lay["covariate"], lay["label"]
    o_slot_a, o_slot_b = lay["slot_a"], lay["slot_b"]  # (slot 0, slot 1) offsets
    dm = d * m

    def update(ydd, a_bar, b_bar, ws, f, s):
        if (ydd.shape[0] < r or a_bar.shape[0] != d or a_bar.shape[1] != m
                or b_bar.shape[0] != d):
            return -1
        event = int(ws[L.P_EVENT])
        if (event & L.EV_HELD) != 0:  # hold() since the last step: the formed sample is held
            ws[L.P_PARITY] = 1.0 - ws[L.P_PARITY]
            ws[L.P_HAVE_HELD] = 1.0
        fresh = (event & L.EV_FRESH) != 0
        spans_held = not (fresh and ws[L.P_PREV_FRESH] != 0.0)
        ws[L.P_PREV_FRESH] = 1.0 if fresh else 0.0
        ws[L.P_LEARNED_NOW] = 0.0
        held = int(ws[L.P_PARITY])
        oha, ohb = o_slot_a[held], o_slot_b[held]
        ofa, ofb = o_slot_a[1 - held], o_slot_b[1 - held]
        p = ws[:L.P_SIZE]
        u_held = ws[o_u:o_u + m]
        if ws[L.P_HAVE_HELD] != 0.0 and (event & L.EV_USABLE) != 0:
            if spans_held:
                ws[L.P_SKIPPED] += 1.0
            elif (event & L.EV_HAVE_YDD) != 0:
                cov = ws[o_cov:o_cov + m]
                label = ws[o_label:o_label + r]
                ok = 0
                if label_sample(ydd, ws[oha:oha + dm].reshape((d, m)), ws[ohb:ohb + d], u_held,
                                ws[o_scale:o_scale + m], p, cov, label):
                    ok = window_step(cov, label, f, s, m, r)
                if ok > 0:
                    ws[L.P_LEARNED] += 1.0
                    ws[L.P_LEARNED_NOW] = 1.0
                else:
                    ws[L.P_REFUSED] += 1.0
        # corrected model (the learner's weight and bias read in its flat state); the forming
        # sample keeps a_bar, b_bar
        ow, ob = s[O_W], s[O_B]
        fell_back = correct_model(a_bar, b_bar, f[ow:ow + r * m].reshape((r, m)), f[ob:ob + r],
                                  ws[o_scale:o_scale + m], p, u_held,
                                  ws[o_a:o_a + dm].reshape((d, m)), ws[o_b:o_b + d],
                                  ws[ofa:ofa + dm].reshape((d, m)), ws[ofb:ofb + d])
        ws[L.P_FALLBACK_NOW] = 1.0 if fell_back else 0.0
        if fell_back:
            ws[L.P_FALLBACKS] += 1.0
        return 0

    return numba.njit(**_OPTS)(update)
