"""Compiled kernel of ``BatchedSlidingWindowRidge``: N window learners in lockstep.

Each robot gets the operations of ``_kernels.window_step`` in the same order, so its result is
bitwise the one a single learner gives; what changes is where the numbers live and how many
robots one instruction serves. Robots are grouped in chunks of ``CHUNK`` lanes; a chunk's state
is one block of rows of ``CHUNK`` float64 each (row = one scalar of the learner: a mean, an
entry of a scatter, a counter), so "the same scalar for every robot of the chunk" is one
contiguous row and a loop over lanes is a loop over consecutive memory.

The step of a chunk is written out per size (m, d) as straight-line code over one lane inside a
``for lane in range(CHUNK)`` loop (``lane_source``): no inner loops, no branches (a per-robot
condition is a select), one array with constant row offsets. LLVM then vectorizes the lane loop
(4 lanes per AVX2 instruction) without runtime alias checks. Same IEEE operations per lane,
no fast-math, no FMA contraction: bitwise what the scalar kernel computes.

A chunk is stepped in a per-thread working block and its state rows are copied back to the
chunk's block at the end. A loop that writes a second array besides the working block is left
scalar by LLVM (it would need runtime overlap checks between the arrays); one that only reads
a second array is vectorized after one such check. So only the counters are copied in: the
slide reads the statistics (means, scatters, churn) from the chunk's block and writes the
updated ones to the working block, which the solve then reads. A chunk whose every lane
accepted its sample into a full window (the usual step) slides in a variant without the
per-lane selects and with the deviations kept in registers.

Where a robot's path differs from the others' (an exact rebuild of its statistics alone, a ring
buffer out of step after refused samples) the kernel gathers that lane into the single
learner's layout and calls the single learner's own compiled functions, so the rare
paths are the single learner's code itself; the periodic rebuild of robots in step runs in
lane loops, with the same sums in the same order.

Generated code is written once per (m, d, bias regularization, source version) to a module
file in a cache folder and imported from there, so numba's disk cache keeps its machine code
(compiling it takes about half a minute; loading it, a fraction of a second).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

from resadapt import _compiled  # noqa: F401  (locks numba's cache index: see there)

# lanes per chunk: a multiple of the vector width (4 float64 in AVX2); the per-lane scratch of
# a chunk (about 200 rows) then stays in the 32 KB level-1 cache
CHUNK = 16
# generated functions whose parts run in one lane loop, and the working rows that become
# variables of that loop (values that do not outlive the function)
_SLIDE_LOCAL = ("DXO", "DXN", "DYO", "DYN", "CREM", "CADD")
FUSED = {"lanes_slide_steady": (_SLIDE_LOCAL, True)}


def tri(i: int, j: int) -> int:
    """Index of entry (i, j), j <= i, of a lower triangle stored row by row."""
    return i * (i + 1) // 2 + j


def _offsets(blocks) -> dict:
    out, off = {}, 0
    for name, size in blocks:
        out[name] = off
        off += size
    out["LEN"] = off
    return out


def state_rows(m: int, d: int) -> dict:
    """Rows of a chunk's persistent state (the first ``LEN`` rows of its block too)."""
    return _offsets([
        ("MU", m), ("NU", d),                  # window means of u and of the labels
        ("C", m * (m + 1) // 2), ("X", m * d), # centered scatter (lower triangle), cross
        ("SLL", 1), ("CHU", 1), ("CHL", 1),    # label scatter trace, churn of u and labels
        ("N", 1), ("HEAD", 1), ("SINCE", 1),   # counters, as exact float64 integers
        ("REJECTED", 1), ("REBUILDS", 1),
    ])


def scratch_rows(m: int, d: int) -> dict:
    """Rows of a chunk's working block: the state rows, then the step's own."""
    state = state_rows(m, d)
    first = state.pop("LEN")
    rows = _offsets([
        ("ACT", 1), ("OK", 1), ("FULL", 1), ("SOLVE", 1), ("DUE", 1), ("NEED", 1),
        ("HOLD", 1), ("NF", 1), ("NS", 1),     # old head, sample count before and after
        ("OLD", m + d), ("NEW", m + d),        # sample leaving the window, sample entering
        ("DXO", m), ("DXN", m), ("DYO", d), ("DYN", d),
        ("CREM", 1), ("CADD", 1),              # removal and addition coefficients (0: skip)
        ("G", m * (m + 1) // 2), ("DINV", m),  # Cholesky factor, reciprocal pivots
        ("TOL", 1), ("CB", 1),                 # pivot floor, bias ridge coefficient
        ("WT", d * m), ("BT", d),              # this step's solution
    ])
    return {**state, **{name: first + off for name, off in rows.items()}}


def per_robot_values(m: int, d: int) -> tuple[int, int]:
    """float64 values per robot: persistent state (with one ring slot of m + d and the
    published weight and bias), and the step's working rows beyond the state."""
    state = state_rows(m, d)["LEN"] + (m + d) + d * m + d
    return state, scratch_rows(m, d)["LEN"] - state_rows(m, d)["LEN"]


# The kernel's arguments besides the samples: one float64 buffer holding every array of the
# learner (fewer arguments: numba's call costs about 0.1 us per argument), and the entries of
# its integer and real settings vectors.
(I_K, I_MIN_SAMPLES, I_REBUILD_EVERY, I_WORKERS, I_STATE, I_RING, I_PUBLISHED,
 I_WORK, I_WORK_LEN, I_LEN) = range(10)
F_RIDGE, F_RIDGE_BIAS, F_CHURN, F_RTOL, F_LEN = range(5)
ARGUMENT_INDICES = ("I_K", "I_MIN_SAMPLES", "I_REBUILD_EVERY", "I_WORKERS",
                    "I_STATE", "I_RING", "I_PUBLISHED", "I_WORK", "I_WORK_LEN",
                    "F_RIDGE", "F_RIDGE_BIAS", "F_CHURN", "F_RTOL")


# ---- generated straight-line code, one lane ------------------------------------------------

class _Emitter:
    """Lines of a loop body over ``lane``; ``at(row)`` is that row's element of the lane.

    ``local`` rows are values of one step of one lane that no other function reads: they
    become variables of the loop (registers) instead of rows of the working block. With
    ``fuse`` every part of the function runs in one lane loop (a local row lives only within
    its loop). ``state`` (the state rows' offsets) makes ``old(row)`` read a statistic from
    the chunk's persistent block ``S`` instead of its copy in the working block.
    """

    def __init__(self, rows: dict, chunk: int, local=(), fuse: bool = False,
                 state: dict | None = None):
        self.rows, self.chunk, self.lines, self.head = rows, chunk, [], []
        self.local, self.fuse, self.state = set(local), fuse, state
        self._in_loop = False

    def at(self, name: str, i: int = 0) -> str:
        if name in self.local:
            return f"l_{name}_{i}"
        return f"T[{(self.rows[name] + i) * self.chunk} + lane]"

    def old(self, name: str, i: int = 0) -> str:
        """A state value as the step found it: from the block ``S`` when the function is
        given it (the function then writes that row to the working block only)."""
        if self.state is not None and name in self.state:
            return f"S[{(self.state[name] + i) * self.chunk} + lane]"
        return self.at(name, i)

    def __call__(self, line: str) -> None:
        self.lines.append("        " + line)

    def loop(self) -> None:
        if self.fuse and self._in_loop:
            return
        self.lines.append(f"    for lane in range({self.chunk}):")
        self._in_loop = True

    def first(self, line: str) -> None:
        """A line of the function before all its loops (an accumulator's start)."""
        self.head.append("    " + line)

    def outside(self, line: str) -> None:
        """A line of the function itself, after its lane loops."""
        self.lines.append("    " + line)
        self._in_loop = False

    def finish(self) -> list:
        return self.head + self.lines


def _intake(e: _Emitter, m: int, d: int) -> None:
    """Sample sanity, counters and this step's flags (``_kernels.window_step``'s head)."""
    at = e.at
    e.first("n_ok = 0")  # integer counts: reductions LLVM vectorizes
    e.first("n_solve = 0")
    e.first("n_full = 0")
    e.loop()
    e(f"act = {at('ACT')} != 0.0")
    e("ok = act")
    for i in range(m):
        e(f"v = u[lane * {m} + {i}]")
        e("ok = ok & (abs(v) <= MAX_ABS)")  # False for nan and inf too
        e(f"{at('NEW', i)} = v")
    for j in range(d):
        e(f"v = y[lane * {d} + {j}]")
        e("ok = ok & (abs(v) <= MAX_ABS)")
        e(f"{at('NEW', m + j)} = v")
    e(f"n = {at('N')}")
    e("n1 = n + 1.0 if n < k else n")
    e("ns = n1 if ok else n")
    e(f"since = {at('SINCE')} + 1.0")
    e(f"{at('SINCE')} = since if ok else {at('SINCE')}")
    e(f"rej = {at('REJECTED')}")
    e(f"{at('REJECTED')} = rej + 1.0 if act & (not ok) else rej")
    e(f"{at('N')} = ns")
    e(f"{at('NF')} = n")
    e(f"{at('NS')} = ns")
    e(f"{at('OK')} = 1.0 if ok else 0.0")
    e("full = ok & (n == k)")
    e(f"{at('FULL')} = 1.0 if full else 0.0")
    e("n_full += 1 if full else 0")
    e(f"{at('DUE')} = 1.0 if ok & (since >= every) else 0.0")
    e("solve = ok & (ns >= min_samples)")
    e(f"{at('SOLVE')} = 1.0 if solve else 0.0")
    e("n_ok += 1 if ok else 0")
    e("n_solve += 1 if solve else 0")
    e(f"h = {at('HEAD')}")
    e(f"{at('HOLD')} = h")
    e("h1 = h + 1.0 if h + 1.0 < k else 0.0")
    e(f"{at('HEAD')} = h1 if ok else h")
    e.outside("return n_ok, n_solve, n_full")


def _keep_refused(e: _Emitter, m: int, d: int) -> None:
    """Row NEW becomes what the ring slot must hold after the step: the new sample where it
    was accepted, the slot's old content (row OLD) elsewhere."""
    at = e.at
    e.loop()
    e(f"ok = {at('OK')} != 0.0")
    for q in range(m + d):
        e(f"{at('NEW', q)} = {at('NEW', q)} if ok else {at('OLD', q)}")


def _means(e: _Emitter, m: int, d: int, steady: bool = False) -> None:
    """Window means and churn: remove the old sample (full windows), add the new (accepted).

    Where a robot skips a part, its deviations and coefficients are set to 0, which makes the
    scatter update below leave that robot's entries as they are (see ``_scatters``).
    ``steady``: every lane accepted its sample into a full window (a chunk's usual step), so
    the flags are the constant True and every select folds away.
    """
    at = e.at
    e.loop()
    e("ok = True" if steady else f"ok = {at('OK')} != 0.0")
    e("full = True" if steady else f"full = {at('FULL')} != 0.0")
    e(f"nf = {at('NF')}")
    e("c_rem = nf / (nf - 1.0)")
    e("i_rem = 1.0 / (nf - 1.0)")
    e("na = nf - 1.0 if full else nf")
    e("c_add = na / (na + 1.0)")
    e("i_add = 1.0 / (na + 1.0)")
    old = e.old
    e(f"chu = {old('CHU')}")
    e(f"chl = {old('CHL')}")
    e(f"sll = {old('SLL')}")
    for i in range(m):
        e(f"mu{i} = {old('MU', i)}")
    for j in range(d):
        e(f"nu{j} = {old('NU', j)}")
    e(f"{at('CREM')} = c_rem if full else 0.0")
    e(f"{at('CADD')} = c_add if ok else 0.0")
    for flag, c, inv, sign, dx, dy, row in [
            ("full", "c_rem", "i_rem", "-", "DXO", "DYO", "OLD"),
            ("ok", "c_add", "i_add", "+", "DXN", "DYN", "NEW")]:
        for i in range(m):
            e(f"v = {at(row, i)} - mu{i}")
            e(f"mu{i} = (mu{i} {sign} v * {inv}) if {flag} else mu{i}")
            e(f"chu = (chu + {c} * v * v) if {flag} else chu")
            e(f"{at(dx, i)} = v if {flag} else 0.0")
        for j in range(d):
            e(f"v = {at(row, m + j)} - nu{j}")
            e(f"nu{j} = (nu{j} {sign} v * {inv}) if {flag} else nu{j}")
            e(f"{at(dy, j)} = v if {flag} else 0.0")
            e(f"v = {c} * v * v")
            e(f"chl = (chl + v) if {flag} else chl")
            e(f"sll = (sll {sign} v) if {flag} else sll")
    e(f"{at('CHU')} = chu")
    e(f"{at('CHL')} = chl")
    e(f"{at('SLL')} = sll")
    for i in range(m):
        e(f"{at('MU', i)} = mu{i}")
    for j in range(d):
        e(f"{at('NU', j)} = nu{j}")


def _scatters(e: _Emitter, m: int, d: int, steady: bool = False) -> None:
    """Rank-one removal then addition, per entry, and whether an exact rebuild is due.

    A skipped part has zero deviations, so it adds or subtracts +0.0, which leaves an entry
    unchanged unless the entry is -0.0; a scatter entry never is (it starts at +0.0 and
    x - y, x + y give -0.0 only from a -0.0).
    """
    at = e.at
    e.first("n_need = 0")
    e.loop()
    e("tr = 0.0")
    for i in range(m):
        # c dx_i of _kernels._slide, for the removal and for the addition
        e(f"cxo = {at('CREM')} * {at('DXO', i)}")
        e(f"cxn = {at('CADD')} * {at('DXN', i)}")
        for j in range(i + 1):
            e(f"c = ({e.old('C', tri(i, j))} - cxo * {at('DXO', j)}) + cxn * {at('DXN', j)}")
            e(f"{at('C', tri(i, j))} = c")
        e("tr += c")
        for j in range(d):
            e(f"{at('X', i * d + j)} = ({e.old('X', i * d + j)} - cxo * {at('DYO', j)})"
              f" + cxn * {at('DYN', j)}")
    ok = "True" if steady else f"({at('OK')} != 0.0)"
    e(f"need = {ok} & (({at('DUE')} != 0.0) | ({at('CHU')} > ratio * tr)"
      f" | ({at('CHL')} > ratio * {at('SLL')}))")
    e(f"{at('NEED')} = 1.0 if need else 0.0")
    e("n_need += 1 if need else 0")
    e.outside("return n_need")


def _rebuild_sums(e: _Emitter, m: int, d: int) -> None:
    """First pass of ``_kernels._rebuild`` over one ring slot (in row OLD): the sums."""
    at = e.at
    e.loop()
    for i in range(m):
        e(f"{at('MU', i)} += {at('OLD', i)}")
    for j in range(d):
        e(f"{at('NU', j)} += {at('OLD', m + j)}")


def _rebuild_scatters(e: _Emitter, m: int, d: int) -> None:
    """Second pass of ``_kernels._rebuild`` over one ring slot: the centered scatters."""
    at = e.at
    e.loop()
    for i in range(m):
        e(f"dx{i} = {at('OLD', i)} - {at('MU', i)}")
    for j in range(d):
        e(f"dy{j} = {at('OLD', m + j)} - {at('NU', j)}")
        e(f"{at('SLL')} += dy{j} * dy{j}")
    for i in range(m):
        for j in range(i + 1):
            e(f"{at('C', tri(i, j))} += dx{i} * dx{j}")
        for j in range(d):
            e(f"{at('X', i * d + j)} += dx{i} * dy{j}")


def _factor(e: _Emitter, m: int, bias_ridge: bool) -> None:
    """Cholesky factor of C + ridge I + c mu mu', as ``_kernels._solve``: one lane loop per
    column of the factor.

    Every entry gets the single learner's operations in its order (row by row there; an entry
    of column j needs only the columns before j, which each loop reads back from the rows G).
    One loop over the whole factor carries the chain pivot, square root, division, next pivot
    (about 300 cycles for m = 6) once per vector of lanes, longer than the core looks ahead;
    a column's loop is short, so the core runs its iterations (four vectors of lanes) at the
    same time.
    """
    at = e.at

    def start(i: int, j: int) -> None:  # entry (i, j) of C + c mu mu' (+ ridge on the diagonal)
        if bias_ridge:
            e(f"acc = {at('C', tri(i, j))} + cb * {at('MU', i)} * {at('MU', j)}")
        else:
            e(f"acc = {at('C', tri(i, j))}")
        if i == j:
            e("acc = acc + ridge")

    def head() -> None:
        e.loop()
        if bias_ridge:
            e(f"cb = {at('CB')}")

    e.loop()
    if bias_ridge:  # the bias coefficient once, for every loop after this one
        e(f"n = {at('NS')}")
        e("cb = n * lb / (n + lb)")
        e(f"{at('CB')} = cb")
    e("maxdiag = 0.0")
    for i in range(m):
        start(i, i)
        e("maxdiag = acc if acc > maxdiag else maxdiag")
    e(f"{at('TOL')} = rtol * maxdiag")
    for j in range(m):
        head()
        start(j, j)
        for q in range(j):
            e(f"acc = acc - {at('G', tri(j, q))} * {at('G', tri(j, q))}")
        e(f"tol = {at('TOL')}")
        e("acc = acc if acc > tol else tol")
        e("dinv = 1.0 / np.sqrt(acc)")
        e(f"{at('DINV', j)} = dinv")
        for i in range(j + 1, m):
            start(i, j)
            for q in range(j):
                e(f"acc = acc - {at('G', tri(i, q))} * {at('G', tri(j, q))}")
            e(f"{at('G', tri(i, j))} = acc * dinv")


def _substitute(e: _Emitter, m: int, d: int, bias_ridge: bool) -> None:
    """Forward and back substitution for the d right-hand sides, then the bias."""
    at = e.at
    e.loop()
    if bias_ridge:
        e(f"n = {at('NS')}")
        e(f"cb = {at('CB')}")
    for i in range(m):
        for c in range(d):
            if bias_ridge:
                e(f"acc = {at('X', i * d + c)} + cb * {at('MU', i)} * {at('NU', c)}")
            else:
                e(f"acc = {at('X', i * d + c)}")
            for q in range(i):
                e(f"acc = acc - {at('G', tri(i, q))} * z{q}_{c}")
            e(f"z{i}_{c} = acc * {at('DINV', i)}")
    for c in range(d):
        e(f"b{c} = {at('NU', c)}")
    for i in range(m - 1, -1, -1):
        for c in range(d):
            e(f"acc = z{i}_{c}")
            for q in range(i + 1, m):
                e(f"acc = acc - {at('G', tri(q, i))} * z{q}_{c}")
            e(f"z{i}_{c} = acc * {at('DINV', i)}")
            e(f"{at('WT', c * m + i)} = z{i}_{c}")
            e(f"b{c} = b{c} - z{i}_{c} * {at('MU', i)}")
    if bias_ridge:
        e("shrink = n / (n + lb)")
    for c in range(d):
        # without bias regularization the shrink n / (n + 0) is exactly 1 (n >= 1 here)
        e(f"{at('BT', c)} = b{c} * shrink" if bias_ridge else f"{at('BT', c)} = b{c}")


def lane_source(m: int, d: int, bias_ridge: bool, chunk: int) -> str:
    """Source of the generated lane functions (``lanes_intake``, ``lanes_slide``, ...)."""
    rows = scratch_rows(m, d)
    out = []
    for name, args, parts in [
            ("lanes_intake", "T, u, y, k, min_samples, every", [lambda e: _intake(e, m, d)]),
            ("lanes_keep_refused", "T", [lambda e: _keep_refused(e, m, d)]),
            ("lanes_slide", "T, S, ratio", [lambda e: _means(e, m, d),
                                            lambda e: _scatters(e, m, d)]),
            ("lanes_slide_steady", "T, S, ratio", [lambda e: _means(e, m, d, True),
                                                   lambda e: _scatters(e, m, d, True)]),
            ("lanes_solve", "T, ridge, lb, rtol", [lambda e: _factor(e, m, bias_ridge),
                                                   lambda e: _substitute(e, m, d, bias_ridge)]),
            ("lanes_rebuild_sums", "T", [lambda e: _rebuild_sums(e, m, d)]),
            ("lanes_rebuild_scatters", "T", [lambda e: _rebuild_scatters(e, m, d)]),
    ]:
        e = _Emitter(rows, chunk, *FUSED.get(name, ((), False)),
                     state=state_rows(m, d) if "S" in args.split(", ") else None)
        for part in parts:
            part(e)
        out.append(f"\n\n@njit(**_OPTS)\ndef {name}({args}):\n" + "\n".join(e.finish()) + "\n")
    return "".join(out)


# ---- the driver, the same text for every size -----------------------------------------------

_DRIVER = '''

@njit(**_OPTS)
def _copy(dst, src):
    for q in range(src.shape[0]):
        dst[q] = src[q]


@njit(**_OPTS)
def _exchange(T, ring, stride, nr, n_ok):
    """The sample leaving each window to row OLD; the accepted sample into the ring (slot t
    of this chunk at ``ring[t * stride:]``)."""
    ok = T[R_OK * CH:(R_OK + 1) * CH]
    hold = T[R_HOLD * CH:(R_HOLD + 1) * CH]
    h0 = hold[0]
    lockstep = True
    for r in range(1, nr):
        if hold[r] != h0:
            lockstep = False
    if lockstep:  # every robot of the chunk at the same ring slot: whole rows
        slot = ring[int(h0) * stride:int(h0) * stride + (M + D) * CH]
        _copy(T[R_OLD * CH:(R_OLD + M + D) * CH], slot)
        if n_ok < CH:  # where refused, row NEW (only read where accepted) becomes OLD
            lanes_keep_refused(T)
        _copy(slot, T[R_NEW * CH:(R_NEW + M + D) * CH])
        return
    for r in range(nr):
        h = int(hold[r])
        for q in range(M + D):
            at = h * stride + q * CH + r
            T[(R_OLD + q) * CH + r] = ring[at]
            if ok[r] != 0.0:
                ring[at] = T[(R_NEW + q) * CH + r]


@njit(**_OPTS)
def _rebuild_chunk(T, ring, stride, n):
    """``_kernels._rebuild`` for every lane at once (all due, all holding n samples)."""
    old = T[R_OLD * CH:(R_OLD + M + D) * CH]
    means = T[R_MU * CH:(R_NU + D) * CH]
    for q in range(means.shape[0]):
        means[q] = 0.0
    for t in range(n):
        _copy(old, ring[t * stride:t * stride + (M + D) * CH])
        lanes_rebuild_sums(T)
    for q in range(means.shape[0]):
        means[q] /= n
    scatters = T[R_C * CH:(R_X + M * D) * CH]
    for q in range(scatters.shape[0]):
        scatters[q] = 0.0
    for r in range(CH):
        T[R_SLL * CH + r] = 0.0
    for t in range(n):
        _copy(old, ring[t * stride:t * stride + (M + D) * CH])
        lanes_rebuild_scatters(T)
    for r in range(CH):
        T[R_CHU * CH + r] = 0.0
        T[R_CHL * CH + r] = 0.0
        T[R_SINCE * CH + r] = 0.0
        T[R_REBUILDS * CH + r] += 1.0


@njit(**_OPTS)
def _rebuild_lanes(T, ring, stride, tmp, nr, k, ridge, lb, rtol):
    """Robots due for an exact rebuild: the single learner's ``_rebuild`` (and ``_solve``) on
    a copy of that robot's window and statistics in the single learner's layout."""
    o = 0
    U = tmp[o:o + k * M]
    o += k * M
    L = tmp[o:o + k * D]
    o += k * D
    mu = tmp[o:o + M]
    o += M
    nu = tmp[o:o + D]
    o += D
    C = tmp[o:o + M * M]
    o += M * M
    X = tmp[o:o + M * D]
    o += M * D
    sc = tmp[o:o + 3]
    o += 3
    dx = tmp[o:o + M]
    o += M
    dy = tmp[o:o + D]
    o += D
    G = tmp[o:o + M * M]
    o += M * M
    Z = tmp[o:o + M * D]
    o += M * D
    W = tmp[o:o + D * M]
    o += D * M
    b = tmp[o:o + D]
    for r in range(nr):
        if T[R_NEED * CH + r] == 0.0:
            continue
        n = int(T[R_NS * CH + r])
        for t in range(k):
            for i in range(M):
                U[t * M + i] = ring[t * stride + i * CH + r]
            for j in range(D):
                L[t * D + j] = ring[t * stride + (M + j) * CH + r]
        _rebuild(U, L, mu, nu, C, X, sc, dx, dy, n, M, D)
        for i in range(M):
            T[(R_MU + i) * CH + r] = mu[i]
            for j in range(i + 1):
                T[(R_C + i * (i + 1) // 2 + j) * CH + r] = C[i * M + j]
            for j in range(D):
                T[(R_X + i * D + j) * CH + r] = X[i * D + j]
        for j in range(D):
            T[(R_NU + j) * CH + r] = nu[j]
        T[R_SLL * CH + r] = sc[0]
        T[R_CHU * CH + r] = sc[1]
        T[R_CHL * CH + r] = sc[2]
        T[R_SINCE * CH + r] = 0.0
        T[R_REBUILDS * CH + r] += 1.0
        if T[R_SOLVE * CH + r] != 0.0:
            _solve(mu, nu, C, X, G, Z, dx, W, b, n, M, D, ridge, lb, rtol)
            for q in range(D * M):
                T[(R_WT + q) * CH + r] = W[q]
            for c in range(D):
                T[(R_BT + c) * CH + r] = b[c]


@njit(**_OPTS)
def _publish(T, published, n_robots, r0, nr, every_lane):
    """This step's solution to the published weight (d, m, N) and bias (d, N), which follow
    each other in ``published``: d * m + d rows of N."""
    sv = T[R_SOLVE * CH:(R_SOLVE + 1) * CH]
    for q in range(D * M + D):
        dst = published[q * n_robots + r0:q * n_robots + r0 + nr]
        src = T[(R_WT + q) * CH:(R_WT + q + 1) * CH]
        if every_lane:
            for r in range(nr):
                dst[r] = src[r]
        else:
            for r in range(nr):
                dst[r] = src[r] if sv[r] != 0.0 else dst[r]


@njit(**_OPTS)
def _same_count(T, nr):
    n0 = T[R_NS * CH]
    for r in range(1, nr):
        if T[R_NS * CH + r] != n0:
            return False
    return True


@njit(**_OPTS)
def _chunk(c, u, y, active, accepted, buf, ints, reals, work):
    k, min_samples, every = ints[I_K], ints[I_MIN_SAMPLES], ints[I_REBUILD_EVERY]
    ridge, lb, ratio, rtol = reals[F_RIDGE], reals[F_RIDGE_BIAS], reals[F_CHURN], reals[F_RTOL]
    n_robots = active.shape[0]
    r0 = c * CH
    nr = min(CH, n_robots - r0)
    T = work[:T_LEN]
    n_active = 0
    for r in range(CH):
        a = r < nr and active[r0 + r]
        T[R_ACT * CH + r] = 1.0 if a else 0.0
        n_active += 1 if a else 0
    if n_active == 0:
        for r in range(nr):
            accepted[r0 + r] = False
        return
    block = buf[ints[I_STATE] + c * S_LEN:ints[I_STATE] + (c + 1) * S_LEN]
    # ring buffers slot-major: slot t of every chunk, then slot t + 1 (a step reads and writes
    # one contiguous stretch)
    stride = ((n_robots + CH - 1) // CH) * (M + D) * CH
    ring = buf[ints[I_RING] + c * (M + D) * CH:ints[I_RING] + k * stride]
    # only the counters come in: the slide reads the statistics from the block itself and
    # writes them to the working block, which goes back whole below
    counters = T[R_N * CH:S_LEN]
    _copy(counters, block[R_N * CH:])
    if nr == CH:
        uc = u[r0 * M:(r0 + CH) * M]
        yc = y[r0 * D:(r0 + CH) * D]
    else:  # the last, partial chunk reads its samples from a zero-padded copy
        uc = work[T_LEN:T_LEN + CH * M]
        yc = work[T_LEN + CH * M:T_LEN + CH * (M + D)]
        for q in range(CH * M):
            uc[q] = u[r0 * M + q] if q < nr * M else 0.0
        for q in range(CH * D):
            yc[q] = y[r0 * D + q] if q < nr * D else 0.0
    n_ok, n_solve, n_full = lanes_intake(T, uc, yc, float(k), float(min_samples), float(every))
    for r in range(nr):
        accepted[r0 + r] = T[R_OK * CH + r] != 0.0
    if n_ok > 0:
        _exchange(T, ring, stride, nr, n_ok)
        if n_full == CH:
            n_need = lanes_slide_steady(T, block, ratio)
        else:
            n_need = lanes_slide(T, block, ratio)
        if n_need == nr and _same_count(T, nr):  # e.g. the periodic rebuild of robots in step
            _rebuild_chunk(T, ring, stride, int(T[R_NS * CH]))
            n_need = 0
        if n_solve > 0:
            lanes_solve(T, ridge, lb, rtol)
        if n_need > 0:
            _rebuild_lanes(T, ring, stride, work[T_LEN + CH * (M + D):], nr, k, ridge, lb,
                           rtol)
        if n_solve > 0:
            _publish(T, buf[ints[I_PUBLISHED]:], n_robots, r0, nr, n_solve == nr)
        _copy(block, T[:S_LEN])
    else:  # nothing learned: only the refusal counts changed
        _copy(block[R_N * CH:], counters)


@njit(**_OPTS)
def step_serial(u, y, active, accepted, buf, ints, reals):
    """One step of every robot (u (N, m), y (N, d)), chunk after chunk in this thread."""
    u, y = u.reshape(u.size), y.reshape(y.size)
    work = buf[ints[I_WORK]:ints[I_WORK] + ints[I_WORK_LEN]]
    for c in range((active.shape[0] + CH - 1) // CH):
        _chunk(c, u, y, active, accepted, buf, ints, reals, work)


@njit(cache=True, parallel=True, error_model="numpy")
def step_parallel(u, y, active, accepted, buf, ints, reals):
    """One step of every robot in contiguous shares of the chunks, one share per possible
    thread (``ints[I_WORKERS]``, each with its own scratch): numba's scheduler hands the
    shares to the threads ``numba.set_num_threads`` allows, several to a thread if fewer,
    so the thread count needs no query per call (about 1.5 us from Python)."""
    u, y = u.reshape(u.size), y.reshape(y.size)
    n_chunks = (active.shape[0] + CH - 1) // CH
    workers = max(1, min(ints[I_WORKERS], n_chunks))
    for w in prange(workers):
        o = ints[I_WORK] + w * ints[I_WORK_LEN]
        work = buf[o:o + ints[I_WORK_LEN]]
        for c in range(w * n_chunks // workers, (w + 1) * n_chunks // workers):
            _chunk(c, u, y, active, accepted, buf, ints, reals, work)
'''


def module_source(m: int, d: int, bias_ridge: bool, chunk: int) -> str:
    """The whole generated module for sizes m, d."""
    rows = scratch_rows(m, d)
    consts = {"M": m, "D": d, "CH": chunk,
              **{f"R_{name}": off for name, off in rows.items() if name != "LEN"},
              **{name: globals()[name] for name in ARGUMENT_INDICES},
              "S_LEN": state_rows(m, d)["LEN"] * chunk, "T_LEN": rows["LEN"] * chunk}
    return (
        f'"""Generated by resadapt.learning._kernels_batched for m = {m}, d = {d}, '
        f'bias_ridge = {bias_ridge}, chunk = {chunk}; do not edit."""\n\n'
        "import numpy as np\n"
        "from numba import njit, prange\n\n"
        "from resadapt.learning._kernels import _rebuild, _solve\n"
        "from resadapt.learning._layout import MAX_ABS\n\n"
        '_OPTS = {"cache": True, "_nrt": False, "error_model": "numpy"}\n'
        + "".join(f"{name} = {value}\n" for name, value in consts.items())
        + lane_source(m, d, bias_ridge, chunk) + _DRIVER
    )


def step_operations(m: int, d: int, bias_ridge: bool = False) -> dict:
    """Floating-point operations one robot performs in a steady step of the generated kernel
    (every lane accepted its sample into a full window and solves: the functions
    ``lanes_intake``, ``lanes_slide_steady``, ``lanes_solve``), counted in their source: each
    ``+ - *`` on values (not index arithmetic, not the integer lane counts), each ``/`` and
    ``np.sqrt``. Selects, comparisons and copies are not counted. Left out: the exact
    rebuild, two passes over the k samples every ``REBUILD_WINDOWS`` windows (amortized about
    150 / ``REBUILD_WINDOWS`` operations a step at m = d = 6, under 1%)."""
    import ast

    tree = ast.parse(module_source(m, d, bias_ridge, CHUNK))
    wanted = {"lanes_intake", "lanes_slide_steady", "lanes_solve"}
    out = {"add_mul": 0, "div": 0, "sqrt": 0}

    def visit(node, in_index: bool) -> None:
        if isinstance(node, ast.Subscript):
            visit(node.value, in_index)
            visit(node.slice, True)
            return
        if not in_index:
            arith = (ast.Add, ast.Sub, ast.Mult)
            if isinstance(node, ast.BinOp) and isinstance(node.op, arith):
                out["add_mul"] += 1
            elif (isinstance(node, ast.AugAssign) and isinstance(node.op, arith)
                  and not (isinstance(node.target, ast.Name)
                           and node.target.id.startswith("n_"))):  # not the lane counts
                out["add_mul"] += 1
            elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
                out["div"] += 1
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                  and node.func.attr == "sqrt"):
                out["sqrt"] += 1
        for child in ast.iter_child_nodes(node):
            visit(child, in_index)

    for fn in tree.body:
        if isinstance(fn, ast.FunctionDef) and fn.name in wanted:
            for loop in (n for n in fn.body if isinstance(n, ast.For)):
                for stmt in loop.body:
                    visit(stmt, False)
    return out


def work_length(m: int, d: int, k: int, chunk: int) -> int:
    """float64 values of one worker's scratch: the chunk's block, padded samples, rebuild."""
    rebuild = k * (m + d) + 3 * m * m + 3 * m * d + 2 * (m + d) + 3 + d * m
    return scratch_rows(m, d)["LEN"] * chunk + chunk * (m + d) + rebuild


def _cache_dir() -> Path:
    root = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME")
    base = Path(root) if root else Path.home() / ".cache"
    for folder in (base / "resadapt-kernels", Path(tempfile.gettempdir()) / "resadapt-kernels"):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            return folder
        except OSError:
            continue
    raise OSError("no writable folder for the generated batched kernels")


@functools.cache
def batched_kernels(m: int, d: int, bias_ridge: bool, chunk: int):
    """The generated module for (m, d, bias_ridge, chunk), imported from its cached file."""
    source = module_source(m, d, bias_ridge, chunk)
    own = [Path(__file__), Path(__file__).with_name("_kernels.py")]
    digest = hashlib.sha1(source.encode())
    for path in own:
        digest.update(path.read_bytes())
    name = (f"resadapt_batched_m{m}_d{d}_c{chunk}_{'b' if bias_ridge else 'f'}_"
            f"{digest.hexdigest()[:12]}")
    path = _cache_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != source:  # absent, partial or edited
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
