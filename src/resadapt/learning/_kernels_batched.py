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

_OPTS = {"cache": True, "_nrt": False, "error_model": "numpy"}

# Arrays of the state and workspace tuples, in order, with their shapes (N robots last).
STATE_FIELDS = {
    "u_ring": "kmN", "label_ring": "kdN",
    "mu": "mN", "nu": "dN", "cuu": "mmN", "cul": "mdN",
    "sll": "N", "churn_u": "N", "churn_l": "N",
    "weight": "dmN", "bias": "dN",
    "n": "iN", "head": "iN", "since": "iN", "rejected": "iN", "rebuilds": "iN",
}
WORK_FIELDS = {
    "x_old": "mN", "x_new": "mN", "dx_old": "mN", "dx_new": "mN",
    "cdx_old": "mN", "cdx_new": "mN", "dinv": "mN",
    "y_old": "dN", "y_new": "dN", "dy_old": "dN", "dy_new": "dN", "cdy": "dN",
    "bias_work": "dN",
    "gram": "mmN", "rhs": "mdN",
    "c_rem": "N", "i_rem": "N", "c_add": "N", "i_add": "N", "n_eff": "N", "tol": "N",
    "cb": "N", "shrink": "N", "trace": "N", "zero": "N",
    "ok": "iN", "full": "iN", "solve": "iN",
}


def allocate(n: int, m: int, d: int, k: int, fields: dict) -> tuple:
    """Zeroed arrays for ``fields`` (shape codes: k m d N, a leading i = int64)."""
    sizes = {"k": k, "m": m, "d": d, "N": n}
    out = []
    for code in fields.values():
        dtype = np.int64 if code.startswith("i") else np.float64
        out.append(np.zeros(tuple(sizes[c] for c in code.lstrip("i")), dtype=dtype))
    return tuple(out)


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
            mu[i, r] += u_ring[t, i, r]
        for j in range(d):
            nu[j, r] += label_ring[t, j, r]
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
            dx[i, r] = u_ring[t, i, r] - mu[i, r]
        for j in range(d):
            e = label_ring[t, j, r] - nu[j, r]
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


# Inner loops run over robots and are vectorized by LLVM only if they touch few arrays (it
# guards each pair of possibly-overlapping arrays with a runtime check, at most 8 per loop):
# hence three products per pass and one written array per loop.


@njit(inline="always", **_OPTS)
def _pass(out, src, a0, b0, a1, b1, a2, b2, nr):
    """out = src - a0 b0 - a1 b1 - a2 b2, subtracting in that order, per robot.

    Unused terms are zero rows: subtracting +0 leaves every value, hence the rounding of the
    single-robot kernel's one-term-at-a-time loop, unchanged.
    """
    for r in range(nr):
        out[r] = ((src[r] - a0[r] * b0[r]) - a1[r] * b1[r]) - a2[r] * b2[r]


@njit(inline="always", **_OPTS)
def _pass_scaled(out, src, a0, b0, a1, b1, a2, b2, scale, nr):
    """``_pass`` followed by a per-robot scale."""
    for r in range(nr):
        out[r] = (((src[r] - a0[r] * b0[r]) - a1[r] * b1[r]) - a2[r] * b2[r]) * scale[r]


