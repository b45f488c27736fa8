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
