"""Flat state layouts shared by the numpy and numba backends (no numba import here).

Each learner keeps all of its state in one float64 vector ``f`` and one int64 vector ``s``, so
a compiled kernel takes four arguments (sample, label, ``f``, ``s``) and Python-side overhead
stays small. The integer vector also holds the offsets of every block inside ``f``; the names
below are indices into ``s`` (or, for ``F_*``, into the head of ``f``).
"""

from __future__ import annotations

import numpy as np

# Largest accepted magnitude of a sample entry: squares summed over a window stay finite.
MAX_ABS = 1e150

# ---- sliding-window ridge ------------------------------------------------------------------
# s: configuration, counters, then offsets into f
(S_M, S_D, S_K, S_MIN, S_REBUILD_EVERY, S_N, S_HEAD, S_SINCE, S_REJECTED, S_REBUILDS,
 O_U, O_L, O_MU, O_NU, O_C, O_X, O_SC, O_G, O_Z, O_DX, O_DY, O_W, O_B, S_LEN) = range(24)
# f head: configuration
F_RIDGE, F_RIDGE_BIAS, F_CHURN_RATIO, F_PIVOT_RTOL, F_HEAD_LEN = range(5)
# scalars block (at s[O_SC]): label scatter trace, accumulated churn of u and of labels
SC_SLL, SC_CHURN_U, SC_CHURN_L, SC_LEN = range(4)


def window_layout(m: int, d: int, k: int) -> tuple[np.ndarray, int]:
    """Offsets (as the tail of a fresh ``s``) and the length of ``f`` for sizes m, d, k."""
    s = np.zeros(S_LEN, dtype=np.int64)
    sizes = [
        (O_U, k * m), (O_L, k * d),            # ring buffers of samples and labels
        (O_MU, m), (O_NU, d),                  # window means
        (O_C, m * m), (O_X, m * d),            # centered scatter of u, cross scatter u-label
        (O_SC, SC_LEN),
        (O_G, m * m), (O_Z, m * d),            # workspaces: Cholesky factor, solution
        (O_DX, m), (O_DY, d),                  # workspaces: deviations from the mean
        (O_W, d * m), (O_B, d),                # published parameters
    ]
    off = F_HEAD_LEN
    for index, size in sizes:
        s[index] = off
        off += size
    s[S_M], s[S_D], s[S_K] = m, d, k
    return s, off


# ---- recursive least squares ---------------------------------------------------------------
(R_M, R_D, R_MIN, R_N, R_REJECTED, R_CAPPED,
 RO_P, RO_T, RO_PZ, RO_E, RO_W, RO_B, R_LEN) = range(13)
RF_RIDGE, RF_FORGETTING, RF_TRACE_CAP, RF_HEAD_LEN = range(4)


def rls_layout(m: int, d: int) -> tuple[np.ndarray, int]:
    """Offsets (as the tail of a fresh ``s``) and the length of ``f`` for RLS of sizes m, d."""
    p = m + 1
    s = np.zeros(R_LEN, dtype=np.int64)
    sizes = [(RO_P, p * p), (RO_T, p * d), (RO_PZ, p), (RO_E, d), (RO_W, d * m), (RO_B, d)]
    off = RF_HEAD_LEN
    for index, size in sizes:
        s[index] = off
        off += size
    s[R_M], s[R_D] = m, d
    return s, off