@njit(**_OPTS)
def _solve_rows(r0, r1, mu, nu, cuu, cul, weight, bias, gram, rhs, dinv, bias_work, zero,
                n_eff, tol, cbias, shrink, solve, m, d, ridge, lb, rtol):
    """``_kernels._solve`` for robots r0..r1, publishing only where ``solve`` is set.

    Every sum of products runs in the same order as in the single-robot kernel (q = 0, 1, ...),
    three terms per pass over the robots, the scaling fused into the last pass.
    """
    nr = r1 - r0
    ne, tl, cbr, sh = n_eff[r0:r1], tol[r0:r1], cbias[r0:r1], shrink[r0:r1]
    z0 = zero[r0:r1]
    sv = solve[r0:r1]
    for r in range(nr):
        tl[r] = 0.0
    for r in range(nr):
        cbr[r] = ne[r] * lb / (ne[r] + lb)
    for r in range(nr):
        sh[r] = ne[r] / (ne[r] + lb)
    for i in range(m):
        cii, mi, gii = cuu[i, i, r0:r1], mu[i, r0:r1], gram[i, i, r0:r1]
        for r in range(nr):
            gii[r] = (cii[r] + (cbr[r] * mi[r]) * mi[r]) + ridge
        for r in range(nr):
            tl[r] = gii[r] if gii[r] > tl[r] else tl[r]
    for r in range(nr):
        tl[r] *= rtol
    if lb > 0.0:  # the c mu mu' and c mu nu' terms (exactly zero without bias regularization)
        for i in range(m):
            mi = mu[i, r0:r1]
            for j in range(i):
                gij, cij, mj = gram[i, j, r0:r1], cuu[i, j, r0:r1], mu[j, r0:r1]
                for r in range(nr):
                    gij[r] = cij[r] + (cbr[r] * mi[r]) * mj[r]
            for c in range(d):
                zic, xic, nc = rhs[i, c, r0:r1], cul[i, c, r0:r1], nu[c, r0:r1]
                for r in range(nr):
                    zic[r] = xic[r] + (cbr[r] * mi[r]) * nc[r]
    # Cholesky, row by row
    for i in range(m):
        for j in range(i):
            out = gram[i, j, r0:r1]
            src = out if lb > 0.0 else cuu[i, j, r0:r1]
            q = 0
            while True:
                cnt = min(3, j - q)
                a0 = gram[i, q, r0:r1] if cnt > 0 else z0
                b0 = gram[j, q, r0:r1] if cnt > 0 else z0
                a1 = gram[i, q + 1, r0:r1] if cnt > 1 else z0
                b1 = gram[j, q + 1, r0:r1] if cnt > 1 else z0
                a2 = gram[i, q + 2, r0:r1] if cnt > 2 else z0
                b2 = gram[j, q + 2, r0:r1] if cnt > 2 else z0
                if q + cnt >= j:
                    _pass_scaled(out, src, a0, b0, a1, b1, a2, b2, dinv[j, r0:r1], nr)
                    break
                _pass(out, src, a0, b0, a1, b1, a2, b2, nr)
                src = out
                q += cnt
        out = gram[i, i, r0:r1]
        q = 0
        while q < i:
            cnt = min(3, i - q)
            a0 = gram[i, q, r0:r1]
            a1 = gram[i, q + 1, r0:r1] if cnt > 1 else z0
            a2 = gram[i, q + 2, r0:r1] if cnt > 2 else z0
            _pass(out, out, a0, a0, a1, a1, a2, a2, nr)
            q += cnt
        for r in range(nr):
            out[r] = out[r] if out[r] > tl[r] else tl[r]
        for r in range(nr):
            out[r] = np.sqrt(out[r])
        di = dinv[i, r0:r1]
        for r in range(nr):
            di[r] = 1.0 / out[r]
    # forward substitution
    for i in range(m):
        di = dinv[i, r0:r1]
        for c in range(d):
            out = rhs[i, c, r0:r1]
            src = out if lb > 0.0 else cul[i, c, r0:r1]
            q = 0
            while True:
                cnt = min(3, i - q)
                a0 = gram[i, q, r0:r1] if cnt > 0 else z0
                b0 = rhs[q, c, r0:r1] if cnt > 0 else z0
                a1 = gram[i, q + 1, r0:r1] if cnt > 1 else z0
                b1 = rhs[q + 1, c, r0:r1] if cnt > 1 else z0
                a2 = gram[i, q + 2, r0:r1] if cnt > 2 else z0
                b2 = rhs[q + 2, c, r0:r1] if cnt > 2 else z0
                if q + cnt >= i:
                    _pass_scaled(out, src, a0, b0, a1, b1, a2, b2, di, nr)
                    break
                _pass(out, src, a0, b0, a1, b1, a2, b2, nr)
                src = out
                q += cnt
    # back substitution, then the bias b = shrink (nu - W mu) and the published weight
    for i in range(m - 1, -1, -1):
        di = dinv[i, r0:r1]
        for c in range(d):
            out = rhs[i, c, r0:r1]
            q = i + 1
            while True:
                cnt = min(3, m - q)
                a0 = gram[q, i, r0:r1] if cnt > 0 else z0
                b0 = rhs[q, c, r0:r1] if cnt > 0 else z0
                a1 = gram[q + 1, i, r0:r1] if cnt > 1 else z0
                b1 = rhs[q + 1, c, r0:r1] if cnt > 1 else z0
                a2 = gram[q + 2, i, r0:r1] if cnt > 2 else z0
                b2 = rhs[q + 2, c, r0:r1] if cnt > 2 else z0
                if q + cnt >= m:
                    _pass_scaled(out, out, a0, b0, a1, b1, a2, b2, di, nr)
                    break
                _pass(out, out, a0, b0, a1, b1, a2, b2, nr)
                q += cnt
    for c in range(d):
        bw, nc = bias_work[c, r0:r1], nu[c, r0:r1]
        for r in range(nr):
            bw[r] = nc[r]
        for i in range(m - 1, -1, -1):
            zic, mi, wci = rhs[i, c, r0:r1], mu[i, r0:r1], weight[c, i, r0:r1]
            for r in range(nr):
                z = zic[r]
                bw[r] -= z * mi[r]
                wci[r] = z if sv[r] else wci[r]
        bc = bias[c, r0:r1]
        for r in range(nr):
            bc[r] = bw[r] * sh[r] if sv[r] else bc[r]


