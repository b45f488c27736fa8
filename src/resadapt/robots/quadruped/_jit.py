"""``kernel``: ``numba.njit(cache=True)`` for the A1's compiled code, its disk cache keyed on
the sources every A1 kernel compiles in.

numba's disk cache checks only the time stamp of the file a cached kernel is defined in, and a
kernel's machine code holds its callees' (and the constants it reads from other modules): an
edit to ``kinematics.py`` would leave the cached ``estimator.exact_state``, and through it the
controller's step, running the old leg kinematics in a developer's cache. The package's other
kernels key each module's kernels on the files that module compiles in
(:func:`resadapt._compiled.keyed_njit`); the A1's kernels, linked into each other along one
chain, share one key instead: every A1 kernel, wherever it is defined, adds
:data:`FINGERPRINT` to its cache index key, so an edit to any file below recompiles them all
(one compile of the A1's kernels, ~1 min, instead of stale code).
"""

from __future__ import annotations

from resadapt._compiled import keyed_dispatcher, sources_checksum

# every file whose code or constants the A1's kernels compile in (their own files included:
# one edit recompiles the whole chain, whose parts are linked into each other); of the
# learning kernels, the residual step's and the sliding window's (not the batched learner's)
SOURCES = (
    "robots/quadruped/actuation.py", "robots/quadruped/body.py",
    "robots/quadruped/constants.py", "robots/quadruped/controller.py",
    "robots/quadruped/estimator.py", "robots/quadruped/kinematics.py",
    "robots/quadruped/packed.py", "robots/quadruped/roll_split.py",
    "robots/quadruped/stance_qp.py", "robots/quadruped/swing.py", "robots/quadruped/_jit.py",
    "control/gait.py", "control/qp.py", "learning/_kernels.py", "learning/_layout.py",
    "learning/_step_kernels.py", "learning/_step_layout.py", "learning/_split_kernels.py",
    "learning/accel.py", "learning/split.py", "sim/mujoco_c.py", "_compiled.py")
FINGERPRINT = sources_checksum(*SOURCES)


def kernel(py_func, key: int | None = None):
    """``numba.njit(cache=True)(py_func)``, its cache entries keyed on ``key`` too (default
    :data:`FINGERPRINT`): :func:`resadapt._compiled.keyed_dispatcher`."""
    return keyed_dispatcher(py_func, FINGERPRINT if key is None else int(key))
