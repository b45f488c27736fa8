"""Compiled hot path of :class:`resadapt.learning.split.SplitResidualStep` (numba).

:func:`split_kernel` gives one kernel per split layout: a control step is one call. It copies
the rows of ydd, a_bar, b_bar into each group's order (the split's workspace), makes each
group's own one-call update (the body of ``_step_kernels.update_kernel``, the kernel
``ResidualStep.compiled_update`` hands out: label, window, trust, corrected model), assembles
the groups' rows, applies the per-group floors, the gain check on the assembled model (the step
kernels' ``gain_passes``, the arithmetic of the check called from Python) and its fallback,
with every matrix-vector product through ``np.dot`` (BLAS, as numpy's ``@`` rounds). Nothing
is allocated per call.

Why the groups' updates are compiled into this kernel rather than called as the handles'
dispatchers: numba's disk cache keys a closure by its captured values, and a captured
dispatcher pickles with a per-process id, so such a kernel would be compiled afresh in every
process (about 10 s, most of it recompiling the groups' kernels). Here the kernel captures
only numbers, and reaches the groups' code through an overload with literal sizes; it is
cached on disk like the step kernels, keyed on the sources it compiles in (``SOURCES``:
the step kernels' and this module's, :func:`resadapt._compiled.keyed_njit`), so an edit to
any of them recompiles it.
"""

from __future__ import annotations

import functools

import numpy as np
from numba.core import types
from numba.core.errors import TypingError
from numba.extending import overload, register_jitable

from resadapt._compiled import keyed_njit
from resadapt.learning import _step_kernels
from resadapt.learning import _step_layout as L
from resadapt.learning._step_kernels import gain_passes, update_kernel
from resadapt.learning.split import (
    Q_CHECK,
    Q_FALLBACK_NOW,
    Q_FALLBACKS,
    Q_GATED,
    Q_LEARNED,
    Q_LEARNED_NOW,
    Q_RATIO,
    Q_REFUSED,
    Q_SHRUNK,
    Q_SKIPPED,
    split_layout,
)

# the compiled code of this kernel holds the step kernels' code too, and the split's layout
# constants: their sources are part of its cache key (numba checks only this file's stamp)
SOURCES = (*_step_kernels.SOURCES, "learning/_split_kernels.py", "learning/split.py")
_kernel = keyed_njit(*SOURCES, error_model="numpy")  # as the step kernels'


def group_kernel(kernel, m: int, d: int, r: int) -> bool:
    """Whether ``kernel`` (a step's ``compiled_update()[0]``) is the one this module compiles
    in for a group of r rows (m inputs, d outputs)."""
    return kernel is update_kernel(m, d, r)


@functools.cache
def _update_body(m: int, d: int, r: int):
    """The step kernel's Python body, callable from compiled code (compiled into the caller)."""
    return register_jitable(update_kernel(m, d, r).py_func)


def _encode(sizes, d: int) -> int:
    code = 0
    for r in reversed(sizes):
        code = code * (d + 1) + int(r)
    return code


def _decode(code: int, n_groups: int, d: int) -> tuple:
    sizes = []
    for _ in range(n_groups):
        code, r = divmod(code, d + 1)
        sizes.append(r)
    return tuple(sizes)


@functools.cache
def _chain(m: int, d: int, sizes: tuple, g: int = 0):
    """``run(ydd_g, a_bar_g, b_bar_g, wss, fs, ss) -> int``: the updates of groups g, g+1, ...
    in order, each on its group's rows (the group index a compile-time constant); < 0 at the
    first that refuses its shapes."""
    body = _update_body(m, d, sizes[g])
    if g == len(sizes) - 1:
        def run(ydd_g, a_bar_g, b_bar_g, wss, fs, ss):
            return body(ydd_g[g], a_bar_g[g], b_bar_g[g], wss[g], fs[g], ss[g])
    else:
        rest = _chain(m, d, sizes, g + 1)

        def run(ydd_g, a_bar_g, b_bar_g, wss, fs, ss):
            ok = body(ydd_g[g], a_bar_g[g], b_bar_g[g], wss[g], fs[g], ss[g])
            if ok < 0:
                return ok
            return rest(ydd_g, a_bar_g, b_bar_g, wss, fs, ss)
    return register_jitable(run)


def run_groups(ydd_g, a_bar_g, b_bar_g, wss, fs, ss, m, d, n_groups, code):
    """Every group's update (compiled code only: see the overload)."""
    raise NotImplementedError("run_groups is called from compiled code")


@overload(run_groups)
def _run_groups(ydd_g, a_bar_g, b_bar_g, wss, fs, ss, m, d, n_groups, code):
    literal = (m, d, n_groups, code)
    if not all(isinstance(x, types.IntegerLiteral) for x in literal):
        raise TypingError("run_groups needs literal sizes")
    m, d, n = (x.literal_value for x in literal[:3])
    run = _chain(m, d, _decode(code.literal_value, n, d))

    def impl(ydd_g, a_bar_g, b_bar_g, wss, fs, ss, m, d, n_groups, code):
        return run(ydd_g, a_bar_g, b_bar_g, wss, fs, ss)
    return impl