@njit(**_OPTS)
def _means(r0, r1, x_in, mu, dev, cdev, coef, inv, churn, scatter, sign, n_rows):
    """Welford mean step for each row: dev = x - mu, mu += sign dev inv, cdev = coef dev.

    ``churn`` += coef dev^2 row after row; ``scatter`` (the label scatter trace; empty for the
    inputs) gets the same terms with ``sign``.
    """
    nr = r1 - r0
    c, iv, ch = coef[r0:r1], inv[r0:r1], churn[r0:r1]
    for i in range(n_rows):
        xi, mi, di, ci = x_in[i, r0:r1], mu[i, r0:r1], dev[i, r0:r1], cdev[i, r0:r1]
        if sign > 0:
            for r in range(nr):
                e = xi[r] - mi[r]
                di[r] = e
                mi[r] += e * iv[r]
        else:
            for r in range(nr):
                e = xi[r] - mi[r]
                di[r] = e
                mi[r] -= e * iv[r]
        for r in range(nr):
            ce = c[r] * di[r]
            ci[r] = ce
            ch[r] += ce * di[r]
        if scatter.shape[0] > 0:
            sl = scatter[r0:r1]
            if sign > 0:
                for r in range(nr):
                    sl[r] += ci[r] * di[r]
            else:
                for r in range(nr):
                    sl[r] -= ci[r] * di[r]


@njit(**_OPTS)
def _intake_any(r0, r1, u, y, active, accepted, u_ring, label_ring, mu, nu, n, head, rejected,
                x_old, x_new, y_old, y_new, c_rem, i_rem, c_add, i_add, ok, m, d, k):
    """Per-robot intake (any ring positions): accept, coefficients, samples, ring write."""
    for r in range(r0, r1):
        good = False
        if active[r]:
            good = _sane_row(u[r]) and _sane_row(y[r])
            if not good:
                rejected[r] += 1
        accepted[r] = good
        ok[r] = good
        nn, h = n[r], head[r]
        if good and nn == k:
            c_rem[r] = nn / (nn - 1.0)
            i_rem[r] = 1.0 / (nn - 1.0)
            for i in range(m):
                x_old[i, r] = u_ring[h, i, r]
            for j in range(d):
                y_old[j, r] = label_ring[h, j, r]
            nn -= 1
        else:
            c_rem[r] = 0.0
            i_rem[r] = 0.0
            for i in range(m):
                x_old[i, r] = mu[i, r]
            for j in range(d):
                y_old[j, r] = nu[j, r]
        if good:
            c_add[r] = nn / (nn + 1.0)
            i_add[r] = 1.0 / (nn + 1.0)
            for i in range(m):
                v = u[r, i]
                x_new[i, r] = v
                u_ring[h, i, r] = v
            for j in range(d):
                v = y[r, j]
                y_new[j, r] = v
                label_ring[h, j, r] = v
        else:
            c_add[r] = 0.0
            i_add[r] = 0.0
            for i in range(m):
                x_new[i, r] = mu[i, r]
            for j in range(d):
                y_new[j, r] = nu[j, r]


