"""Compiled kernel of ``BatchedSlidingWindowRidge``: N window learners in lockstep.

Same arithmetic as ``_kernels.window_step``, operation for operation, so each robot's result
is bitwise the one a single learner would give; but the state is stored robot-last
("structure of arrays", e.g. the scatter C has shape (m, m, N)) and every inner loop runs over
robots, where it vectorizes. Per-robot branches (window full, sample refused, ready) become
coefficients or selects: removing with coefficient 0 leaves the statistics exactly as they were.
Robots are processed in chunks that fit in cache, chunks in parallel threads.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit, prange

from resadapt.learning._layout import MAX_ABS

_OPTS = {"cache": True, "_nrt": False}

# order of the arrays in the state tuple (see BatchedSlidingWindowRidge._allocate)
STATE_FIELDS = (
    "u_ring", "label_ring",          # (N, k, m), (N, k, d)
    "mu", "nu",                      # (m, N), (d, N)
    "cuu", "cul",                    # (m, m, N), (m, d, N)
    "sll", "churn_u", "churn_l",     # (N,)
    "weight", "bias",                # (d, m, N), (d, N)
    "n", "head", "since", "rejected", "rebuilds",   # (N,) int64
)
WORK_FIELDS = (
    "x_old", "x_new", "dx", "dinv",  # (m, N)
    "y_old", "y_new", "dy", "bias_work",  # (d, N)
    "gram", "rhs",                   # (m, m, N), (m, d, N)
    "c_rem", "i_rem", "c_add", "i_add", "n_eff", "tol",  # (N,)
    "solve",                         # (N,) int64 flag
)


@njit(**_OPTS)
def _sane_row(x):
    for i in range(x.shape[0]):
        if not abs(x[i]) <= MAX_ABS:
            return False
    return True


@njit(**_OPTS)
def _rebuild_robot(r, u_ring, label_ring, mu, nu, cuu, cul, sll, churn_u, churn_l, dx, dy,
                   n, m, d):
    """``_kernels._rebuild`` for robot r (same operation order, strided access)."""
    for i in range(m):
        mu[i, r] = 0.0
    for j in range(d):
        nu[j, r] = 0.0
    for t in range(n):
        for i in range(m):
            mu[i, r] += u_ring[r, t, i]
        for j in range(d):
            nu[j, r] += label_ring[r, t, j]
    for i in range(m):
        mu[i, r] /= n
    for j in range(d):
        nu[j, r] /= n
    for i in range(m):
        for j in range(m):
            cuu[i, j, r] = 0.0
        for j in range(d):
            cul[i, j, r] = 0.0
    acc = 0.0
    for t in range(n):
        for i in range(m):
            dx[i, r] = u_ring[r, t, i] - mu[i, r]
        for j in range(d):
            e = label_ring[r, t, j] - nu[j, r]
            dy[j, r] = e
            acc += e * e
        for i in range(m):
            dxi = dx[i, r]
            for j in range(i + 1):
                cuu[i, j, r] += dxi * dx[j, r]
            for j in range(d):
                cul[i, j, r] += dxi * dy[j, r]
    sll[r] = acc
    churn_u[r] = 0.0
    churn_l[r] = 0.0


@njit(**_OPTS)
def _rank_one(r0, r1, coef, inv, x_in, y_in, mu, nu, cuu, cul, sll, churn_u, churn_l, dx, dy,
              sign, m, d):
    """Centered rank-one add (sign +1) or removal (sign -1) with per-robot coefficients."""
    nr = r1 - r0
    c = coef[r0:r1]
    iv = inv[r0:r1]
    cu = churn_u[r0:r1]
    cl = churn_l[r0:r1]
    sl = sll[r0:r1]
    for i in range(m):
        xi, mi, di = x_in[i, r0:r1], mu[i, r0:r1], dx[i, r0:r1]
        for r in range(nr):
            e = xi[r] - mi[r]
            di[r] = e
            if sign > 0:
                mi[r] += e * iv[r]
            else:
                mi[r] -= e * iv[r]
            cu[r] += c[r] * e * e
    for j in range(d):
        yj, nj, dj = y_in[j, r0:r1], nu[j, r0:r1], dy[j, r0:r1]
        for r in range(nr):
            e = yj[r] - nj[r]
            dj[r] = e
            if sign > 0:
                nj[r] += e * iv[r]
            else:
                nj[r] -= e * iv[r]
            e = c[r] * e * e
            cl[r] += e
            if sign > 0:
                sl[r] += e
            else:
                sl[r] -= e
    for i in range(m):
        di = dx[i, r0:r1]
        for j in range(i + 1):
            cij, dj = cuu[i, j, r0:r1], dx[j, r0:r1]
            if sign > 0:
                for r in range(nr):
                    cij[r] += c[r] * di[r] * dj[r]
            else:
                for r in range(nr):
                    cij[r] -= c[r] * di[r] * dj[r]
        for j in range(d):
            xij, ej = cul[i, j, r0:r1], dy[j, r0:r1]
            if sign > 0:
                for r in range(nr):
                    xij[r] += c[r] * di[r] * ej[r]
            else:
                for r in range(nr):
                    xij[r] -= c[r] * di[r] * ej[r]


@njit(**_OPTS)
def _solve_rows(r0, r1, mu, nu, cuu, cul, weight, bias, gram, rhs, dinv, bias_work, n_eff, tol,
                solve, m, d, ridge, lb, rtol):
    """``_kernels._solve`` for robots r0..r1, publishing only where ``solve`` is set."""
    nr = r1 - r0
    ne = n_eff[r0:r1]
    tl = tol[r0:r1]
    for r in range(nr):
        tl[r] = 0.0
    for i in range(m):
        mi = mu[i, r0:r1]
        for j in range(i + 1):
            gij, cij, mj = gram[i, j, r0:r1], cuu[i, j, r0:r1], mu[j, r0:r1]
            for r in range(nr):
                cb = ne[r] * lb / (ne[r] + lb)
                gij[r] = cij[r] + (cb * mi[r]) * mj[r]
        gii = gram[i, i, r0:r1]
        for r in range(nr):
            gii[r] += ridge
            if gii[r] > tl[r]:
                tl[r] = gii[r]
        for j in range(d):
            zij, xij, nj = rhs[i, j, r0:r1], cul[i, j, r0:r1], nu[j, r0:r1]
            for r in range(nr):
                cb = ne[r] * lb / (ne[r] + lb)
                zij[r] = xij[r] + (cb * mi[r]) * nj[r]
    for r in range(nr):
        tl[r] *= rtol
    for i in range(m):
        for j in range(i):
            gij, dj = gram[i, j, r0:r1], dinv[j, r0:r1]
            for q in range(j):
                giq, gjq = gram[i, q, r0:r1], gram[j, q, r0:r1]
                for r in range(nr):
                    gij[r] -= giq[r] * gjq[r]
            for r in range(nr):
                gij[r] *= dj[r]
        gii, di = gram[i, i, r0:r1], dinv[i, r0:r1]
        for q in range(i):
            giq = gram[i, q, r0:r1]
            for r in range(nr):
                gii[r] -= giq[r] * giq[r]
        for r in range(nr):
            a = gii[r]
            if not a > tl[r]:
                a = tl[r]
            lii = np.sqrt(a)
            gii[r] = lii
            di[r] = 1.0 / lii
    for i in range(m):
        di = dinv[i, r0:r1]
        for c in range(d):
            zic = rhs[i, c, r0:r1]
            for q in range(i):
                giq, zqc = gram[i, q, r0:r1], rhs[q, c, r0:r1]
                for r in range(nr):
                    zic[r] -= giq[r] * zqc[r]
            for r in range(nr):
                zic[r] *= di[r]
    for c in range(d):
        bw, nc = bias_work[c, r0:r1], nu[c, r0:r1]
        for r in range(nr):
            bw[r] = nc[r]
    for i in range(m - 1, -1, -1):
        di, mi = dinv[i, r0:r1], mu[i, r0:r1]
        for c in range(d):
            zic = rhs[i, c, r0:r1]
            for q in range(i + 1, m):
                gqi, zqc = gram[q, i, r0:r1], rhs[q, c, r0:r1]
                for r in range(nr):
                    zic[r] -= gqi[r] * zqc[r]
            bw = bias_work[c, r0:r1]
            for r in range(nr):
                z = zic[r] * di[r]
                zic[r] = z
                bw[r] -= z * mi[r]
    sv = solve[r0:r1]
    for c in range(d):
        bw, bc = bias_work[c, r0:r1], bias[c, r0:r1]
        for r in range(nr):
            shrink = ne[r] / (ne[r] + lb)
            if sv[r]:
                bc[r] = bw[r] * shrink
        for i in range(m):
            wci, zic = weight[c, i, r0:r1], rhs[i, c, r0:r1]
            for r in range(nr):
                if sv[r]:
                    wci[r] = zic[r]


@njit(**_OPTS)
def _chunk_step(r0, r1, u, y, active, accepted, state, work, m, d, k, min_samples,
                rebuild_every, ridge, lb, ratio, rtol):
    (u_ring, label_ring, mu, nu, cuu, cul, sll, churn_u, churn_l, weight, bias,
     n, head, since, rejected, rebuilds) = state
    (x_old, x_new, dx, dinv, y_old, y_new, dy, bias_work, gram, rhs,
     c_rem, i_rem, c_add, i_add, n_eff, tol, solve) = work
    any_solve = False
    # per robot: accept or refuse, coefficients, old and new samples, ring-buffer write
    for r in range(r0, r1):
        ok = False
        if active[r]:
            ok = _sane_row(u[r]) and _sane_row(y[r])
            if not ok:
                rejected[r] += 1
        accepted[r] = ok
        nn, h = n[r], head[r]
        if ok and nn == k:
            c_rem[r] = nn / (nn - 1.0)
            i_rem[r] = 1.0 / (nn - 1.0)
            for i in range(m):
                x_old[i, r] = u_ring[r, h, i]
            for j in range(d):
                y_old[j, r] = label_ring[r, h, j]
            nn -= 1
        else:
            c_rem[r] = 0.0
            i_rem[r] = 0.0
            for i in range(m):
                x_old[i, r] = mu[i, r]
            for j in range(d):
                y_old[j, r] = nu[j, r]
        if ok:
            c_add[r] = nn / (nn + 1.0)
            i_add[r] = 1.0 / (nn + 1.0)
            for i in range(m):
                x_new[i, r] = u[r, i]
                u_ring[r, h, i] = u[r, i]
            for j in range(d):
                y_new[j, r] = y[r, j]
                label_ring[r, h, j] = y[r, j]
        else:
            c_add[r] = 0.0
            i_add[r] = 0.0
    _rank_one(r0, r1, c_rem, i_rem, x_old, y_old, mu, nu, cuu, cul, sll, churn_u, churn_l,
              dx, dy, -1, m, d)
    # new samples of refused robots are their current means: a zero update
    for r in range(r0, r1):
        if not accepted[r]:
            for i in range(m):
                x_new[i, r] = mu[i, r]
            for j in range(d):
                y_new[j, r] = nu[j, r]
    _rank_one(r0, r1, c_add, i_add, x_new, y_new, mu, nu, cuu, cul, sll, churn_u, churn_l,
              dx, dy, 1, m, d)
    # per robot: counters, exact rebuild when due, whether to solve
    for r in range(r0, r1):
        solve[r] = 0
        n_eff[r] = max(n[r], 1)
        if not accepted[r]:
            continue
        nn = n[r]
        if nn < k:
            nn += 1
        n[r] = nn
        head[r] = head[r] + 1 if head[r] + 1 < k else 0
        since[r] += 1
        trace_u = 0.0
        for i in range(m):
            trace_u += cuu[i, i, r]
        if (since[r] >= rebuild_every or churn_u[r] > ratio * trace_u
                or churn_l[r] > ratio * sll[r]):
            _rebuild_robot(r, u_ring, label_ring, mu, nu, cuu, cul, sll, churn_u, churn_l,
                           dx, dy, nn, m, d)
            since[r] = 0
            rebuilds[r] += 1
        if nn >= min_samples:
            solve[r] = 1
            any_solve = True
        n_eff[r] = nn
    if any_solve:
        _solve_rows(r0, r1, mu, nu, cuu, cul, weight, bias, gram, rhs, dinv, bias_work, n_eff,
                    tol, solve, m, d, ridge, lb, rtol)


@njit(cache=True, parallel=True)
def _rows_step(u, y, active, accepted, state, work, m, d, k, min_samples, rebuild_every,
               ridge, lb, ratio, rtol, chunk):
    n_robots = u.shape[0]
    n_chunks = (n_robots + chunk - 1) // chunk
    for c in prange(n_chunks):
        r0 = c * chunk
        r1 = min(n_robots, r0 + chunk)
        _chunk_step(r0, r1, u, y, active, accepted, state, work, m, d, k, min_samples,
                    rebuild_every, ridge, lb, ratio, rtol)


@functools.lru_cache(maxsize=None)
def rows_kernel(m: int, d: int):
    """``step(u, y, active, accepted, state, work, k, min_samples, rebuild_every, ridge, lb,
    ratio, rtol, chunk)`` compiled for sizes m, d (closure constants, as ``window_kernel``)."""
    m, d = int(m), int(d)

    def step(u, y, active, accepted, state, work, k, min_samples, rebuild_every, ridge, lb,
             ratio, rtol, chunk):
        _rows_step(u, y, active, accepted, state, work, m, d, k, min_samples, rebuild_every,
                   ridge, lb, ratio, rtol, chunk)

    return njit(cache=True)(step)
