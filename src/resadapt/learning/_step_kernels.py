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

import numpy as np
from numba.core import types
from numba.core.errors import TypingError
from numba.extending import overload

from resadapt._compiled import keyed_njit
from resadapt.learning import _kernels
from resadapt.learning import _step_layout as L
from resadapt.learning._kernels import _solve, window_step
from resadapt.learning._layout import (
    F_PIVOT_RTOL,
    F_RIDGE,
    F_RIDGE_BIAS,
    O_B,
    O_C,
    O_MU,
    O_NU,
    O_W,
    O_X,
    S_MIN,
    S_N,
)
from resadapt.sim.mujoco_c import f64_array

# the files these kernels compile in (their disk cache key: resadapt._compiled): the window's
# kernels and their layout, the step's layout, MuJoCo's array views
SOURCES = (*_kernels.SOURCES, "learning/_step_kernels.py", "learning/_step_layout.py",
           "sim/mujoco_c.py")
_OPTS = {"error_model": "numpy"}
_kernel = keyed_njit(*SOURCES, **_OPTS)

# sigma / E|e| for Gaussian e: the innovation scale is tracked as a mean absolute value
SIGMA_PER_MEAN_ABS = math.sqrt(math.pi / 2.0)
# an innovation scale below this (a row the nominal model gets exactly right) counts as this
MIN_SCALE = 1e-9
# Jacobi sweeps of the window scatter's eigendecomposition: from the identity (first time),
# and from the last step's eigenvectors (the scatter moved by two rank-one terms: one sweep
# almost always converges)
SWEEPS_COLD, SWEEPS_WARM = 30, 4
JACOBI_RTOL = 1e-24  # converged when the off-diagonal sum of squares is below this x diagonal's


# ------------------------------------------------------------------------------ the pieces

@_kernel
def label_sample(ydd, a_held, b_held, u_held, scale, p, out_u, out_label, pred):
    """Covariate and label of the held sample; False (outputs untouched) if non-finite.

    ``out_u = u_held * scale`` (the learner's units), ``out_label[i] = ydd[i] - (a_held u_held
    + b_held)[i]`` for the first r rows (what the nominal model got wrong). With alpha < 1 both
    pass through the same first-order low-pass (``out_*`` hold the filter state). ``pred``
    (r,): work. Nothing is allocated: the values are checked first, then computed again into
    the outputs (the same operations, so the same numbers).
    """
    rows = int(p[L.P_ROWS])
    alpha = p[L.P_ALPHA]
    m = u_held.shape[0]
    # np.dot rounds as numpy's a @ u does (BLAS), so results do not depend on the backend
    np.dot(np.ascontiguousarray(a_held[:rows]), np.ascontiguousarray(u_held), pred)
    for i in range(rows):
        if not math.isfinite((ydd[i] - pred[i]) - b_held[i]):
            return False
    for j in range(m):
        if not math.isfinite(u_held[j] * scale[j]):
            return False
    if alpha < 1.0 and p[L.P_HAVE_FILTER] != 0.0:
        for i in range(rows):
            out_label[i] += alpha * (((ydd[i] - pred[i]) - b_held[i]) - out_label[i])
        for j in range(m):
            out_u[j] += alpha * (u_held[j] * scale[j] - out_u[j])
    else:
        for i in range(rows):
            out_label[i] = (ydd[i] - pred[i]) - b_held[i]
        for j in range(m):
            out_u[j] = u_held[j] * scale[j]
    p[L.P_HAVE_FILTER] = 1.0
    return True


@_kernel
def correct_model(a_bar, b_bar, weight, bias, scale, p, u_held, out_a, out_b, keep_a, keep_b,
                  work):
    """Corrected model of this step; returns True when a built-in gain check failed.

    ``out_a = a_bar + weight * scale``, ``out_b = b_bar + bias`` on the first r rows (the
    nominal terms elsewhere); ``keep_* = a_bar, b_bar`` (the sample being formed). A failed
    built-in check (``p[L.P_CHECK]``) applies the fallback here too. ``work``: the check's
    work, at least 3 d^2 floats.
    """
    d, m = a_bar.shape
    rows = int(p[L.P_ROWS])
    if p[L.P_GATE_NOMINAL] != 0.0 and p[L.P_GATED_NOW] != 0.0:
        rows = 0  # a burst in progress: the window cannot be trusted, the nominal model is used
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
    if not gain_passes(int(p[L.P_CHECK]), keep_a, out_a, p[L.P_RATIO], work):
        fall_back(out_a, keep_a, u_held, rows, out_b)
        return True
    return False


