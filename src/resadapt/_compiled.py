"""What the package's compiled (numba) kernels share: the cache key of a kernel that compiles
in code from other files.

numba's disk cache checks only the time stamp of the file a cached kernel is defined in. A
kernel whose machine code holds callees from other files (the biped's whole control step, the
split residual's step) would keep running their old code after an edit there; such a kernel
captures :func:`sources_checksum` of those files, which numba's cache key includes.
"""

from __future__ import annotations

import zlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def sources_checksum(*patterns: str) -> int:
    """A checksum (crc32) of the package's files matching ``patterns`` (globs relative to the
    package, e.g. ``"learning/_*.py"``), in the order given, each pattern's files sorted."""
    files = [path for pattern in patterns for path in sorted(PACKAGE.glob(pattern))]
    if not files:
        raise FileNotFoundError(f"no package file matches {patterns!r}")
    return zlib.crc32(b"".join(path.read_bytes() for path in files))