@functools.cache
def split_kernel(m: int, d: int, sizes: tuple, perm_flat: tuple):
    """``update(ydd, a_bar, b_bar, wss, fs, ss, sw) -> int``: one control step of a split of m
    inputs and d outputs whose group g learns ``sizes[g]`` rows (``perm_flat``: each group's row
    order, d per group), ``wss``, ``fs``, ``ss`` the groups' workspaces and window
    states (tuples), ``sw`` the split's workspace (:func:`~resadapt.learning.split.
    split_layout`). Returns 0, or -1 for wrong sizes (then nothing changed)."""
    n_groups = len(sizes)
    m, d, sizes = int(m), int(d), tuple(int(r) for r in sizes)
    perm = np.array(perm_flat, dtype=np.int64).reshape(n_groups, d)
    rows = np.array(sizes, dtype=np.int64)
    lay = split_layout(m, d, n_groups)
    steps = [L.workspace_layout(m, d, int(r)) for r in sizes]
    o_ga = np.array([s["a"] for s in steps], dtype=np.int64)
    o_gb = np.array([s["b"] for s in steps], dtype=np.int64)
    o_gu = np.array([s["u_held"] for s in steps], dtype=np.int64)
    o_floor, o_fnow, o_fcount = lay["floor"], lay["floor_now"], lay["floor_count"]
    o_seen, o_a, o_b = lay["seen"], lay["a"], lay["b"]
    o_diff, o_off, o_cw = lay["diff"], lay["offset"], lay["check_work"]
    n_cw = 3 * max(d, m) ** 2
    o_yg, o_ag, o_bg = lay["ydd_g"], lay["a_bar_g"], lay["b_bar_g"]
    dm = d * m
    code = _encode(sizes, d)

    def update(ydd, a_bar, b_bar, wss, fs, ss, sw):
        if (ydd.shape[0] < d or a_bar.shape[0] != d or a_bar.shape[1] != m
                or b_bar.shape[0] != d):
            return -1
        ydd_g = sw[o_yg:o_yg + n_groups * d].reshape((n_groups, d))
        a_bar_g = sw[o_ag:o_ag + n_groups * dm].reshape((n_groups, d, m))
        b_bar_g = sw[o_bg:o_bg + n_groups * d].reshape((n_groups, d))
        seen = sw[o_seen:o_seen + 5 * n_groups]
        for g in range(n_groups):
            for i in range(d):
                k = perm[g, i]
                ydd_g[g, i] = ydd[k]
                b_bar_g[g, i] = b_bar[k]
                for j in range(m):
                    a_bar_g[g, i, j] = a_bar[k, j]
            ws = wss[g]
            seen[5 * g] = ws[L.P_LEARNED]
            seen[5 * g + 1] = ws[L.P_REFUSED]
            seen[5 * g + 2] = ws[L.P_SKIPPED]
            seen[5 * g + 3] = ws[L.P_GATED]
            seen[5 * g + 4] = ws[L.P_SHRUNK]
        ok = run_groups(ydd_g, a_bar_g, b_bar_g, wss, fs, ss, m, d, n_groups, code)
        if ok < 0:
            return ok
        # the split's counters: learned by every group, refused / gated by some, ...
        learned, refused, skipped, gated, shrunk = True, False, False, False, False
        a = sw[o_a:o_a + dm].reshape((d, m))
        b = sw[o_b:o_b + d]
        for g in range(n_groups):
            ws = wss[g]
            learned = learned and ws[L.P_LEARNED_NOW] != 0.0
            refused = refused or ws[L.P_REFUSED] > seen[5 * g + 1]
            skipped = skipped or ws[L.P_SKIPPED] > seen[5 * g + 2]
            gated = gated or ws[L.P_GATED] > seen[5 * g + 3]
            shrunk = shrunk or ws[L.P_SHRUNK] > seen[5 * g + 4]
            # the group's learned rows of the assembled model
            oa, ob = o_ga[g], o_gb[g]
            for q in range(rows[g]):
                i = perm[g, q]
                b[i] = ws[ob + q]
                for j in range(m):
                    a[i, j] = ws[oa + q * m + j]
        sw[Q_LEARNED_NOW] = 1.0 if learned else 0.0
        sw[Q_LEARNED] += 1.0 if learned else 0.0
        sw[Q_REFUSED] += 1.0 if refused else 0.0
        sw[Q_SKIPPED] += 1.0 if skipped else 0.0
        sw[Q_GATED] += 1.0 if gated else 0.0
        sw[Q_SHRUNK] += 1.0 if shrunk else 0.0
        # a group whose diagonal gain is below its floor falls back alone
        diff = sw[o_diff:o_diff + dm].reshape((d, m))
        for g in range(n_groups):
            floor = sw[o_floor + g]
            sw[o_fnow + g] = 0.0
            if floor > 0.0:
                low = False
                for q in range(rows[g]):
                    i = perm[g, q]
                    if a[i, i] < floor * a_bar[i, i]:
                        low = True
                if low:
                    sw[o_fnow + g] = 1.0
                    sw[o_fcount + g] += 1.0
                    u = wss[g][o_gu[g]:o_gu[g] + m]
                    for q in range(rows[g]):
                        i = perm[g, q]
                        row = diff[i]
                        for j in range(m):
                            row[j] = a[i, j] - a_bar[i, j]
                        b[i] += np.dot(row, u)  # as numpy's (a[i] - a_bar[i]) @ u
                        for j in range(m):
                            a[i, j] = a_bar[i, j]
        # the gain check on the assembled model, the fallback at the held input
        if gain_passes(int(sw[Q_CHECK]), a_bar, a, sw[Q_RATIO], sw[o_cw:o_cw + n_cw]):
            sw[Q_FALLBACK_NOW] = 0.0
            return 0
        sw[Q_FALLBACK_NOW] = 1.0
        sw[Q_FALLBACKS] += 1.0
        for i in range(d):
            for j in range(m):
                diff[i, j] = a[i, j] - a_bar[i, j]
        off = sw[o_off:o_off + d]
        np.dot(diff, wss[0][o_gu[0]:o_gu[0] + m], off)  # as numpy's (a - a_bar) @ u
        for i in range(d):
            b[i] += off[i]
            for j in range(m):
                a[i, j] = a_bar[i, j]
        return 0

    return _kernel(update)
