"""What the package's compiled (numba) kernels share: their disk cache keyed on the sources
they compile in (:func:`keyed_njit`), a lock on numba's cache index (below), and
:func:`clock_ns`, the monotonic clock a kernel reads to time its own phases
(:class:`resadapt.sim.profile.StampProfiler`).

numba's disk cache checks only the time stamp of the file a cached kernel is defined in, while
a kernel's machine code holds its callees' code and the constants it reads from other modules:
after an edit to ``learning/_kernels.py`` a cached ``_step_kernels.update_kernel``, or the
biped's whole control step, would keep running the old code (fresh clones are fine; a
developer's cache is not). A kernel made by :func:`keyed_njit` adds :func:`sources_checksum`
of the files it compiles in to its cache index key, so an edit to any of them compiles it anew
(an edit to none loads it as before). Each compiled module lists those files as its
``SOURCES``: its own file, the files whose constants it reads, and the ``SOURCES`` of the
modules whose kernels it calls (transitive by construction).
"""

from __future__ import annotations

import ctypes
import functools
import os
import time
import zlib
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX
    fcntl = None

PACKAGE = Path(__file__).resolve().parent


def sources_checksum(*patterns: str) -> int:
    """A checksum (crc32) of the package's files matching ``patterns`` (globs relative to the
    package, e.g. ``"learning/_*.py"``), in the order given, each pattern's files sorted."""
    files = [path for pattern in patterns for path in sorted(PACKAGE.glob(pattern))]
    if not files:
        raise FileNotFoundError(f"no package file matches {patterns!r}")
    return zlib.crc32(b"".join(path.read_bytes() for path in files))


@functools.cache
def _checksum(patterns: tuple) -> int:
    return sources_checksum(*patterns)


try:
    from numba.core.caching import FunctionCache
except ImportError:  # another numba layout: the plain disk cache (time stamps only)
    FunctionCache = None


if FunctionCache is not None:
    class KeyedCache(FunctionCache):
        """numba's disk cache of one function (the class ``Dispatcher.enable_caching``
        installs), its index key extended by ``key``. It saves and loads through numba's
        ``IndexDataCacheFile``, so under the index lock below."""

        def __init__(self, py_func, key: int):
            self._key = int(key)
            super().__init__(py_func)

        def _index_key(self, sig, codegen):
            return (*super()._index_key(sig, codegen), self._key)
else:
    KeyedCache = None


def keyed_dispatcher(py_func, key: int, signatures=None, **options):
    """``numba.njit(signatures, cache=True, **options)(py_func)`` with its cache entries keyed
    on ``key`` too (an int, e.g. a :func:`sources_checksum`). With ``signatures`` it compiles
    (or loads) them now and compiles no others, as ``njit(signatures)`` does. Without numba's
    ``FunctionCache`` (another numba layout), the plain ``cache=True``."""
    import numba
    from numba.core import typeinfer

    if KeyedCache is None:
        return numba.njit(signatures, cache=True, **options)(py_func)
    dispatcher = numba.njit(**options)(py_func)
    dispatcher._cache = KeyedCache(py_func, key)
    if signatures is not None:
        with typeinfer.register_dispatcher(dispatcher):
            for sig in signatures:
                dispatcher.compile(sig)
        dispatcher.disable_compile()
    return dispatcher


def keyed_njit(*sources: str, **options):
    """The decorator of a cached kernel that compiles in code or constants from the package's
    files matching ``sources`` (globs as for :func:`sources_checksum`; the kernel's own file
    among them): ``numba.njit(cache=True, **options)``, its disk cache keyed on their checksum
    (read once per process and source list). ``signatures=[...]`` compiles eagerly as
    ``njit(signatures)``. Usage: ``kernel = keyed_njit(*SOURCES, error_model="numpy")``, then
    ``@kernel`` or ``kernel(py_func)`` (a kernel factory's closures too: numba keys those on
    their cells as well)."""
    if not sources:
        raise ValueError("keyed_njit needs the kernel's source files")
    if "cache" in options:
        raise ValueError("keyed_njit always caches; drop cache=")
    sources = tuple(dict.fromkeys(sources))  # each file once, in first-listed order
    key = _checksum(sources)
    signatures = options.pop("signatures", None)

    def decorate(py_func):
        return keyed_dispatcher(py_func, key, signatures, **options)

    decorate.key = key
    decorate.sources = tuple(sources)
    return decorate


