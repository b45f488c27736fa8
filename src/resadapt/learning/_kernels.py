"""Compiled (numba) hot paths of the learners; imported lazily at the first construction.

Each kernel works on the flat state of ``_layout`` and is the compiled twin of the pure-numpy
reference in ``_reference``; tests hold the two to round-off. Entry points return 1 (sample
accepted), 0 (refused: non-finite) or -1 (wrong length).

Performance notes (measured, numba 0.6x): a kernel call from Python costs about 0.3 us of
dispatch, so one call does the whole step. Inside, 1-D slices of the state are free but
reference counting them is not, hence ``_nrt=False`` (these kernels never allocate); small
helpers taking separate 1-D arrays compile to much faster loops than offset arithmetic on one
flat array. The machine code is cached on disk, keyed on this file and ``_layout``'s
(``SOURCES``, :func:`resadapt._compiled.keyed_njit`): the JIT cost is paid once per edit.
"""

from __future__ import annotations

import functools

import numpy as np

from resadapt._compiled import keyed_njit
from resadapt.learning._layout import (
    F_CHURN_RATIO,
    F_PIVOT_RTOL,
    F_RIDGE,
    F_RIDGE_BIAS,
    MAX_ABS,
    O_B,
    O_C,
    O_DX,
    O_DY,
    O_G,
    O_L,
    O_MU,
    O_NU,
    O_SC,
    O_U,
    O_W,
    O_X,
    O_Z,
    R_CAPPED,
    R_D,
    R_M,
    R_MIN,
    R_N,
    R_REJECTED,
    RF_FORGETTING,
    RF_TRACE_CAP,
    RO_B,
    RO_E,
    RO_P,
    RO_PZ,
    RO_T,
    RO_W,
    S_HEAD,
    S_K,
    S_MIN,
    S_N,
    S_REBUILD_EVERY,
    S_REBUILDS,
    S_REJECTED,
    S_SINCE,
    SC_CHURN_L,
    SC_CHURN_U,
    SC_SLL,
)

# the files these kernels compile in (their disk cache key: resadapt._compiled)
SOURCES = ("learning/_kernels.py", "learning/_layout.py")
_OPTS = {"_nrt": False, "error_model": "numpy"}
_kernel = keyed_njit(*SOURCES, **_OPTS)
_SIGS = [
    "int64(float64[::1], float64[::1], float64[::1], int64[::1])",
    "int64(float64[:], float64[:], float64[::1], int64[::1])",
]
_sized = keyed_njit(*SOURCES, signatures=_SIGS, **_OPTS)  # compiled for _SIGS now


@_kernel
def _sane(x):
    for i in range(x.shape[0]):
        if not abs(x[i]) <= MAX_ABS:  # False for nan and inf too
            return False
    return True


# ---- sliding-window ridge ------------------------------------------------------------------


@_kernel
def _slide(u, y, U, L, mu, nu, C, X, sc, dx, dy, n, h, k, m, d):
    """Remove the sample at ring slot h if the window is full, then store and add (u, y).

    Welford-style centered updates, n = samples before the step: removing x with mean mu
    gives C -= n/(n-1) dx dx' (dx = x - mu); adding gives C += n/(n+1) dx dx'. ``sc`` holds
    the label scatter trace and the churn (scatter mass added or removed since a rebuild).
    """
    churn_u = sc[SC_CHURN_U]
    churn_l = sc[SC_CHURN_L]
    sll = sc[SC_SLL]
    if n == k:
        c = n / (n - 1.0)
        inv = 1.0 / (n - 1.0)
        for i in range(m):
            e = U[h * m + i] - mu[i]
            dx[i] = e
            mu[i] -= e * inv
            churn_u += c * e * e
        for j in range(d):
            e = L[h * d + j] - nu[j]
            dy[j] = e
            nu[j] -= e * inv
            e = c * e * e
            churn_l += e
            sll -= e
        for i in range(m):
            cdx = c * dx[i]
            for j in range(i + 1):
                C[i * m + j] -= cdx * dx[j]
            for j in range(d):
                X[i * d + j] -= cdx * dy[j]
        n -= 1
    c = n / (n + 1.0)
    inv = 1.0 / (n + 1.0)
    for i in range(m):
        U[h * m + i] = u[i]
        e = u[i] - mu[i]
        dx[i] = e
        mu[i] += e * inv
        churn_u += c * e * e
    for j in range(d):
        L[h * d + j] = y[j]
        e = y[j] - nu[j]
        dy[j] = e
        nu[j] += e * inv
        e = c * e * e
        churn_l += e
        sll += e
    for i in range(m):
        cdx = c * dx[i]
        for j in range(i + 1):
            C[i * m + j] += cdx * dx[j]
        for j in range(d):
            X[i * d + j] += cdx * dy[j]
    sc[SC_SLL] = sll
    sc[SC_CHURN_U] = churn_u
    sc[SC_CHURN_L] = churn_l


