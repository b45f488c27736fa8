"""Small dense QPs: build into an inspectable object, then solve.

    minimize    1/2 x' H x + g' x
    subject to  lower <= A x <= upper      (rows with lower == upper are equalities)
                lb <= x <= ub

Every solve returns a :class:`QPResult`: ``found``, the solution ``x``, ``solve_time_s``, the
solver's ``status`` and ``problem``, the :class:`QuadraticProgram` it solved (qpsolvers'
``Solution.problem``), so a tool that inspects or re-solves QPs never needs to know which
controller built them. Two ways in:

- :func:`solve_qp` solves any :class:`QuadraticProgram` (a fresh result each call);
- :class:`InPlaceQP` holds a fixed-size QP in DAQP's own stacked form: a controller refills its
  arrays every step and :meth:`InPlaceQP.solve` hands them to DAQP's C solver as they are
  (``daqp_quadprog``, found in the extension module by ctypes and called from compiled code, on
  structs that point at the arrays: no conversion and no allocation per call), returning the
  same result object every time.

Solved with DAQP (dual active set, the fastest for our 4-20 variable problems; see
``resadapt bench``) or quadprog. A failed or infeasible solve returns ``found=False``;
it never raises inside a control loop. :func:`daqp_found` is the one test of a DAQP answer.
"""

from __future__ import annotations

import ctypes
import math
import threading
import time
from dataclasses import dataclass, fields, replace

import daqp
import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.extending import intrinsic, register_jitable

from resadapt._compiled import keyed_njit
from resadapt.errors import ShapeError, UnknownChoiceError
from resadapt.sim.mujoco_c import f64_array

# the files this module's kernels compile in (the disk cache's key: resadapt._compiled)
SOURCES = ("control/qp.py", "sim/mujoco_c.py")
_kernel = keyed_njit(*SOURCES)

SOLVERS = ("daqp", "quadprog")