# numba's disk cache keeps one index file per function: every specialisation of it (each
# signature; each closure of a kernel factory, such as the residual step's update for every
# shape) is an entry mapping its key to a numbered data file. ``save`` reads the index, picks
# the first free number, writes the index and then the data, without a lock: two processes
# compiling two specialisations at once (two test workers, two sweep workers on a fresh clone)
# can both take number 1, and the index then points one key at the other's machine code, which
# a later process loads and runs: a kernel of another shape, silently (measured: a clean-clone
# test run whose biped residual stopped learning). Each save and load below holds an exclusive
# lock on a file beside the index, so the read-modify-write and the read are whole.
def _locked(method):
    @functools.wraps(method)
    def call(self, *args):
        try:
            fd = os.open(self._index_path + ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:  # a read-only cache directory: numba falls back on its own
            return method(self, *args)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            return method(self, *args)
        finally:
            os.close(fd)  # releases the lock

    call.locked = True
    return call


def lock_numba_cache() -> bool:
    """Serialise numba's cache index updates across processes (see above); True once done.
    Installed when the package's compiled modules are imported (learning, control, sim,
    robots); a no-op without ``fcntl`` (not POSIX) or numba."""
    if fcntl is None:
        return False
    try:
        from numba.core import caching
    except ImportError:
        return False
    cls = caching.IndexDataCacheFile
    if not getattr(cls.save, "locked", False):
        cls.save = _locked(cls.save)
        cls.load = _locked(cls.load)
    return True


lock_numba_cache()


# -- a clock for compiled code ---------------------------------------------------------------
# clock_gettime(CLOCK_MONOTONIC), the clock of time.monotonic_ns, called from the compiled code
# itself: glibc answers it in user space (the vDSO; no system call with the TSC clock source),
# so a kernel can stamp its phase boundaries for tens of nanoseconds each. The call is emitted
# as a plain external call by name (an intrinsic below), which the JIT links against the
# process's libc when the machine code loads: nothing process-specific (no function pointer,
# as a ctypes callee would bake in) enters the code, so kernels calling it cache on disk.
import numba  # noqa: E402  (after the lock above is installed)
from llvmlite import ir  # noqa: E402
from numba import types  # noqa: E402
from numba.core import cgutils  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

CLOCK_MONOTONIC = getattr(time, "CLOCK_MONOTONIC", None)
# struct timespec {time_t tv_sec; long tv_nsec;}: two C longs on the LP64 POSIX systems
_LONG_BITS = 8 * ctypes.sizeof(ctypes.c_long)


@intrinsic
def _monotonic_ns(typingctx):
    """clock_gettime(CLOCK_MONOTONIC) as int64 nanoseconds (tv_sec * 1e9 + tv_nsec)."""
    if CLOCK_MONOTONIC is None:  # not POSIX: no clock_gettime to call
        return None
    sig = types.int64()

    def codegen(context, builder, signature, args):
        i32, i64, long_t = ir.IntType(32), ir.IntType(64), ir.IntType(_LONG_BITS)
        timespec = ir.LiteralStructType([long_t, long_t])
        fnty = ir.FunctionType(i32, [i32, timespec.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(fn, [ir.Constant(i32, CLOCK_MONOTONIC), ts])
        sec = builder.sext(builder.load(cgutils.gep_inbounds(builder, ts, 0, 0)), i64)
        nsec = builder.sext(builder.load(cgutils.gep_inbounds(builder, ts, 0, 1)), i64)
        return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

    return sig, codegen


@numba.njit(cache=True)
def clock_ns():
    """The monotonic clock [ns, int64] of ``time.monotonic_ns``, read from compiled code (a
    kernel calls it between its phases; about 20-40 ns a call on Linux, see
    ``clock_cost_ns``) or from Python (through numba's dispatch, ~0.2 us: use
    ``time.monotonic_ns`` there). Differences of two readings are elapsed nanoseconds."""
    return _monotonic_ns()


@numba.njit(cache=True)
def _clock_loop_ns(n):
    t0 = clock_ns()
    for _ in range(n - 1):
        clock_ns()
    return clock_ns() - t0


def clock_cost_ns(calls: int = 20_000, repeats: int = 5) -> float:
    """The cost [ns] of one :func:`clock_ns` call inside compiled code: the fastest of
    ``repeats`` timed loops of ``calls`` calls, divided by the calls (warm caches: a kernel's
    first stamp after the plant's step may take longer)."""
    _clock_loop_ns(2)  # compile or load
    return min(_clock_loop_ns(calls) for _ in range(repeats)) / calls


@intrinsic
def _store_i64(typingctx, address, index, value):
    """``((int64 *) address)[index] = value``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        base = builder.inttoptr(args[0], i64.as_pointer())
        builder.store(args[2], builder.gep(base, [args[1]]))
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True)
def stamp(stamps, index):
    """Write :func:`clock_ns` into entry ``index`` of the int64 array at address ``stamps``
    (a :class:`~resadapt.sim.profile.StampProfiler`'s ``address``, kept in a kernel's table);
    with ``stamps`` 0 (not profiling), nothing: no clock call, one branch."""
    if stamps != 0:
        _store_i64(stamps, index, clock_ns())
