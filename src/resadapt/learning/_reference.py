"""Pure-numpy backends: the readable reference the compiled kernels are tested against.

Same algorithms and the same flat state as ``_kernels`` (see ``_layout``), written with numpy
array operations instead of scalar loops. Used when numba is missing or ``backend="numpy"``.
"""

from __future__ import annotations

import numpy as np

from resadapt.learning._layout import (
    F_CHURN_RATIO,
    F_PIVOT_RTOL,
    F_RIDGE,
    F_RIDGE_BIAS,
    MAX_ABS,
    O_B,
    O_C,
    O_L,
    O_MU,
    O_NU,
    O_SC,
    O_U,
    O_W,
    O_X,
    R_CAPPED,
    R_D,
    R_M,
    R_MIN,
    R_N,
    R_REJECTED,
    RF_FORGETTING,
    RF_TRACE_CAP,
    RO_B,
    RO_P,
    RO_T,
    RO_W,
    S_D,
    S_HEAD,
    S_K,
    S_M,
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


def _block(f, s, index, *shape):
    off = int(s[index])
    return f[off:off + int(np.prod(shape))].reshape(shape)


def _sane(x) -> bool:
    return bool(np.all(np.abs(x) <= MAX_ABS))  # False for nan and inf


def window_views(f, s):
    """Named views of the window learner's state blocks."""
    m, d, k = int(s[S_M]), int(s[S_D]), int(s[S_K])
    return {
        "u": _block(f, s, O_U, k, m), "label": _block(f, s, O_L, k, d),
        "mu": _block(f, s, O_MU, m), "nu": _block(f, s, O_NU, d),
        "cuu": _block(f, s, O_C, m, m), "cul": _block(f, s, O_X, m, d),
        "scalars": _block(f, s, O_SC, 3),
        "weight": _block(f, s, O_W, d, m), "bias": _block(f, s, O_B, d),
    }


def window_rebuild(f, s):
    """Exact two-pass means and centered scatters of the samples in the ring buffer."""
    v = window_views(f, s)
    n = int(s[S_N])
    u, y = v["u"][:n], v["label"][:n]
    mu = u.sum(axis=0) / n
    nu = y.sum(axis=0) / n
    du, dy = u - mu, y - nu
    v["mu"][:] = mu
    v["nu"][:] = nu
    v["cuu"][:] = np.tril(du.T @ du)
    v["cul"][:] = du.T @ dy
    v["scalars"][:] = (np.sum(dy * dy), 0.0, 0.0)
    s[S_SINCE] = 0
    s[S_REBUILDS] += 1


def window_solve(f, s):
    """Ridge solution (see ``SlidingWindowRidge``) into the published weight and bias."""
    v = window_views(f, s)
    n = int(s[S_N])
    ridge, lb = f[F_RIDGE], f[F_RIDGE_BIAS]
    cb = n * lb / (n + lb)
    mu, nu = v["mu"], v["nu"]
    cuu = np.tril(v["cuu"])
    g = cuu + np.tril(cuu, -1).T + cb * np.outer(mu, mu) + ridge * np.eye(mu.shape[0])
    rhs = v["cul"] + cb * np.outer(mu, nu)
    tol = f[F_PIVOT_RTOL] * np.max(np.diag(g))
    try:
        chol = np.linalg.cholesky(g)
        sol = np.linalg.solve(chol.T, np.linalg.solve(chol, rhs))
    except np.linalg.LinAlgError:  # numerically singular: floor the spectrum like the kernel
        evals, evecs = np.linalg.eigh(g)
        sol = evecs @ ((evecs.T @ rhs) / np.maximum(evals, tol)[:, None])
    v["weight"][:] = sol.T
    v["bias"][:] = n / (n + lb) * (nu - sol.T @ mu)


def window_learn(u, y, f, s) -> int:
    """One sliding-window step on numpy arrays; same contract as the compiled kernel:
    1 accepted, 0 refused (non-finite), -1 wrong shape."""
    if np.shape(u) != (int(s[S_M]),) or np.shape(y) != (int(s[S_D]),):
        return -1
    u, y = np.asarray(u, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if not (_sane(u) and _sane(y)):
        s[S_REJECTED] += 1
        return 0
    v = window_views(f, s)
    mu, nu, cuu, cul, sc = v["mu"], v["nu"], v["cuu"], v["cul"], v["scalars"]
    k = int(s[S_K])
    n, h = int(s[S_N]), int(s[S_HEAD])
    churn_u = churn_l = 0.0
    low = np.tril(np.ones_like(cuu, dtype=bool))
    if n == k:
        c = n / (n - 1.0)
        dx = v["u"][h] - mu
        dy = v["label"][h] - nu
        mu -= dx / (n - 1.0)
        nu -= dy / (n - 1.0)
        cuu -= np.where(low, np.outer(c * dx, dx), 0.0)
        cul -= np.outer(c * dx, dy)
        churn_u, churn_l = c * (dx @ dx), c * (dy @ dy)
        sc[SC_SLL] -= churn_l
        n -= 1
    c = n / (n + 1.0)
    v["u"][h] = u
    v["label"][h] = y
    dx, dy = u - mu, y - nu
    mu += dx / (n + 1.0)
    nu += dy / (n + 1.0)
    cuu += np.where(low, np.outer(c * dx, dx), 0.0)
    cul += np.outer(c * dx, dy)
    add_l = c * (dy @ dy)
    sc[SC_SLL] += add_l
    sc[SC_CHURN_U] += churn_u + c * (dx @ dx)
    sc[SC_CHURN_L] += churn_l + add_l
    s[S_N], s[S_HEAD] = n + 1, (h + 1) % k
    s[S_SINCE] += 1
    ratio = f[F_CHURN_RATIO]
    if (s[S_SINCE] >= s[S_REBUILD_EVERY] or sc[SC_CHURN_U] > ratio * np.trace(cuu)
            or sc[SC_CHURN_L] > ratio * sc[SC_SLL]):
        window_rebuild(f, s)
    if s[S_N] >= s[S_MIN]:
        window_solve(f, s)
    return 1


def rls_learn(u, y, f, s) -> int:
    """One exponentially forgetting RLS step on numpy arrays (see ``RecursiveLeastSquares``)."""
    m, d = int(s[R_M]), int(s[R_D])
    if np.shape(u) != (m,) or np.shape(y) != (d,):
        return -1
    u, y = np.asarray(u, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if not (_sane(u) and _sane(y)):
        s[R_REJECTED] += 1
        return 0
    p = m + 1
    P = _block(f, s, RO_P, p, p)
    theta = _block(f, s, RO_T, p, d)
    beta = f[RF_FORGETTING]
    z = np.append(u, 1.0)
    pz = P @ z
    denom = beta + z @ pz
    theta += np.outer(pz / denom, y - theta.T @ z)
    new_p = P - np.outer(pz / denom, pz)
    scale = 1.0 / beta
    if np.trace(new_p) * scale > f[RF_TRACE_CAP]:
        scale = 1.0
        s[R_CAPPED] += 1
    new_p = np.tril(new_p * scale)
    P[:] = new_p + np.tril(new_p, -1).T
    s[R_N] += 1
    if s[R_N] >= s[R_MIN]:
        _block(f, s, RO_W, d, m)[:] = theta[:m].T
        _block(f, s, RO_B, d)[:] = theta[m]
    return 1