@_kernel
def _rebuild(U, L, mu, nu, C, X, sc, dx, dy, n, m, d):
    """Means and centered scatters recomputed exactly (two passes) from the n stored samples."""
    for i in range(m):
        mu[i] = 0.0
    for j in range(d):
        nu[j] = 0.0
    for t in range(n):
        for i in range(m):
            mu[i] += U[t * m + i]
        for j in range(d):
            nu[j] += L[t * d + j]
    for i in range(m):
        mu[i] /= n
    for j in range(d):
        nu[j] /= n
    for i in range(m * m):
        C[i] = 0.0
    for i in range(m * d):
        X[i] = 0.0
    sll = 0.0
    for t in range(n):
        for i in range(m):
            dx[i] = U[t * m + i] - mu[i]
        for j in range(d):
            e = L[t * d + j] - nu[j]
            dy[j] = e
            sll += e * e
        for i in range(m):
            dxi = dx[i]
            for j in range(i + 1):
                C[i * m + j] += dxi * dx[j]
            for j in range(d):
                X[i * d + j] += dxi * dy[j]
    sc[SC_SLL] = sll
    sc[SC_CHURN_U] = 0.0
    sc[SC_CHURN_L] = 0.0


@_kernel
def _solve(mu, nu, C, X, G, Z, dinv, W, b, n, m, d, ridge, lb, rtol):
    """(C + ridge I + c mu mu') W' = X + c mu nu', b = n/(n+lb) (nu - W mu), c = n lb/(n+lb).

    Cholesky (row by row, pivots floored at rtol * max diagonal: only numerically singular
    windows reach the floor), then forward and back substitution for the d right-hand sides.
    """
    cb = n * lb / (n + lb)
    maxdiag = 0.0
    for i in range(m):
        cmu = cb * mu[i]
        for j in range(i + 1):
            G[i * m + j] = C[i * m + j] + cmu * mu[j]
        G[i * m + i] += ridge
        if G[i * m + i] > maxdiag:
            maxdiag = G[i * m + i]
        for j in range(d):
            Z[i * d + j] = X[i * d + j] + cmu * nu[j]
    tol = rtol * maxdiag
    for i in range(m):
        for j in range(i):
            acc = G[i * m + j]
            for q in range(j):
                acc -= G[i * m + q] * G[j * m + q]
            G[i * m + j] = acc * dinv[j]
        acc = G[i * m + i]
        for q in range(i):
            acc -= G[i * m + q] * G[i * m + q]
        if not acc > tol:
            acc = tol
        lii = np.sqrt(acc)
        G[i * m + i] = lii
        dinv[i] = 1.0 / lii
    for i in range(m):
        r = dinv[i]
        for c in range(d):
            acc = Z[i * d + c]
            for q in range(i):
                acc -= G[i * m + q] * Z[q * d + c]
            Z[i * d + c] = acc * r
    for c in range(d):
        b[c] = nu[c]
    for i in range(m - 1, -1, -1):
        r = dinv[i]
        mui = mu[i]
        for c in range(d):
            acc = Z[i * d + c]
            for q in range(i + 1, m):
                acc -= G[q * m + i] * Z[q * d + c]
            z = acc * r
            Z[i * d + c] = z
            W[c * m + i] = z
            b[c] -= z * mui
    shrink = n / (n + lb)
    for c in range(d):
        b[c] *= shrink


