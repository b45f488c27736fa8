"""Bezier polynomials for virtual constraints: value and first two derivatives in the phase.

A degree-M Bezier curve with coefficient rows ``alpha`` (n x (M+1)) is

    b(s) = sum_k alpha[:, k] * C(M, k) s^k (1 - s)^(M - k),   s in [0, 1]

``bezier_eval`` evaluates the polynomial (which extends smoothly past [0, 1]) on
[s_min, s_max] and holds it constant outside, with zero derivatives, so y, dy and ydd stay
mutually consistent (y = q - const beyond the ends). Compiled with numba; the pure-numpy
:func:`bezier_reference` is kept for tests.
"""

from __future__ import annotations

from math import comb

import numba
import numpy as np


@numba.njit(cache=True)
def bezier_eval(alpha, s, value, d1, d2, s_min=0.0, s_max=1.0):
    """Write b(s), db/ds, d2b/ds2 (each n) into ``value``, ``d1``, ``d2``; s is clipped."""
    n, m1 = alpha.shape
    deg = m1 - 1
    inside = 1.0
    if s < s_min:
        s = s_min
        inside = 0.0
    elif s > s_max:
        s = s_max
        inside = 0.0
    t = 1.0 - s
    for i in range(n):
        value[i] = 0.0
        d1[i] = 0.0
        d2[i] = 0.0
    # value: degree deg basis
    for k in range(deg + 1):
        c = 1.0
        for j in range(k):
            c = c * (deg - j) / (j + 1)
        w = c * s**k * t ** (deg - k)
        for i in range(n):
            value[i] += alpha[i, k] * w
    # first derivative: deg * sum (a[k+1]-a[k]) B_{k,deg-1}
    for k in range(deg):
        c = 1.0
        for j in range(k):
            c = c * (deg - 1 - j) / (j + 1)
        w = deg * c * s**k * t ** (deg - 1 - k) * inside
        for i in range(n):
            d1[i] += (alpha[i, k + 1] - alpha[i, k]) * w
    # second derivative: deg (deg-1) sum (a[k+2] - 2a[k+1] + a[k]) B_{k,deg-2}
    for k in range(deg - 1):
        c = 1.0
        for j in range(k):
            c = c * (deg - 2 - j) / (j + 1)
        w = deg * (deg - 1) * c * s**k * t ** (deg - 2 - k) * inside
        for i in range(n):
            d2[i] += (alpha[i, k + 2] - 2.0 * alpha[i, k + 1] + alpha[i, k]) * w


def bezier_reference(alpha: np.ndarray, s: float) -> np.ndarray:
    """b(s) in plain numpy (no clipping), for tests."""
    alpha = np.asarray(alpha, float)
    deg = alpha.shape[1] - 1
    basis = np.array([comb(deg, k) * s**k * (1 - s) ** (deg - k) for k in range(deg + 1)])
    return alpha @ basis


def bezier_fit(samples_s: np.ndarray, samples: np.ndarray, degree: int) -> np.ndarray:
    """Least-squares Bezier coefficients (n x (degree+1)) through ``samples`` (len(s) x n)."""
    s = np.asarray(samples_s, float)
    basis = np.stack(
        [comb(degree, k) * s**k * (1 - s) ** (degree - k) for k in range(degree + 1)], axis=1
    )
    coeffs, *_ = np.linalg.lstsq(basis, np.asarray(samples, float), rcond=None)
    return coeffs.T