@dataclass
class QuadraticProgram:
    """A dense QP. Any constraint block may be None; absent bounds may also be +-inf."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.g.shape[0]
        if self.H.shape != (n, n):
            raise ShapeError(f"H must be ({n}, {n}), got {self.H.shape}")
        if self.A is not None and self.A.shape[1] != n:
            raise ShapeError(f"A must have {n} columns, got {self.A.shape}")

    @property
    def n_variables(self) -> int:
        return self.g.shape[0]

    @property
    def n_constraints(self) -> int:
        return 0 if self.A is None else self.A.shape[0]

    def copy(self) -> QuadraticProgram:
        """A copy that owns its arrays (an in-place QP's arrays change at the next build)."""
        return replace(self, **{f.name: None if getattr(self, f.name) is None
                                else np.array(getattr(self, f.name)) for f in fields(self)})

    def violation(self, x: np.ndarray) -> float:
        """Largest constraint violation of ``x`` (0 when feasible)."""
        worst = 0.0
        if self.A is not None:
            ax = self.A @ x
            if self.upper is not None:
                worst = max(worst, float(np.max(ax - self.upper, initial=0.0)))
            if self.lower is not None:
                worst = max(worst, float(np.max(self.lower - ax, initial=0.0)))
        if self.ub is not None:
            worst = max(worst, float(np.max(x - self.ub, initial=0.0)))
        if self.lb is not None:
            worst = max(worst, float(np.max(self.lb - x, initial=0.0)))
        return worst


class QPResult:
    """The outcome of one solve.

    ``found``: ``x`` is a finite solution (else ``x`` is None and ``status`` says why);
    ``solve_time_s``: the solver call alone [s]; ``iterations``: the solver's, where it reports
    them; ``problem``: the :class:`QuadraticProgram` that was solved. A plain slotted class
    rather than a dataclass: :class:`InPlaceQP` rewrites one instance every control step.
    """

    __slots__ = ("found", "x", "solve_time_s", "status", "iterations", "problem")

    def __init__(self, found: bool = False, x: np.ndarray | None = None,
                 solve_time_s: float = 0.0, status: str = "", iterations: int = 0,
                 problem: QuadraticProgram | None = None):
        self.found = found
        self.x = x
        self.solve_time_s = solve_time_s
        self.status = status
        self.iterations = iterations
        self.problem = problem

    def copy(self) -> QPResult:
        """A copy that owns its solution and problem (an in-place result is rewritten by the
        next solve)."""
        return QPResult(self.found, None if self.x is None else np.array(self.x),
                        self.solve_time_s, self.status, self.iterations,
                        None if self.problem is None else self.problem.copy())

    def __repr__(self) -> str:
        return (f"QPResult(found={self.found}, status={self.status!r}, "
                f"solve_time_s={self.solve_time_s:.3g}, x={self.x!r})")


@register_jitable
def daqp_accepted(exitflag, finite) -> bool:
    """DAQP's answer is a solution: exit flag 1 (optimal) or 2 (soft optimal), with a finite
    x. The one test of every direct call, from Python (:meth:`InPlaceQP.record_direct`) and
    from compiled steps (the biped's CLF-QP, the A1's whole step), where it compiles inline."""
    return finite and (exitflag == 1 or exitflag == 2)


def daqp_found(x: np.ndarray, exitflag: int) -> bool:
    """Is DAQP's answer a solution: exit flag 1 (optimal) or 2 (soft optimal), and finite?"""
    # the sum is finite iff every entry is (or the entries near 1e308: refused alike); summing
    # the list of floats costs less than any numpy reduction on arrays this small
    return (exitflag == 1 or exitflag == 2) and math.isfinite(sum(x.tolist()))


_DAQP_STATUS: dict[int, str] = {}


def _daqp_status(exitflag: int) -> str:
    """"daqp exitflag N", built once per flag (it is written every control step)."""
    text = _DAQP_STATUS.get(exitflag)
    if text is None:
        text = _DAQP_STATUS[exitflag] = f"daqp exitflag {exitflag}"
    return text


def _refused(exitflag: int) -> str:
    if exitflag == 1 or exitflag == 2:
        return f"daqp exitflag {exitflag}, non-finite solution"
    return _daqp_status(exitflag)


# ------------------------------------------------------------------ DAQP's C solver, directly

_DAQP_SOLVE = daqp.solve  # the wrapper as imported; a replaced one (tests inject faults) is used
_clock = time.perf_counter


class _Problem(ctypes.Structure):
    """DAQP's ``DAQPProblem`` (types.h), followed by spare zeros."""

    _fields_ = [("n", ctypes.c_int), ("m", ctypes.c_int), ("ms", ctypes.c_int),
                ("H", ctypes.c_void_p), ("f", ctypes.c_void_p), ("A", ctypes.c_void_p),
                ("bupper", ctypes.c_void_p), ("blower", ctypes.c_void_p),
                ("sense", ctypes.c_void_p), ("break_points", ctypes.c_void_p),
                ("nh", ctypes.c_int), ("problem_type", ctypes.c_int),
                ("_spare", ctypes.c_char * 256)]


class _Result(ctypes.Structure):
    """DAQP's ``DAQPResult`` (api.h), followed by spare bytes."""

    _fields_ = [("x", ctypes.c_void_p), ("lam", ctypes.c_void_p), ("fval", ctypes.c_double),
                ("soft_slack", ctypes.c_double), ("exitflag", ctypes.c_int),
                ("iter", ctypes.c_int), ("nodes", ctypes.c_int),
                ("solve_time", ctypes.c_double), ("setup_time", ctypes.c_double),
                ("_spare", ctypes.c_char * 256)]


_C_API: list = []  # [(daqp_quadprog, default settings buffer) or None], decided once


def _c_api():
    """DAQP's ``daqp_quadprog`` and its default settings, if this build of daqp passes
    :func:`_same_as_wrapper`; else None (then ``daqp.solve`` is used)."""
    if not _C_API:
        api = None
        try:
            lib = ctypes.CDLL(daqp.__file__)
            quadprog, defaults = lib.daqp_quadprog, lib.daqp_default_settings
            quadprog.argtypes = (ctypes.c_void_p,) * 3
            quadprog.restype = None
            defaults.argtypes = (ctypes.c_void_p,)
            defaults.restype = None
            settings = ctypes.create_string_buffer(4096)  # far above DAQPSettings' size
            defaults(settings)
            api = (quadprog, settings)
            if not _same_as_wrapper(api):
                api = None
        except (OSError, AttributeError):
            api = None
        _C_API.append(api)
    return _C_API[0]


@intrinsic
def _call_c3(typingctx, function, first, second, third):
    """``function(first, second, third)``: a C function ``void f(void*, void*, void*)`` at the
    address ``function``, called with three addresses (all uint64)."""
    sig = types.void(types.uint64, types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        fn_type = ir.FunctionType(ir.VoidType(), [pointer, pointer, pointer])
        fn = builder.inttoptr(args[0], fn_type.as_pointer())
        builder.call(fn, [builder.inttoptr(a, pointer) for a in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


_EXITFLAG_WORD = _Result.exitflag.offset // 4  # int32 words into the result struct
_ITER_WORD = _Result.iter.offset // 4


@_kernel
def _outcome(result_words, x):
    """(exit flag, iterations, x finite) of the solve just made: what :func:`daqp_found`
    decides, x summed in the same order, so the same answers are accepted."""
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i]
    return result_words[_EXITFLAG_WORD], result_words[_ITER_WORD], math.isfinite(total)


@_kernel
def _daqp_call(addresses, result_words, x):
    """``daqp_quadprog(result, problem, settings)`` (the four addresses in ``addresses``), then
    its :func:`_outcome`."""
    _call_c3(addresses[0], addresses[1], addresses[2], addresses[3])
    return _outcome(result_words, x)


class _DirectCall:
    """``daqp_quadprog(result, problem, settings)`` on an :class:`InPlaceQP`'s arrays, made from
    compiled code: one dispatch of three arrays instead of a ctypes call converting three
    arguments, and the acceptance test on x in the same call. The result struct lives in a
    numpy buffer so that the compiled call reads its exit flag and iteration count."""

    def __init__(self, api, H, g, A, bupper, blower, sense, x, lam):
        quadprog, settings = api
        n, m = g.shape[0], bupper.shape[0]
        self.problem = _Problem(n, m, n, H.ctypes.data, g.ctypes.data,
                                A.ctypes.data if A.shape[0] else None,
                                bupper.ctypes.data if m else None,
                                blower.ctypes.data if m else None,
                                sense.ctypes.data if m else None, None, 0, 0)
        words = -(-ctypes.sizeof(_Result) // 8)
        self.memory = np.zeros(words)  # 8-byte aligned, as the struct's doubles need
        self.result = _Result.from_buffer(self.memory)
        self.result.x = x.ctypes.data
        self.result.lam = lam.ctypes.data if m else None
        self.result_words = self.memory.view(np.int32)
        self.addresses = np.array([ctypes.cast(quadprog, ctypes.c_void_p).value,
                                   ctypes.addressof(self.result), ctypes.addressof(self.problem),
                                   ctypes.addressof(settings)], dtype=np.uint64)
        self.x = x

    def __call__(self) -> tuple[int, int, bool]:
        """Solve; (exit flag, iterations, x finite)."""
        return _daqp_call(self.addresses, self.result_words, self.x)


def _same_as_wrapper(api) -> bool:
    """Does the direct call give what ``daqp.solve`` gives, bit for bit, on probe QPs (a
    box-and-row QP like the CLF-QP's, the same with contradictory bounds, one with fixed
    variables and equality rows), and leave the shared settings as they were? Guards against
    a daqp whose structs or behaviour differ from what this call assumes."""
    settings_before = api[1].raw
    rng = np.random.default_rng(0)
    probes = []
    for n, m in ((5, 1), (12, 6)):
        root = rng.normal(size=(n, n))
        H = root @ root.T + np.eye(n)
        g, A = rng.normal(size=n), rng.normal(size=(m, n))
        bupper = np.r_[np.full(n, 0.4), rng.uniform(0.0, 0.2, m)]
        blower = np.r_[np.full(n, -0.4), np.full(m, -np.inf)]
        bupper[n - 1], blower[n - 1] = np.inf, -np.inf
        sense = np.zeros(n + m, dtype=np.intc)
        probes.append((H, g, A, bupper, blower, sense))
        bad = blower.copy()
        bad[0] = 1.0
        probes.append((H, g, A, bupper, bad, sense))
        if n > 5:
            fixed = bupper.copy(), blower.copy(), np.zeros(n + m, dtype=np.intc)
            fixed[0][:3], fixed[1][:3] = 0.0, 0.0
            fixed[1][n], fixed[2][n] = fixed[0][n], 5
            probes.append((H, g, A, *fixed))
    for H, g, A, bupper, blower, sense in probes:
        x, lam = np.full(g.shape[0], np.nan), np.zeros(bupper.shape[0])
        call = _DirectCall(api, H, g, A, bupper, blower, sense, x, lam)
        flag, iterations, _finite = call()
        ref_x, ref_f, ref_flag, info = _DAQP_SOLVE(H, g, A, bupper, blower, sense)
        if (flag != ref_flag or call.result.exitflag != ref_flag
                or iterations != info["iterations"]
                or (ref_flag == 1 and not (np.array_equal(x, ref_x)
                                           and call.result.fval == ref_f))):
            return False
    return api[1].raw == settings_before


def daqp_direct_available() -> bool:
    """Does :class:`InPlaceQP` call DAQP's C solver directly on this installation?"""
    return _c_api() is not None


class InPlaceQP:
    """A QP of fixed size held in DAQP's stacked form, refilled in place and solved as is.

    Arrays (write into them, never rebind them): ``H`` (n, n), ``g`` (n,), ``A`` (m, n), and the
    stacked bounds ``bupper`` / ``blower`` (n + m: the n simple bounds first, then the m rows;
    +-inf where absent, the default) with ``sense`` (0 inequality, the default; 5 equality).
    ``problem`` is a :class:`QuadraticProgram` over views of the same arrays, so it always shows
    the QP as last filled. :meth:`solve` returns ``result``, one :class:`QPResult` rewritten
    by every solve (its ``problem`` is ``problem``): ``result.copy()`` keeps one.
    ``solution`` (n,), if given, is the array DAQP writes the solution into (say, the owner's
    command, which then needs no copy); by default one of this object's.
    """

    def __init__(self, n_variables: int, n_rows: int, solver: str = "daqp",
                 solution: np.ndarray | None = None):
        if solver not in SOLVERS:  # misuse raises here, where the loop cannot hide it
            raise UnknownChoiceError("QP solver", solver, SOLVERS)
        n, m = int(n_variables), int(n_rows)
        self.solver = solver
        self.H = np.zeros((n, n))
        self.g = np.zeros(n)
        self.A = np.zeros((m, n))
        self.bupper = np.full(n + m, np.inf)
        self.blower = np.full(n + m, -np.inf)
        self.sense = np.zeros(n + m, dtype=np.intc)
        if solution is None:
            solution = np.zeros(n)
        elif solution.shape != (n,) or solution.dtype != np.float64 \
                or not solution.flags.c_contiguous:
            raise ShapeError(f"solution must be a contiguous float64 ({n},) array")
        self._x = solution
        self.result = QPResult()
        self._bind()

    def _bind(self) -> None:
        """``problem`` (views of the arrays) and the direct call's structs (raw pointers):
        built here, and again after unpickling rather than pickled."""
        n = self.g.shape[0]
        self.problem = QuadraticProgram(self.H, self.g, self.A,
                                        lower=self.blower[n:], upper=self.bupper[n:],
                                        lb=self.blower[:n], ub=self.bupper[:n])
        self.result.problem = self.problem
        self._args = (self.H, self.g, self.A, self.bupper, self.blower, self.sense)
        api = _c_api() if self.solver == "daqp" else None
        self._lam = np.zeros(self.bupper.shape[0])
        self._direct = None if api is None else _DirectCall(api, *self._args, self._x,
                                                            self._lam)
        self._direct_table = None  # direct_table(), built when first asked for

    def __getstate__(self) -> dict:
        keep = ("solver", "H", "g", "A", "bupper", "blower", "sense", "_x", "result")
        state = {key: self.__dict__[key] for key in keep}
        state["result"] = self.result.copy()
        state["result"].problem = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def solve(self) -> QPResult:
        """Solve the QP as it is filled now; failures come back as ``found=False``.

        ``result.x`` is a buffer of this object, rewritten by the next solve.
        """
        direct = self._direct
        if direct is None or daqp.solve is not _DAQP_SOLVE:
            return self._solve_wrapper() if self.solver == "daqp" else self._solve_other()
        clock = _clock
        t0 = clock()
        exitflag, iterations, finite = direct()
        return self.record_direct(exitflag, iterations, finite, clock() - t0)

    def _solve_wrapper(self) -> QPResult:
        """Through ``daqp.solve`` (the direct call unavailable, or ``daqp.solve`` replaced)."""
        r = self.result
        t0 = _clock()
        try:
            x, _fval, exitflag, info = daqp.solve(*self._args)
        except Exception as exc:  # noqa: BLE001  (runtime failure is data, never raise in the loop)
            r.solve_time_s = _clock() - t0
            r.found, r.x, r.status, r.iterations = False, None, f"daqp error: {exc}", 0
            return r
        r.solve_time_s = _clock() - t0
        if daqp_found(x, exitflag):
            r.found, r.x, r.status = True, x, _daqp_status(exitflag)
        else:
            r.found, r.x, r.status = False, None, _refused(exitflag)
        r.iterations = info.get("iterations", 0) if info.__class__ is dict else 0
        return r

    def _solve_other(self) -> QPResult:
        fresh = solve_qp(self.problem, self.solver)
        r = self.result
        r.found, r.x, r.solve_time_s = fresh.found, fresh.x, fresh.solve_time_s
        r.status, r.iterations = fresh.status, fresh.iterations
        return r

    # -- for a controller that builds and solves in one compiled call ----------------------
    def _usable_direct(self) -> _DirectCall | None:
        """The direct call :meth:`solve` would make, or None (another solver, the direct call
        unavailable, ``daqp.solve`` or this class's ``solve`` replaced)."""
        direct = self._direct
        if (direct is None or daqp.solve is not _DAQP_SOLVE
                or type(self).solve is not _IN_PLACE_SOLVE or "solve" in self.__dict__):
            return None
        return direct

    def direct_operands(self) -> tuple | None:
        """``(addresses, result_words, x)``: what :func:`daqp_call` takes to make the solve
        :meth:`solve` would make, from inside another compiled kernel (a controller that
        builds its QP and solves it in one call); None when :meth:`solve` would not make
        that call (another solver, the direct call unavailable, ``daqp.solve`` or this
        class's ``solve`` replaced, as tests that inject failures do). After such a call,
        :meth:`record_direct` fills ``result``."""
        direct = self._usable_direct()
        if direct is None:
            return None
        return direct.addresses, direct.result_words, direct.x

    def direct_table(self) -> np.ndarray | None:
        """The operands of :meth:`direct_operands` as one int64 array of addresses (layout
        ``D_*``) for :func:`daqp_call_table`, or None when :meth:`direct_operands` is None.
        The addresses stay valid while this object lives (its arrays are never rebound; an
        unpickled copy builds its own)."""
        direct = self._usable_direct()
        if direct is None:
            return None
        table = self._direct_table
        if table is None:
            table = self._direct_table = np.array(
                [*(int(a) for a in direct.addresses), direct.x.ctypes.data, direct.x.shape[0]],
                dtype=np.int64)
        return table

    def record_direct(self, exitflag: int, iterations: int, finite: bool,
                      solve_time_s: float) -> QPResult:
        """``result`` for a solve made through :meth:`direct_operands` (what
        :func:`daqp_call` returned, and the time the caller measured), as :meth:`solve`
        fills it."""
        r = self.result
        r.solve_time_s = solve_time_s
        if daqp_accepted(exitflag, finite):
            r.found, r.x, r.status = True, self._x, _daqp_status(exitflag)
        else:
            r.found, r.x, r.status = False, None, _refused(exitflag)
        r.iterations = iterations
        return r


# DAQP's direct call, for compiled code that builds its QP first (InPlaceQP.direct_operands)
daqp_call = _daqp_call
_IN_PLACE_SOLVE = InPlaceQP.solve  # the class's own, to see a replaced one

# layout of InPlaceQP.direct_table(): daqp_quadprog, the result struct, the problem struct,
# the settings, the solution x (n doubles), n
(D_FUNCTION, D_RESULT, D_PROBLEM, D_SETTINGS, D_X, D_N, D_SIZE) = range(7)


@intrinsic
def _i32_at(typingctx, address):
    """The int64 ``address`` as an ``int32*``."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(32).as_pointer())

    return types.CPointer(types.int32)(types.int64), codegen


@_kernel
def daqp_call_table(table):
    """:func:`daqp_call` with its operands as the addresses of :meth:`InPlaceQP.direct_table`
    (one int64 array: a compiled caller passes one argument instead of three)."""
    x = f64_array(table[D_X], table[D_N])
    words = carray(_i32_at(table[D_RESULT]), _ITER_WORD + 1)
    _call_c3(np.uint64(table[D_FUNCTION]), np.uint64(table[D_RESULT]),
             np.uint64(table[D_PROBLEM]), np.uint64(table[D_SETTINGS]))
    return _outcome(words, x)


class InPlaceQPBuilder:
    """Base of a controller's QP that refills one :class:`InPlaceQP` (``self._qp``) each step:
    what every such QP shows of its last build and solve."""

    _qp: InPlaceQP

    @property
    def problem(self) -> QuadraticProgram:
        """The QP as last built (views of the arrays the next build overwrites)."""
        return self._qp.problem

    @property
    def in_place(self) -> InPlaceQP:
        """The :class:`InPlaceQP` every solve goes through, whichever of the builder's methods
        the controller calls: a tool that wraps its ``solve`` sees every solve."""
        return self._qp

    @property
    def result(self) -> QPResult:
        """The last solve's result."""
        return self._qp.result


# -------------------------------------------------------------------- any QuadraticProgram

_EMPTY_ROWS: dict[int, np.ndarray] = {}
_WORK = threading.local()  # per-thread DAQP bound/sense buffers (by size) and inf vectors
_F64 = np.dtype(np.float64)


def _vector(x) -> np.ndarray:
    """``x`` as a float64 array (no copy when it already is one)."""
    if x.__class__ is np.ndarray and x.dtype is _F64:
        return x
    return np.ascontiguousarray(x, dtype=float).reshape(-1)


@_kernel
def _pack_daqp(lb, ub, lower, upper, bu, bl, sense):
    """DAQP's stacked bounds [simple; rows] and senses (5 = equality row), in one call."""
    n = lb.shape[0]
    for i in range(n):
        bu[i] = ub[i]
        bl[i] = lb[i]
        sense[i] = 0
    for i in range(lower.shape[0]):
        bu[n + i] = upper[i]
        bl[n + i] = lower[i]
        sense[n + i] = 5 if lower[i] == upper[i] else 0


def _thread_cache() -> dict:
    try:
        return _WORK.cache
    except AttributeError:
        _WORK.cache = {}
        return _WORK.cache


def _inf(n: int, sign: float) -> np.ndarray:
    """A read-only vector of n times ``sign * inf`` (absent bounds), cached per thread."""
    cache = _thread_cache()
    arr = cache.get((n, sign))
    if arr is None:
        arr = cache[(n, sign)] = np.full(n, sign * np.inf)
        arr.flags.writeable = False
    return arr


_REUSE = object()


def _new_bounds(size: int):
    return np.empty(size), np.empty(size), np.empty(size, dtype=np.intc)


def daqp_arrays(qp: QuadraticProgram, out=None):
    """``(H, f, A, bupper, blower, sense)``: the arguments of ``daqp.solve`` for ``qp``.

    The stacked bounds go into ``out`` (preallocated ``bupper, blower, sense``) if given,
    else into fresh arrays.
    """
    n = qp.g.shape[0]
    A = qp.A
    if A is None:
        A = _EMPTY_ROWS.get(n)
        if A is None:
            A = _EMPTY_ROWS[n] = np.zeros((0, n))
    m = A.shape[0]
    lb, ub, lower, upper = qp.lb, qp.ub, qp.lower, qp.upper
    lb = _inf(n, -1.0) if lb is None else _vector(lb)
    ub = _inf(n, 1.0) if ub is None else _vector(ub)
    lower = _inf(m, -1.0) if lower is None else _vector(lower)
    upper = _inf(m, 1.0) if upper is None else _vector(upper)
    if out is None:
        out = _new_bounds(n + m)
    elif out is _REUSE:
        cache = _thread_cache()
        out = cache.get(n + m)
        if out is None:
            out = cache[n + m] = _new_bounds(n + m)
    bu, bl, sense = out
    _pack_daqp(lb, ub, lower, upper, bu, bl, sense)
    return qp.H, qp.g, A, bu, bl, sense


def _solve_daqp(qp: QuadraticProgram) -> QPResult:
    """DAQP on any QP: +-inf bounds are absent to it, the simple bounds are the first n
    entries of its bound vectors, rows with lower == upper equalities (sense 5). The stacked
    bounds live in per-thread buffers reused across calls (DAQP does not keep them)."""
    clock = time.perf_counter
    args = daqp_arrays(qp, _REUSE)
    t0 = clock()
    try:
        x, _fval, exitflag, info = daqp.solve(*args)
    except Exception as exc:  # noqa: BLE001  (runtime failure is data, never raise in the loop)
        return QPResult(False, None, clock() - t0, f"daqp error: {exc}", problem=qp)
    dt = clock() - t0
    iterations = info.get("iterations", 0) if info.__class__ is dict else 0
    if daqp_found(x, exitflag):
        return QPResult(True, x, dt, _daqp_status(exitflag), iterations, qp)
    return QPResult(False, None, dt, _refused(exitflag), iterations, qp)


def quadprog_arrays(qp: QuadraticProgram):
    """``(G, a, C, b, meq)``: the arguments of ``quadprog.solve_qp`` for ``qp``.

    quadprog solves min 1/2 x'Gx - a'x s.t. C'x >= b, the first ``meq`` columns as
    equalities. Rows (and simple bounds) with lower == upper become equalities, every other
    finite side one inequality column.
    """
    n = qp.n_variables
    eye = np.eye(n)
    blocks = [(eye, qp.lb, qp.ub)]
    if qp.A is not None:
        blocks.insert(0, (qp.A, qp.lower, qp.upper))
    eq_c, eq_b, in_c, in_b = [], [], [], []
    for rows, lo, up in blocks:
        m = rows.shape[0]
        lo = np.full(m, -np.inf) if lo is None else np.asarray(lo, dtype=float)
        up = np.full(m, np.inf) if up is None else np.asarray(up, dtype=float)
        has_lo, has_up = np.isfinite(lo), np.isfinite(up)
        eq = has_lo & has_up & (np.abs(up - lo) <= 1e-12)
        has_lo &= ~eq
        has_up &= ~eq
        eq_c.append(rows[eq])
        eq_b.append(lo[eq])
        in_c += [rows[has_lo], -rows[has_up]]
        in_b += [lo[has_lo], -up[has_up]]
    C = np.concatenate(eq_c + in_c).T
    b = np.concatenate(eq_b + in_b)
    meq = sum(c.shape[0] for c in eq_c)
    return qp.H, -qp.g, np.ascontiguousarray(C), b, meq


def _solve_quadprog(qp: QuadraticProgram) -> QPResult:
    import quadprog

    args = quadprog_arrays(qp)
    t0 = time.perf_counter()
    try:
        x = quadprog.solve_qp(*args)[0]
        found = math.isfinite(x @ x)
        status = "optimal" if found else "non-finite"
    except ValueError as exc:  # quadprog signals infeasibility / non-PD H this way
        x, found, status = None, False, str(exc)
    dt = time.perf_counter() - t0
    return QPResult(found, x if found else None, dt, status, problem=qp)


def solve_qp(qp: QuadraticProgram, solver: str = "daqp") -> QPResult:
    """Solve ``qp``; failures come back as ``found=False`` with the solver's status."""
    if solver == "daqp":
        return _solve_daqp(qp)
    if solver == "quadprog":
        return _solve_quadprog(qp)
    raise UnknownChoiceError("QP solver", solver, SOLVERS)
