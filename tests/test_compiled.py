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