@_kernel
def window_step(u, y, f, s, m, d):
    """One sliding-window step on the state (f, s): 1 accepted, 0 refused, -1 wrong length.

    ``m``, ``d`` must equal the sizes in ``s``; ``window_kernel`` passes them as compile-time
    constants.
    """
    k = s[S_K]
    if u.shape[0] != m or y.shape[0] != d:
        return -1
    if not (_sane(u) and _sane(y)):
        s[S_REJECTED] += 1
        return 0
    oU, oL, oC, oX, oG, oZ = s[O_U], s[O_L], s[O_C], s[O_X], s[O_G], s[O_Z]
    omu, onu, osc, odx, ody, oW, oB = s[O_MU], s[O_NU], s[O_SC], s[O_DX], s[O_DY], s[O_W], s[O_B]
    U, L = f[oU:oU + k * m], f[oL:oL + k * d]
    mu, nu, sc = f[omu:omu + m], f[onu:onu + d], f[osc:osc + 3]
    C, X = f[oC:oC + m * m], f[oX:oX + m * d]
    dx, dy = f[odx:odx + m], f[ody:ody + d]
    n, h = s[S_N], s[S_HEAD]
    _slide(u, y, U, L, mu, nu, C, X, sc, dx, dy, n, h, k, m, d)
    if n < k:
        n += 1
    h = h + 1 if h + 1 < k else 0
    s[S_N] = n
    s[S_HEAD] = h
    s[S_SINCE] += 1
    trace_u = 0.0
    for i in range(m):
        trace_u += C[i * m + i]
    ratio = f[F_CHURN_RATIO]
    if (s[S_SINCE] >= s[S_REBUILD_EVERY] or sc[SC_CHURN_U] > ratio * trace_u
            or sc[SC_CHURN_L] > ratio * sc[SC_SLL]):
        _rebuild(U, L, mu, nu, C, X, sc, dx, dy, n, m, d)
        s[S_SINCE] = 0
        s[S_REBUILDS] += 1
    if n >= s[S_MIN]:
        _solve(mu, nu, C, X, f[oG:oG + m * m], f[oZ:oZ + m * d], dx,
               f[oW:oW + d * m], f[oB:oB + d], n, m, d,
               f[F_RIDGE], f[F_RIDGE_BIAS], f[F_PIVOT_RTOL])
    return 1


@functools.cache
def window_kernel(m: int, d: int):
    """``learn(u, y, f, s)``: ``window_step`` compiled for sizes m, d.

    The sizes are closure constants, so the tiny loops are unrolled and scheduled at compile
    time (about 40% faster than runtime sizes at m = d = 6). Numba caches one machine-code
    version per (m, d) on disk; the first use of a new size compiles for a few seconds.
    """
    m, d = int(m), int(d)

    def learn(u, y, f, s):
        return window_step(u, y, f, s, m, d)

    return _sized(learn)
# ---- recursive least squares --------------------------------------------------------------


@_kernel
def _rls_update(u, y, P, T, Pz, E, m, d, beta, trace_cap):
    """theta += g e', P = (P - g z'P) / beta with z = [u; 1], g = P z / (beta + z'P z).

    Returns True when forgetting was paused (trace of P would exceed ``trace_cap``).
    """
    p = m + 1
    zpz = 0.0
    for i in range(p):
        acc = P[i * p + m]
        for j in range(m):
            acc += P[i * p + j] * u[j]
        Pz[i] = acc
        zpz += acc * (u[i] if i < m else 1.0)
    denom = beta + zpz
    for c in range(d):
        acc = y[c] - T[m * d + c]
        for i in range(m):
            acc -= T[i * d + c] * u[i]
        E[c] = acc
    for i in range(p):
        gi = Pz[i] / denom
        for c in range(d):
            T[i * d + c] += gi * E[c]
    trace = 0.0
    for i in range(p):
        trace += P[i * p + i] - Pz[i] * Pz[i] / denom
    scale = 1.0 / beta
    capped = trace * scale > trace_cap
    if capped:
        scale = 1.0
    for i in range(p):
        gi = Pz[i] / denom
        for j in range(i + 1):
            v = (P[i * p + j] - gi * Pz[j]) * scale
            P[i * p + j] = v
            P[j * p + i] = v
    return capped


@_kernel
def rls_step(u, y, f, s):
    """One exponentially forgetting RLS step: 1 accepted, 0 refused, -1 wrong length."""
    m, d = s[R_M], s[R_D]
    if u.shape[0] != m or y.shape[0] != d:
        return -1
    if not (_sane(u) and _sane(y)):
        s[R_REJECTED] += 1
        return 0
    p = m + 1
    oP, oT, oPz, oE, oW, oB = s[RO_P], s[RO_T], s[RO_PZ], s[RO_E], s[RO_W], s[RO_B]
    T = f[oT:oT + p * d]
    if _rls_update(u, y, f[oP:oP + p * p], T, f[oPz:oPz + p], f[oE:oE + d], m, d,
                   f[RF_FORGETTING], f[RF_TRACE_CAP]):
        s[R_CAPPED] += 1
    n = s[R_N] + 1
    s[R_N] = n
    if n >= s[R_MIN]:
        for c in range(d):
            for i in range(m):
                f[oW + c * m + i] = T[i * d + c]
            f[oB + c] = T[m * d + c]
    return 1


rls_learn = _sized(rls_step.py_func)