@njit(**_OPTS)
def _intake_lockstep(r0, r1, u, y, active, accepted, u_ring, label_ring, mu, nu, n, rejected,
                     x_old, x_new, y_old, y_new, c_rem, i_rem, c_add, i_add, ok, full, h,
                     m, d, k):
    """``_intake_any`` when every robot of the chunk writes ring slot h: vectorized."""
    nr = r1 - r0
    okr, fl = ok[r0:r1], full[r0:r1]
    for r in range(nr):
        okr[r] = 1 if active[r0 + r] else 0
    for i in range(m):
        xn = x_new[i, r0:r1]
        for r in range(nr):
            v = u[r0 + r, i]
            xn[r] = v
            if not abs(v) <= MAX_ABS:
                okr[r] = 0
    for j in range(d):
        yn = y_new[j, r0:r1]
        for r in range(nr):
            v = y[r0 + r, j]
            yn[r] = v
            if not abs(v) <= MAX_ABS:
                okr[r] = 0
    cr, ir, ca, ia = c_rem[r0:r1], i_rem[r0:r1], c_add[r0:r1], i_add[r0:r1]
    for r in range(nr):
        good = okr[r] != 0
        accepted[r0 + r] = good
        if active[r0 + r] and not good:
            rejected[r0 + r] += 1
        nn = n[r0 + r]
        f = good and nn == k
        fl[r] = 1 if f else 0
        cr[r] = nn / (nn - 1.0) if f else 0.0
        ir[r] = 1.0 / (nn - 1.0) if f else 0.0
        if f:
            nn -= 1
        ca[r] = nn / (nn + 1.0) if good else 0.0
        ia[r] = 1.0 / (nn + 1.0) if good else 0.0
    for i in range(m):
        xo, xn, mi, ring = x_old[i, r0:r1], x_new[i, r0:r1], mu[i, r0:r1], u_ring[h, i, r0:r1]
        for r in range(nr):
            xo[r] = ring[r] if fl[r] else mi[r]
        for r in range(nr):
            ring[r] = xn[r] if okr[r] else ring[r]
        for r in range(nr):
            xn[r] = xn[r] if okr[r] else mi[r]
    for j in range(d):
        yo, yn, nj, ring = y_old[j, r0:r1], y_new[j, r0:r1], nu[j, r0:r1], label_ring[h, j, r0:r1]
        for r in range(nr):
            yo[r] = ring[r] if fl[r] else nj[r]
        for r in range(nr):
            ring[r] = yn[r] if okr[r] else ring[r]
        for r in range(nr):
            yn[r] = yn[r] if okr[r] else nj[r]


