"""MuJoCo's C functions called from numba-compiled code, on the Python bindings' model and data.

Why: a call through the Python bindings costs 0.5-1 us of argument conversion, more than the
work for a small model (a 6-body ``mj_kinematics`` computes in ~1 us), and a control step
that calls MuJoCo between compiled kernels pays a numba dispatch (~1 us) per kernel on top.
A compiled kernel can instead call the functions libmujoco exports directly, with the
struct pointers of the bindings' objects (``MjModel._address``, ``MjData._address``):

    table = pointer_table(model, data, ("qpos", "qvel"))   # None: not available here
    ...
    @numba.njit
    def kernel(table, ...):
        call(table[F_KINEMATICS], table[MODEL], table[DATA])

It is the library the bindings themselves loaded (the file next to the ``mujoco`` package;
the dynamic loader maps one copy per process), so the warning handler set through the
bindings (``sim.loop.CapturedWarnings``) sees these calls' warnings, and the machine code is
the same: results equal the bindings' bit for bit. Addresses are runtime values in an int64
table, never compiled in, so the kernels cache on disk like every other. A fatal MuJoCo error
(``mju_error``) inside such a call would not become a Python exception; the functions used
here raise none for a fixed, valid model (no allocation beyond the data's own arena).

The table holds: the model and data pointers, the data arrays asked for (their addresses:
read and written in a kernel with :func:`f64_array`), and every function of
:data:`FUNCTIONS`, at the indices the module's constants give.
"""

from __future__ import annotations

import ctypes
import glob
import os

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

# void f(const mjModel*, mjData*) unless noted
FUNCTIONS = (
    "mj_kinematics",  # positions and orientations of bodies, geoms, sites
    "mj_comPos",  # centres of mass, cdof
    "mj_makeM",  # the joint-space inertia qM (composite rigid bodies)
    "mj_factorM",  # its L'DL factor qLD
    "mj_comVel",  # cvel, cdof_dot
    "mj_rne",  # (m, d, int flg_acc, mjtNum* result): inverse dynamics; flg_acc 0: bias forces
    "mj_solveM",  # (m, d, mjtNum* x, const mjtNum* y, int n): x = M^-1 y, n rows
)
MODEL, DATA = 0, 1
(F_KINEMATICS, F_COM_POS, F_MAKE_M, F_FACTOR_M, F_COM_VEL, F_RNE,
 F_SOLVE_M) = range(2, 2 + len(FUNCTIONS))
FIRST_ARRAY = 2 + len(FUNCTIONS)  # the data arrays follow, in the order asked for

_LIBRARY: list = []  # [ctypes.CDLL or None], decided once


def library() -> ctypes.CDLL | None:
    """The MuJoCo shared library the ``mujoco`` bindings use, or None when it cannot be found
    beside the package or is another version than the bindings'."""
    if not _LIBRARY:
        import mujoco

        lib = None
        here = os.path.dirname(mujoco.__file__)
        for path in sorted(glob.glob(os.path.join(here, "libmujoco*"))):
            try:
                candidate = ctypes.CDLL(path)
                version = candidate.mj_versionString
                version.restype = ctypes.c_char_p
                if version().decode() == mujoco.mj_versionString() and all(
                        hasattr(candidate, name) for name in FUNCTIONS):
                    lib = candidate
                    break
            except (OSError, AttributeError):
                continue
        _LIBRARY.append(lib)
    return _LIBRARY[0]


def pointer_table(model, data, arrays: tuple[str, ...] = ()) -> np.ndarray | None:
    """The int64 table of ``model``'s and ``data``'s pointers, ``data``'s arrays named in
    ``arrays`` (float64 fields of MjData, e.g. ``"qpos"``) and :data:`FUNCTIONS`; None when
    the library is not available (callers then use the bindings). Valid while ``model`` and
    ``data`` live: keep them referenced beside the table."""
    lib = library()
    if lib is None:
        return None
    table = [model._address, data._address]
    table += [ctypes.cast(getattr(lib, name), ctypes.c_void_p).value for name in FUNCTIONS]
    for name in arrays:
        field = getattr(data, name)
        if field.dtype != np.float64 or not field.flags.c_contiguous:
            raise TypeError(f"MjData.{name} is not a contiguous float64 array")
        table.append(field.ctypes.data)
    return np.array(table, dtype=np.int64)