@_kernel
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

@_kernel
def gain_passes(kind, a_bar, a, ratio, work):
    """The built-in gain check ``kind`` (``CHECK_*``) on the nominal and corrected gains
    (``work``: at least 3 n^2 floats)."""
    if kind == L.CHECK_SYMMETRIC:
        return symmetric_gain_passes_in(a_bar, a, ratio, work)
    if kind == L.CHECK_HURWITZ:
        return hurwitz_gain_passes_in(a_bar, a, ratio, work)
    return True


@_kernel
def symmetric_gain_passes(a_bar, a, ratio):
    """Is ``x' a x > ratio x' a_bar x`` for every x != 0?  (Cholesky of sym(a - ratio a_bar).)

    For a symmetric positive definite ``a_bar`` this equals "the symmetric part of
    ``a_bar^(-1/2) a a_bar^(-1/2)`` exceeds ``ratio`` I" (a congruence), so the test is free of
    the rows' units. ``ratio = -inf``: True. Non-finite entries: False.
    """
    return symmetric_gain_passes_in(a_bar, a, ratio, np.empty(a.shape[0] * a.shape[0]))


@_kernel
def symmetric_gain_passes_in(a_bar, a, ratio, flat_work):
    """:func:`symmetric_gain_passes` in the caller's work (at least n^2 floats)."""
    if ratio == -np.inf:
        return True
    n = a.shape[0]
    work = flat_work[:n * n].reshape((n, n))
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


@_kernel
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
    return hurwitz_gain_passes_in(a_bar, a, ratio, np.empty(3 * a.shape[0] * a.shape[0]))


@_kernel
def hurwitz_gain_passes_in(a_bar, a, ratio, work):
    """:func:`hurwitz_gain_passes` in the caller's work (at least 3 n^2 floats)."""
    if ratio == -np.inf:
        return True
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            if not (math.isfinite(a_bar[i, j]) and math.isfinite(a[i, j])):
                return False
    nn = n * n
    lu = work[:nn].reshape((n, n))
    m = work[nn:2 * nn].reshape((n, n))
    for i in range(n):
        for j in range(n):
            lu[i, j] = a_bar[i, j]
            m[i, j] = a[i, j]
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
    m2 = work[2 * nn:2 * nn + 16].reshape((4, 4))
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



# ------------------------------------------------------------------------------ trust

@_kernel
def innovation_test(cov, label, w, b, p, e, iscale):
    """Innovation of a sample and the transient test; True: learn it, False: keep it out.

    ``e = label - (w cov + b)`` (r,): what the model in use got wrong on a sample it had not
    seen; ``p[P_INNOVATION] = |e|``. Per row, a robust scale (``iscale``, a mean absolute
    innovation) is averaged over the first ``P_SCALE_WARMUP`` samples, then followed by a
    running mean of gain ``P_SCALE_ALPHA`` whose inputs are clipped at the test's bound, so
    that a burst cannot inflate it. With ``P_GATE_K`` = k > 0, a sample whose largest row
    exceeds k robust sigmas is refused, at most ``P_GATE_HOLD`` in a row: a push is a burst
    that ends, a lasting change of the dynamics keeps the innovation up and is learned after
    the hold (the clipped scale then grows by a few per cent per sample until the test
    passes again). Non-finite innovations pass (the learner refuses the sample), and so does
    every sample while no fit is in use (``P_MODEL_READY`` 0, warm-up): there is nothing to
    test against, and the zero residual's errors would inflate the scale.
    """
    r, m = w.shape
    acc2 = 0.0
    zmax = 0.0
    n = p[L.P_SCALE_N]
    warm = n >= p[L.P_SCALE_WARMUP]
    for i in range(r):
        v = label[i] - b[i]
        for j in range(m):
            v -= w[i, j] * cov[j]
        e[i] = v
        acc2 += v * v
        if warm:
            z = abs(v) / (max(iscale[i], MIN_SCALE) * SIGMA_PER_MEAN_ABS)
            if z > zmax:
                zmax = z
    p[L.P_INNOVATION] = math.sqrt(acc2)
    if not math.isfinite(acc2) or p[L.P_MODEL_READY] == 0.0:
        return True
    k = p[L.P_GATE_K]
    # the scale follows every sample, clipped at the bound: a burst inflates it by a few per
    # cent per sample at most, and an underestimated scale cannot lock the test shut
    if not warm:
        for i in range(r):
            iscale[i] += (abs(e[i]) - iscale[i]) / (n + 1.0)
    else:
        alpha = p[L.P_SCALE_ALPHA]
        for i in range(r):
            a = abs(e[i])
            if k > 0.0:
                a = min(a, k * max(iscale[i], MIN_SCALE) * SIGMA_PER_MEAN_ABS)
            iscale[i] += alpha * (a - iscale[i])
    p[L.P_SCALE_N] = n + 1.0
    if warm and k > 0.0:
        if zmax > k:
            if p[L.P_GATE_RUN] < p[L.P_GATE_HOLD]:
                p[L.P_GATE_RUN] += 1.0
                return False
        else:
            p[L.P_GATE_RUN] = 0.0
    return True


