"""What the package's compiled (numba) kernels share: the cache key of a kernel that compiles
in code from other files, and a lock on numba's cache index (below).

numba's disk cache checks only the time stamp of the file a cached kernel is defined in. A
kernel whose machine code holds callees from other files (the biped's whole control step, the
split residual's step) would keep running their old code after an edit there; such a kernel
captures :func:`sources_checksum` of those files, which numba's cache key includes.
"""

from __future__ import annotations

import functools
import os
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
