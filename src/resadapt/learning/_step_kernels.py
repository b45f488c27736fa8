"""Compiled hot path of :class:`resadapt.learning.step.ResidualStep` (numba).

A kernel call from Python costs about 0.3 us of dispatch plus ~0.05 us per array argument, and
more per Python scalar, so each control-step call is one kernel and the step's small settings
travel in one float array ``p`` (layout ``P_*`` below). Each function has a pure-numpy twin in
:mod:`resadapt.learning.step` (``_np_*``), the reference the tests hold these to.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

from resadapt.learning._kernels import window_step

# layout of the settings array p
P_ROWS = 0  # learned rows r (the first r of the model's d)
P_ALPHA = 1  # sample low-pass gain per sample (1: none)
P_HAVE_FILTER = 2  # 1 once the low-pass holds a sample (0: the next sample restarts it)
P_RATIO = 3  # symmetric gain check's min ratio (-inf: off)
P_CHECK = 4  # 1: symmetric gain check fused into correct_model; 0: none here
P_SIZE = 5

_OPTS = {"cache": True, "error_model": "numpy"}


@numba.njit(**_OPTS)
def label_sample(ydd, a_held, b_held, u_held, scale, p, out_u, out_label):
    """Covariate and label of the held sample; False (outputs untouched) if non-finite.

    ``out_u = u_held * scale`` (the learner's units), ``out_label[i] = ydd[i] - (a_held u_held
    + b_held)[i]`` for the first r rows (what the nominal model got wrong). With alpha < 1 both
    pass through the same first-order low-pass (``out_*`` hold the filter state).
    """
    rows = int(p[P_ROWS])
    alpha = p[P_ALPHA]
    m = u_held.shape[0]
    label = np.empty(rows)
    u = np.empty(m)
    for i in range(rows):
        dot = 0.0
        for j in range(m):
            dot += a_held[i, j] * u_held[j]
        acc = (ydd[i] - dot) - b_held[i]
        if not math.isfinite(acc):
            return False
        label[i] = acc
    for j in range(m):
        u[j] = u_held[j] * scale[j]
        if not math.isfinite(u[j]):
            return False
    if alpha < 1.0 and p[P_HAVE_FILTER] != 0.0:
        for i in range(rows):
            out_label[i] += alpha * (label[i] - out_label[i])
        for j in range(m):
            out_u[j] += alpha * (u[j] - out_u[j])
    else:
        for i in range(rows):
            out_label[i] = label[i]
        for j in range(m):
            out_u[j] = u[j]
    p[P_HAVE_FILTER] = 1.0
    return True


@functools.cache
def window_learn_kernel(m: int, r: int):
    """``learn(ydd, a_held, b_held, u_held, scale, p, out_u, out_label, f, s) -> int``: the
    label of :func:`label_sample` and the sliding-window step on the learner's flat state
    (f, s) in one call: 1 learned, 0 refused (non-finite), -1 wrong sizes. Sizes m, r are
    compile-time constants, as in the learner's own kernel."""
    m, r = int(m), int(r)

    def learn(ydd, a_held, b_held, u_held, scale, p, out_u, out_label, f, s):
        if not label_sample(ydd, a_held, b_held, u_held, scale, p, out_u, out_label):
            return 0
        return window_step(out_u, out_label, f, s, m, r)

    return numba.njit(**_OPTS)(learn)


@numba.njit(**_OPTS)
def correct_model(a_bar, b_bar, weight, bias, scale, p, u_held, out_a, out_b, keep_a, keep_b):
    """Corrected model of this step; returns True when the fused gain check failed.

    ``out_a = a_bar + weight * scale``, ``out_b = b_bar + bias`` on the first r rows (the
    nominal terms elsewhere); ``keep_* = a_bar, b_bar`` (the sample being formed). With the
    symmetric gain check on (``p[P_CHECK]``) and failed, the fallback is applied here too.
    """
    d, m = a_bar.shape
    rows = int(p[P_ROWS])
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
    if p[P_CHECK] != 0.0 and not symmetric_gain_passes(keep_a, out_a, p[P_RATIO]):
        fall_back(out_a, keep_a, u_held, rows, out_b)
        return True
    return False


@numba.njit(**_OPTS)
def fall_back(a, a_bar, u_held, rows, out_b):
    """The gain check failed: ``out_b += (a - a_bar) u_held`` (the corrected model's value at
    the last input), then ``a = a_bar``."""
    d, m = a.shape
    for i in range(rows):
        acc = 0.0
        for j in range(m):
            acc += (a[i, j] - a_bar[i, j]) * u_held[j]
        out_b[i] += acc
    for i in range(d):
        for j in range(m):
            a[i, j] = a_bar[i, j]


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