@_kernel
def jacobi_eigen(c, v, lam, a, t, m, sweeps):
    """Eigenvalues ``lam`` and eigenvectors (columns of ``v``, m x m row-major, updated in
    place from their current value) of the symmetric matrix whose lower triangle is ``c``
    (flat, c[i m + j] for j <= i), by cyclic Jacobi rotations on ``a = v' c v`` (``t``:
    work). Starting from the last step's eigenvectors, ``a`` is nearly diagonal already."""
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for q in range(m):
                cij = c[i * m + q] if q <= i else c[q * m + i]
                acc += cij * v[q * m + j]
            t[i * m + j] = acc
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for q in range(m):
                acc += v[q * m + i] * t[q * m + j]
            a[i * m + j] = acc
    for i in range(m):
        for j in range(i):
            s = 0.5 * (a[i * m + j] + a[j * m + i])
            a[i * m + j] = s
            a[j * m + i] = s
    for _ in range(sweeps):
        off = 0.0
        diag = 0.0
        for i in range(m):
            diag += a[i * m + i] * a[i * m + i]
            for j in range(i):
                off += a[i * m + j] * a[i * m + j]
        if off <= JACOBI_RTOL * diag or off == 0.0:
            break
        for p_ in range(m - 1):
            for q in range(p_ + 1, m):
                apq = a[p_ * m + q]
                if apq == 0.0:
                    continue
                theta = (a[q * m + q] - a[p_ * m + p_]) / (2.0 * apq)
                tt = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    tt = -tt
                cs = 1.0 / math.sqrt(tt * tt + 1.0)
                sn = tt * cs
                for k in range(m):
                    akp = a[k * m + p_]
                    akq = a[k * m + q]
                    a[k * m + p_] = cs * akp - sn * akq
                    a[k * m + q] = sn * akp + cs * akq
                for k in range(m):
                    apk = a[p_ * m + k]
                    aqk = a[q * m + k]
                    a[p_ * m + k] = cs * apk - sn * aqk
                    a[q * m + k] = sn * apk + cs * aqk
                for k in range(m):
                    vkp = v[k * m + p_]
                    vkq = v[k * m + q]
                    v[k * m + p_] = cs * vkp - sn * vkq
                    v[k * m + q] = sn * vkp + cs * vkq
    for i in range(m):
        lam[i] = a[i * m + i]


@_kernel
def certainly_definite(c, t, x, m):
    """Is the symmetric matrix whose lower triangle is ``c`` (flat, as :func:`jacobi_eigen`
    reads it) positive definite with 1 / trace(C^-1) > ``DEFINITE_RTOL`` trace(C)
    (``_step_layout``)? Cholesky
    factor L into ``t``, then trace(C^-1) = |L^-1|_F^2 column by column (``x``: work, m).
    About a tenth of a Jacobi sweep; False says only "not certain"."""
    trace = 0.0
    for i in range(m):
        trace += c[i * m + i]
    if not trace > 0.0:
        return False
    for j in range(m):
        dj = c[j * m + j]
        for k in range(j):
            dj -= t[j * m + k] * t[j * m + k]
        if not dj > 0.0:
            return False
        dj = math.sqrt(dj)
        t[j * m + j] = dj
        for i in range(j + 1, m):
            acc = c[i * m + j]
            for k in range(j):
                acc -= t[i * m + k] * t[j * m + k]
            t[i * m + j] = acc / dj
    inv_trace = 0.0
    for col in range(m):  # L x = e_col, x[i] = 0 above col
        for i in range(col, m):
            acc = 1.0 if i == col else 0.0
            for k in range(col, i):
                acc -= t[i * m + k] * x[k]
            x[i] = acc / t[i * m + i]
            inv_trace += x[i] * x[i]
    return inv_trace * L.DEFINITE_RTOL * trace < 1.0