@njit(**_OPTS)
def _chunk_step(r0, r1, u, y, active, accepted, state, work, m, d, k, min_samples,
                rebuild_every, ridge, lb, ratio, rtol):
    (u_ring, label_ring, mu, nu, cuu, cul, sll, churn_u, churn_l, weight, bias,
     n, head, since, rejected, rebuilds) = state
    (x_old, x_new, dx_old, dx_new, cdx_old, cdx_new, dinv,
     y_old, y_new, dy_old, dy_new, cdy, bias_work, gram, rhs,
     c_rem, i_rem, c_add, i_add, n_eff, tol, cbias, shrink, trace, zero, ok, full,
     solve) = work
    nr = r1 - r0
    # per robot: accept or refuse, coefficients, old and new samples, ring-buffer write.
    # Refused robots (and robots whose window is not full) get coefficient 0 and a sample
    # equal to their mean, i.e. an exact no-op below.
    h0 = head[r0]
    lockstep = True
    for r in range(r0, r1):
        if head[r] != h0:
            lockstep = False
    if lockstep:
        _intake_lockstep(r0, r1, u, y, active, accepted, u_ring, label_ring, mu, nu, n,
                         rejected, x_old, x_new, y_old, y_new, c_rem, i_rem, c_add, i_add,
                         ok, full, h0, m, d, k)
    else:
        _intake_any(r0, r1, u, y, active, accepted, u_ring, label_ring, mu, nu, n, head,
                    rejected, x_old, x_new, y_old, y_new, c_rem, i_rem, c_add, i_add, ok,
                    m, d, k)
    none = sll[0:0]
    # removal, then addition, exactly as in the single-robot kernel
    _means(r0, r1, x_old, mu, dx_old, cdx_old, c_rem, i_rem, churn_u, none, -1, m)
    _means(r0, r1, y_old, nu, dy_old, cdy, c_rem, i_rem, churn_l, sll, -1, d)
    _means(r0, r1, x_new, mu, dx_new, cdx_new, c_add, i_add, churn_u, none, 1, m)
    _means(r0, r1, y_new, nu, dy_new, cdy, c_add, i_add, churn_l, sll, 1, d)
    for i in range(m):
        co, cn = cdx_old[i, r0:r1], cdx_new[i, r0:r1]
        for j in range(i + 1):
            cij, do_, dn = cuu[i, j, r0:r1], dx_old[j, r0:r1], dx_new[j, r0:r1]
            for r in range(nr):
                cij[r] = (cij[r] - co[r] * do_[r]) + cn[r] * dn[r]
        for j in range(d):
            xij, eo, en = cul[i, j, r0:r1], dy_old[j, r0:r1], dy_new[j, r0:r1]
            for r in range(nr):
                xij[r] = (xij[r] - co[r] * eo[r]) + cn[r] * en[r]
    tr = trace[r0:r1]
    for r in range(nr):
        tr[r] = 0.0
    for i in range(m):
        cii = cuu[i, i, r0:r1]
        for r in range(nr):
            tr[r] += cii[r]
    # per robot: counters, exact rebuild when due, whether to solve
    any_solve = False
    for r in range(r0, r1):
        solve[r] = 0
        n_eff[r] = max(n[r], 1)
        if not ok[r]:
            continue
        nn = n[r]
        if nn < k:
            nn += 1
        n[r] = nn
        head[r] = head[r] + 1 if head[r] + 1 < k else 0
        since[r] += 1
        if (since[r] >= rebuild_every or churn_u[r] > ratio * trace[r]
                or churn_l[r] > ratio * sll[r]):
            _rebuild_robot(r, u_ring, label_ring, mu, nu, cuu, cul, sll, churn_u, churn_l,
                           dx_old, dy_old, nn, m, d)
            since[r] = 0
            rebuilds[r] += 1
        if nn >= min_samples:
            solve[r] = 1
            any_solve = True
        n_eff[r] = nn
    if any_solve:
        _solve_rows(r0, r1, mu, nu, cuu, cul, weight, bias, gram, rhs, dinv, bias_work, zero,
                    n_eff, tol, cbias, shrink, solve, m, d, ridge, lb, rtol)


@njit(cache=True, parallel=True, error_model="numpy")
def _rows_step_parallel(u, y, active, accepted, state, work, m, d, k, min_samples,
                        rebuild_every, ridge, lb, ratio, rtol, chunk):
    n_robots = u.shape[0]
    n_chunks = (n_robots + chunk - 1) // chunk
    for c in prange(n_chunks):
        r0 = c * chunk
        r1 = min(n_robots, r0 + chunk)
        _chunk_step(r0, r1, u, y, active, accepted, state, work, m, d, k, min_samples,
                    rebuild_every, ridge, lb, ratio, rtol)


@njit(**_OPTS)
def _rows_step_serial(u, y, active, accepted, state, work, m, d, k, min_samples,
                      rebuild_every, ridge, lb, ratio, rtol, chunk):
    n_robots = u.shape[0]
    for r0 in range(0, n_robots, chunk):
        _chunk_step(r0, min(n_robots, r0 + chunk), u, y, active, accepted, state, work, m, d,
                    k, min_samples, rebuild_every, ridge, lb, ratio, rtol)


@functools.cache
def rows_kernel(m: int, d: int, parallel: bool = True):
    """``step(u, y, active, accepted, state, work, k, min_samples, rebuild_every, ridge, lb,
    ratio, rtol, chunk)`` compiled for sizes m, d (closure constants, as ``window_kernel``);
    chunks of robots in numba's threads if ``parallel``."""
    m, d = int(m), int(d)
    driver = _rows_step_parallel if parallel else _rows_step_serial

    def step(u, y, active, accepted, state, work, k, min_samples, rebuild_every, ridge, lb,
             ratio, rtol, chunk):
        driver(u, y, active, accepted, state, work, m, d, k, min_samples, rebuild_every,
               ridge, lb, ratio, rtol, chunk)

    return njit(cache=True)(step)
