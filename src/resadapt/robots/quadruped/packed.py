"""Packed buffers: the per-step arrays of one object as views of one float array.

A call into a compiled (numba) kernel unboxes every array argument, at a cost of a fraction of
a microsecond each: a kernel reading a dozen small arrays spends more time entering than
computing. So the objects of the control step (the estimated state, the gait schedule, the
controller, the stance QP) keep their small arrays as views of one buffer each, their public
attributes unchanged, and a kernel receives the buffer once and carves the same views out of
it (slicing a contiguous array inside compiled code costs nothing). docs/quadruped.md
("Speed") says which kernels the step runs.
"""

from __future__ import annotations


def offsets(*sizes: int) -> tuple[int, ...]:
    """The start of each block of a buffer holding blocks of ``sizes`` (in that order), then
    the buffer's total size: ``offsets(9, 3) == (0, 9, 12)``."""
    out, at = [], 0
    for size in sizes:
        out.append(at)
        at += int(size)
    return (*out, at)