@_kernel
def excitation_step(f, s, p, v, lam, a, t, m, behind):
    """Bring the window scatter's eigendecomposition (``v``, ``lam``) up to date, ``behind``
    learned samples after it was last: from the identity the first time, else from the last
    eigenvectors (one sample behind: the scatter moved by two rank-one terms, ``SWEEPS_WARM``
    sweeps; more: up to ``SWEEPS_COLD``). Sets ``P_EXCITATION``; returns the least eigenvalue.
    """
    oc = s[O_C]
    c = f[oc:oc + m * m]
    if p[L.P_HAVE_EIG] == 0.0:
        for i in range(m):
            for j in range(m):
                v[i * m + j] = 1.0 if i == j else 0.0
        jacobi_eigen(c, v, lam, a, t, m, SWEEPS_COLD)
        p[L.P_HAVE_EIG] = 1.0
    else:
        jacobi_eigen(c, v, lam, a, t, m, SWEEPS_WARM if behind <= 1.0 else SWEEPS_COLD)
    p[L.P_EIG_BEHIND] = 0.0
    lmin = lam[0]
    for i in range(1, m):
        if lam[i] < lmin:
            lmin = lam[i]
    p[L.P_EXCITATION] = math.sqrt(max(lmin, 0.0))
    return lmin


@_kernel
def excitation_now(f, s, p, v, lam, a, t, m):
    """The excitation as it is now (``P_EXCITATION``), for a reader: the eigendecomposition
    brought up to date if a learned sample moved the window since it last was."""
    if p[L.P_EIG_BEHIND] > 0.0:
        excitation_step(f, s, p, v, lam, a, t, m, p[L.P_EIG_BEHIND])
    return p[L.P_EXCITATION]


@_kernel
def trust_fit(f, s, p, v, lam, c_eff, g, z, dinv, w_own, b_own, m, r):
    """The step's own fit when the floor or the warm start is on, and the window's excitation.

    Excitation: sigma_min of the window's centred covariates, the square root of the least
    eigenvalue of their scatter C (``p[P_EXCITATION]``; NaN while no fit is in use). Own fit
    (``P_OWN_FIT``): from ``P_WARM`` window samples on (else the learner's min_samples), the
    ridge of the learner's objective with

    - an excitation floor: C's eigenvalues below n tau^2 (``P_FLOOR`` = tau^2) raised to it,
      so a direction the window excited by less than tau rms per sample is shrunk toward
      zero, and an excited one is left as the learner fits it (``P_SHRUNK_NOW``);
    - a warm-start prior: before the learner's own min_samples n_min, the ridge scaled by
      n_min / n (the same prior per sample; it relaxes to the learner's ridge as the window
      fills).

    When neither changes anything (window past n_min, no direction floored) the own fit is
    the learner's weight and bias, copied. Reads the learner's flat state (f, s), writes the
    step's blocks.

    The eigendecomposition is computed here only when the fit needs it: with a floor, during
    the warm start, and when a floor of 0 could act (a window not certainly definite: its
    least eigenvalue may round below 0). Otherwise the window is only marked as moved
    (``P_EIG_BEHIND``) and :func:`excitation_now` computes the excitation when it is read: a
    reader that reads it after every step gets the same numbers as computing it here.
    """
    n = s[S_N]
    n_min = s[S_MIN]
    own = p[L.P_OWN_FIT] != 0.0
    p[L.P_SHRUNK_NOW] = 0.0
    warm_at = n_min
    if own and p[L.P_WARM] > 0.0:
        warm_at = min(int(p[L.P_WARM]), n_min)
    ready = n >= max(warm_at, 2)
    p[L.P_MODEL_READY] = 1.0 if ready else 0.0
    if not ready:
        p[L.P_EXCITATION] = np.nan
        p[L.P_EIG_BEHIND] = 0.0
        if own:
            for i in range(r * m):
                w_own[i] = 0.0
            for i in range(r):
                b_own[i] = 0.0
        return
    oc = s[O_C]
    c = f[oc:oc + m * m]
    ow, ob = s[O_W], s[O_B]
    if not own or (p[L.P_FLOOR] == 0.0 and n >= n_min and certainly_definite(c, g, dinv, m)):
        p[L.P_EIG_BEHIND] += 1.0
        if own:  # nothing floored: the learner's own fit, unchanged
            for i in range(r * m):
                w_own[i] = f[ow + i]
            for i in range(r):
                b_own[i] = f[ob + i]
        return
    lmin = excitation_step(f, s, p, v, lam, g, c_eff, m, p[L.P_EIG_BEHIND] + 1.0)
    ridge = f[F_RIDGE]
    if n < n_min:
        ridge *= n_min / n
    floor = n * p[L.P_FLOOR]
    shrunk = floor > lmin
    if not shrunk and n >= n_min:  # the learner's own fit, unchanged
        for i in range(r * m):
            w_own[i] = f[ow + i]
        for i in range(r):
            b_own[i] = f[ob + i]
        return
    p[L.P_SHRUNK_NOW] = 1.0 if shrunk else 0.0
    for i in range(m):
        for j in range(i + 1):
            c_eff[i * m + j] = c[i * m + j]
    if shrunk:
        for q in range(m):
            add = floor - lam[q]
            if add > 0.0:
                for i in range(m):
                    vi = add * v[i * m + q]
                    for j in range(i + 1):
                        c_eff[i * m + j] += vi * v[j * m + q]
    omu, onu, ox = s[O_MU], s[O_NU], s[O_X]
    _solve(f[omu:omu + m], f[onu:onu + r], c_eff, f[ox:ox + m * r], g, z, dinv, w_own, b_own,
           n, m, r, ridge, f[F_RIDGE_BIAS], f[F_PIVOT_RTOL])


