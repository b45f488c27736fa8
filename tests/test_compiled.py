"""The cache key of kernels that compile in code from other files (resadapt._compiled)."""

from __future__ import annotations

import zlib

import pytest

from resadapt._compiled import PACKAGE, sources_checksum


def test_checksum_is_of_the_matching_files_in_order():
    files = sorted(PACKAGE.glob("learning/_*.py"))
    assert len(files) > 1
    assert sources_checksum("learning/_*.py") == zlib.crc32(
        b"".join(p.read_bytes() for p in files))
    one, two = "sim/mujoco_c.py", "learning/_kernels.py"
    assert sources_checksum(one, two) != sources_checksum(two, one)
    assert sources_checksum(one, two) != sources_checksum(one)


def test_a_pattern_matching_nothing_is_an_error():
    with pytest.raises(FileNotFoundError, match="no package file"):
        sources_checksum("no/such/*.py")


def test_numba_cache_index_updates_wait_for_each_other(tmp_path):
    """A cache save holds the index's lock: another holder makes it wait (two processes can no
    longer number two specialisations' machine code alike)."""
    import fcntl
    import os
    import threading

    from numba.core import caching

    import resadapt.learning._kernels  # noqa: F401  (installs the lock)

    assert caching.IndexDataCacheFile.save.locked and caching.IndexDataCacheFile.load.locked
    cache = caching.IndexDataCacheFile(str(tmp_path), "kernel", "stamp")
    held = os.open(os.path.join(str(tmp_path), "kernel.nbi.lock"), os.O_RDWR | os.O_CREAT)
    fcntl.flock(held, fcntl.LOCK_EX)
    saved = threading.Event()
    worker = threading.Thread(target=lambda: (cache.save("key", b"code"), saved.set()))
    worker.start()
    assert not saved.wait(0.5)  # waits for the other holder
    os.close(held)
    assert saved.wait(30)
    worker.join()
    assert cache.load("key") == b"code"


def test_clock_ns_is_the_monotonic_clock():
    """clock_ns reads time.monotonic_ns's clock: bracketed by it, and advancing as it does."""
    import time

    from resadapt._compiled import clock_ns

    clock_ns()  # compile or load first
    m0 = time.monotonic_ns()
    k0 = clock_ns()
    m1 = time.monotonic_ns()
    time.sleep(0.02)
    m2 = time.monotonic_ns()
    k1 = clock_ns()
    m3 = time.monotonic_ns()
    assert isinstance(k0, int)
    assert m0 <= k0 <= m1 and m2 <= k1 <= m3
    assert m2 - m1 <= k1 - k0 <= m3 - m0


def test_clock_ns_is_monotone_inside_compiled_code():
    import numba
    import numpy as np

    from resadapt._compiled import clock_cost_ns, clock_ns

    @numba.njit
    def readings(n):
        out = np.empty(n, dtype=np.int64)
        for i in range(n):
            out[i] = clock_ns()
        return out

    values = readings(10_000)
    assert (np.diff(values) >= 0).all() and values[-1] > values[0]
    assert 0.0 < clock_cost_ns(calls=1000, repeats=2) < 1e5


def test_kernels_calling_clock_ns_load_from_the_disk_cache(tmp_path):
    """No process-specific address in the machine code: a fresh process loads the cached
    kernel instead of compiling it."""
    import os
    import subprocess
    import sys

    code = ("from resadapt._compiled import _clock_loop_ns as f; f(3); "
            "print(sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))")
    env = dict(os.environ, PYTHONPATH=str(PACKAGE.parent), NUMBA_CACHE_DIR=str(tmp_path))
    runs = [subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    assert runs[0] == ["0", "1"]  # compiled and saved in the empty cache
    assert runs[1] == ["1", "0"]  # loaded


def test_stamp_writes_the_clock_into_its_entry_unless_the_address_is_zero():
    import time

    import numpy as np

    from resadapt._compiled import stamp

    stamps = np.zeros(3, dtype=np.int64)
    stamp(0, 1)  # not profiling: nothing written anywhere
    before = time.monotonic_ns()
    stamp(stamps.ctypes.data, 1)
    assert stamps[0] == 0 and stamps[2] == 0
    assert before <= stamps[1] <= time.monotonic_ns()
