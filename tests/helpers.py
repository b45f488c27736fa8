"""Helpers shared by the tests: ``from helpers import batch_ridge, without_timing``.

Importable from every test module because ``conftest.py`` puts this folder on ``sys.path``.
"""

from __future__ import annotations

import numpy as np


def without_timing(summary: dict, *also: str) -> dict:
    """A run summary without its wall-clock ``timing`` (and the keys ``also``), the part that
    must repeat exactly under the same seed and config."""
    return {k: v for k, v in summary.items() if k != "timing" and k not in also}


def batch_ridge(u, y, ridge, regularize_bias=False):
    """argmin_{W,b} sum ||y - W u - b||^2 + ridge ||W||^2 (+ ridge ||b||^2): (W (d,m), b (d,)).

    The batch reference the online learners are held to, solved by SVD-based least squares.
    With the bias free (the default) the optimum is the ridge fit of the centered data,
    b = mean(y) - W mean(u), solved on [U_c; sqrt(ridge) I] (accurate when u carries a large
    offset); with ``regularize_bias``, on the augmented system [Z; sqrt(ridge) I] theta = [Y; 0]
    with Z = [U, 1].
    """
    u, y = np.atleast_2d(u), np.atleast_2d(y)
    n, m = u.shape
    if not regularize_bias:
        u_mean, y_mean = u.mean(axis=0), y.mean(axis=0)
        a = np.vstack([u - u_mean, np.sqrt(ridge) * np.eye(m)])
        rhs = np.vstack([y - y_mean, np.zeros((m, y.shape[1]))])
        w = np.linalg.lstsq(a, rhs, rcond=None)[0].T
        return w, y_mean - w @ u_mean
    z = np.hstack([u, np.ones((n, 1))])
    a = np.vstack([z, np.sqrt(ridge) * np.eye(m + 1)])
    rhs = np.vstack([y, np.zeros((m + 1, y.shape[1]))])
    theta = np.linalg.lstsq(a, rhs, rcond=None)[0]
    return theta[:m].T, theta[m]