@_kernel
def gate_state(p):
    """This step's gate state: refused (its sample kept out), shrunk (the model in use has a
    floored direction) or used."""
    if p[L.P_GATED_NOW] != 0.0:
        return L.GATE_REFUSED
    if p[L.P_SHRUNK_NOW] != 0.0:
        return L.GATE_SHRUNK
    return L.GATE_USED

# ---------------------------------------------------------------------- one call per step

@functools.cache
def update_kernel(m: int, d: int, r: int):
    """``update(ydd, a_bar, b_bar, ws, f, s) -> int``: one control step of a ResidualStep whose
    learner is a compiled ``SlidingWindowRidge`` (flat state f, s), as ``learn`` then
    ``correct`` do it in Python.

    From the event code ``ws[L.P_EVENT]`` (fresh reading, usable sample, ydd given): label the
    held sample with ``ydd`` and learn it, or count it skipped (its difference spans a held
    reading), or drop it; then the corrected model of (a_bar, b_bar) into the workspace, the
    built-in gain check and its fallback, a_bar and b_bar kept as the forming sample. A
    labelled sample first meets the innovation test (:func:`innovation_test`, against the
    model in use), and a learned one refreshes the excitation and the own fit
    (:func:`trust_fit`). Counters and this step's outcome go to the workspace head. Returns 0,
    or -1 for wrong sizes (then nothing changed). The sizes are compile-time constants, as in
    the learner's own kernel.
    """
    m, d, r = int(m), int(d), int(r)
    lay = L.workspace_layout(m, d, r)
    o_scale, o_u, o_a, o_b = lay["scale"], lay["u_held"], lay["a"], lay["b"]
    o_cov, o_label = lay["covariate"], lay["label"]
    o_slot_a, o_slot_b = lay["slot_a"], lay["slot_b"]  # (slot 0, slot 1) offsets
    o_wo, o_bo, o_v, o_l = lay["w_own"], lay["b_own"], lay["eig_v"], lay["eig_l"]
    o_ce, o_g, o_z, o_di = lay["c_eff"], lay["g"], lay["z"], lay["dinv"]
    o_in, o_is, o_cw = lay["innov"], lay["iscale"], lay["check_work"]
    n_cw = 3 * max(d, m) ** 2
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
        ws[L.P_GATED_NOW] = 0.0
        ws[L.P_INNOVATION] = np.nan
        held = int(ws[L.P_PARITY])
        oha, ohb = o_slot_a[held], o_slot_b[held]
        ofa, ofb = o_slot_a[1 - held], o_slot_b[1 - held]
        p = ws[:L.P_SIZE]
        u_held = ws[o_u:o_u + m]
        # the model in use: the step's own fit, or the learner's weight and bias
        if ws[L.P_OWN_FIT] != 0.0:
            w_use, b_use = ws[o_wo:o_wo + r * m], ws[o_bo:o_bo + r]
        else:
            ow, ob = s[O_W], s[O_B]
            w_use, b_use = f[ow:ow + r * m], f[ob:ob + r]
        if ws[L.P_HAVE_HELD] != 0.0 and (event & L.EV_USABLE) != 0:
            if spans_held:
                ws[L.P_SKIPPED] += 1.0
            elif (event & L.EV_HAVE_YDD) != 0:
                cov = ws[o_cov:o_cov + m]
                label = ws[o_label:o_label + r]
                ok = 0
                if label_sample(ydd, ws[oha:oha + dm].reshape((d, m)), ws[ohb:ohb + d], u_held,
                                ws[o_scale:o_scale + m], p, cov, label, ws[o_in:o_in + r]):
                    if innovation_test(cov, label, w_use.reshape((r, m)), b_use, p,
                                       ws[o_in:o_in + r], ws[o_is:o_is + r]):
                        ok = window_step(cov, label, f, s, m, r)
                    else:
                        ok = 2
                if ok == 1:
                    ws[L.P_LEARNED] += 1.0
                    ws[L.P_LEARNED_NOW] = 1.0
                    trust_fit(f, s, p, ws[o_v:o_v + m * m], ws[o_l:o_l + m],
                              ws[o_ce:o_ce + m * m], ws[o_g:o_g + m * m], ws[o_z:o_z + m * r],
                              ws[o_di:o_di + m], ws[o_wo:o_wo + r * m], ws[o_bo:o_bo + r], m, r)
                elif ok == 2:
                    ws[L.P_GATED] += 1.0
                    ws[L.P_GATED_NOW] = 1.0
                else:
                    ws[L.P_REFUSED] += 1.0
        if ws[L.P_SHRUNK_NOW] != 0.0:
            ws[L.P_SHRUNK] += 1.0
        # corrected model; the forming sample keeps a_bar, b_bar
        fell_back = correct_model(a_bar, b_bar, w_use.reshape((r, m)), b_use,
                                  ws[o_scale:o_scale + m], p, u_held,
                                  ws[o_a:o_a + dm].reshape((d, m)), ws[o_b:o_b + d],
                                  ws[ofa:ofa + dm].reshape((d, m)), ws[ofb:ofb + d],
                                  ws[o_cw:o_cw + n_cw])
        ws[L.P_FALLBACK_NOW] = 1.0 if fell_back else 0.0
        if fell_back:
            ws[L.P_FALLBACKS] += 1.0
        return 0

    return _kernel(update)