_I8P = ir.IntType(8).as_pointer()
_I32 = ir.IntType(32)


def _function(builder, address, arg_types):
    fnty = ir.FunctionType(ir.VoidType(), arg_types)
    return builder.inttoptr(address, fnty.as_pointer())


@intrinsic
def call(typingctx, fn, model, data):
    """``fn(model, data)`` for a ``void f(const mjModel*, mjData*)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f, m, d = args
        builder.call(_function(builder, f, [_I8P, _I8P]),
                     [builder.inttoptr(m, _I8P), builder.inttoptr(d, _I8P)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_rne(typingctx, fn, model, data, flg_acc, result):
    """``mj_rne(model, data, flg_acc, result)``; ``result`` an int64 address of nv doubles."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f, m, d, flg, out = args
        builder.call(_function(builder, f, [_I8P, _I8P, _I32, _I8P]),
                     [builder.inttoptr(m, _I8P), builder.inttoptr(d, _I8P),
                      builder.trunc(flg, _I32), builder.inttoptr(out, _I8P)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_solve_m(typingctx, fn, model, data, x, y, n):
    """``mj_solveM(model, data, x, y, n)``: x = M^-1 y for ``n`` rows of nv (C-contiguous
    float64 arrays, ``x`` written)."""
    if not (isinstance(x, types.Array) and isinstance(y, types.Array)):
        return None
    sig = types.void(types.int64, types.int64, types.int64, x, y, types.int64)

    def codegen(context, builder, signature, args):
        f, m, d, xv, yv, count = args
        xp = context.make_array(signature.args[3])(context, builder, xv).data
        yp = context.make_array(signature.args[4])(context, builder, yv).data
        builder.call(_function(builder, f, [_I8P, _I8P, _I8P, _I8P, _I32]),
                     [builder.inttoptr(m, _I8P), builder.inttoptr(d, _I8P),
                      builder.bitcast(xp, _I8P), builder.bitcast(yp, _I8P),
                      builder.trunc(count, _I32)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def f64_pointer(typingctx, address):
    """The int64 ``address`` as a ``float64*`` (for ``numba.carray(ptr, shape)``)."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

    return sig, codegen


@numba.njit(cache=True)
def f64_array(address, n):
    """The ``n`` doubles at ``address`` (a data array's table entry) as an array view."""
    return numba.carray(f64_pointer(address), n)


@intrinsic
def bool_pointer(typingctx, address):
    """The int64 ``address`` as a pointer to numpy booleans (one byte each)."""
    sig = types.CPointer(types.boolean)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_data_type(types.boolean).as_pointer())

    return sig, codegen


@numba.njit(cache=True)
def f64_matrix(address, rows, cols):
    """The ``rows`` x ``cols`` doubles (C order) at ``address`` as an array view."""
    return numba.carray(f64_pointer(address), (rows, cols))


@numba.njit(cache=True)
def bool_matrix(address, rows, cols):
    """The ``rows`` x ``cols`` numpy booleans (C order) at ``address`` as an array view."""
    return numba.carray(bool_pointer(address), (rows, cols))


def address(array: np.ndarray) -> int:
    """The address of a C-contiguous array's first element, for a table that compiled code
    reads with :func:`f64_array` and its kin: the array must outlive the table."""
    if not array.flags.c_contiguous:
        raise TypeError("a table entry needs a C-contiguous array")
    return array.ctypes.data


@intrinsic
def i64_pointer(typingctx, address):
    """The int64 ``address`` as an ``int64*`` (for ``numba.carray(ptr, shape)``)."""
    sig = types.CPointer(types.int64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(64).as_pointer())

    return sig, codegen


@numba.njit(cache=True)
def i64_array(address, n):
    """The ``n`` int64 values at ``address`` as an array view (an int64 array's address kept
    in a table, as :func:`f64_array` for doubles)."""
    return numba.carray(i64_pointer(address), n)
