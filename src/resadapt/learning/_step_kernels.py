"""Compiled hot path of :class:`resadapt.learning.step.ResidualStep` (numba).

Each function has a pure-numpy twin in :mod:`resadapt.learning.step` (``_np_*``), used by the
``numpy`` backend and by the tests as the reference.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def label_sample(ydd, a_held, b_held, u_held, scale, rows, alpha, have_filter, out_u,
                 out_label):
    """Covariate and label of the held sample; False (outputs untouched) if non-finite.

    ``out_u = u_held * scale`` (the learner's units), ``out_label[i] = ydd[i] - (a_held u_held
    + b_held)[i]`` for the first ``rows`` rows (what the nominal model got wrong). With
    ``alpha < 1`` both pass through the same first-order low-pass (``out_*`` hold the filter
    state; ``have_filter`` False restarts it at this sample).
    """
    m = u_held.shape[0]
    label = np.empty(rows)
    u = np.empty(m)
    for i in range(rows):
        dot = 0.0
        for j in range(m):
            dot += a_held[i, j] * u_held[j]
        acc = (ydd[i] - dot) - b_held[i]  # the order of ydd - a u - b in numpy
        if not math.isfinite(acc):
            return False
        label[i] = acc
    for j in range(m):
        u[j] = u_held[j] * scale[j]
        if not math.isfinite(u[j]):
            return False
    if alpha < 1.0 and have_filter:
        for i in range(rows):
            out_label[i] += alpha * (label[i] - out_label[i])
        for j in range(m):
            out_u[j] += alpha * (u[j] - out_u[j])
    else:
        for i in range(rows):
            out_label[i] = label[i]
        for j in range(m):
            out_u[j] = u[j]
    return True


@numba.njit(cache=True)
def correct_model(a_bar, b_bar, weight, bias, scale, rows, out_a, out_b, keep_a, keep_b):
    """``out_a = a_bar + weight * scale``, ``out_b = b_bar + bias`` on the first ``rows`` rows
    (the nominal terms elsewhere); ``keep_* = a_bar, b_bar`` (the sample being formed)."""
    d, m = a_bar.shape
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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