def _update_sized(ydd, a_bar, b_bar, ws, f, s, m, d, r):
    """:func:`update_kernel` ``(m, d, r)`` from compiled code, the sizes literal (see the
    overload)."""
    raise NotImplementedError("_update_sized is called from compiled code")


@overload(_update_sized)
def _update_sized_impl(ydd, a_bar, b_bar, ws, f, s, m, d, r):
    if not all(isinstance(x, types.IntegerLiteral) for x in (m, d, r)):
        raise TypingError("_update_sized needs literal sizes")
    kernel = update_kernel(m.literal_value, d.literal_value, r.literal_value)

    def impl(ydd, a_bar, b_bar, ws, f, s, m, d, r):
        return kernel(ydd, a_bar, b_bar, ws, f, s)
    return impl


@functools.cache
def bound_update_kernel(m: int, d: int, r: int):
    """``update(table) -> int``: :func:`update_kernel` on arrays given by address (the int64
    ``table``, indices ``T_*`` of ``_step_layout``: ydd (at least r entries), a_bar, b_bar, ws,
    f, s and their lengths). Same machine code on the same numbers, so the same results bit
    for bit; what it saves is the call: numba unboxes each array argument (a few tenths of a
    microsecond apiece, more with the caches cold between control steps), and this call has
    one. The caller keeps every array in the table alive and unmoved (``ResidualStep`` holds
    them and checks identity each step).

    It reaches the update through a literal-size overload, not a captured dispatcher: numba's
    disk cache keys a closure by its captured values, and a dispatcher pickles with a
    per-process id (the kernel would compile afresh in every process); the sizes are the
    captured values that tell kernels apart."""
    m, d, r = int(m), int(d), int(r)
    dm = d * m

    def bound(table):
        return _update_sized(f64_array(table[L.T_YDD], r),  # the kernel reads the r rows
                             f64_array(table[L.T_A_BAR], dm).reshape((d, m)),
                             f64_array(table[L.T_B_BAR], d),
                             f64_array(table[L.T_WS], table[L.T_WS_LEN]),
                             f64_array(table[L.T_F], table[L.T_F_LEN]),
                             f64_array(table[L.T_S], table[L.T_S_LEN]).view(np.int64),
                             m, d, r)

    return _kernel(bound)
