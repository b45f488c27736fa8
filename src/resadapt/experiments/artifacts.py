"""Run folders: atomic writes of JSON and time series, and careful reading back."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from resadapt.errors import ResadaptError


def _umask() -> int:
    mask = os.umask(0o022)  # read the process umask (set it back at once)
    os.umask(mask)
    return mask


# mkstemp creates files 0600; results are for others to read too: the mode open() would give
FILE_MODE = 0o666 & ~_umask()


class RunFolderError(ResadaptError, ValueError):
    """A run folder that is missing, partial or corrupt."""


def fresh_dir(root: Path, name: str) -> Path:
    """``root/<name>-<YYYYmmdd-HHMMSS>``, with ``-1``, ``-2``... appended if that exists."""
    import time

    base = Path(root) / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    path, i = base, 1
    while path.exists():
        path, i = Path(f"{base}-{i}"), i + 1
    return path


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _finite_json(value: Any) -> Any:
    """Replace inf/nan (invalid JSON) by strings so every file stays standard JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_json(v) for v in value]
    return value


def dumps(obj: Any, indent: int | None = None) -> str:
    return json.dumps(_finite_json(obj), default=_json_default, indent=indent, allow_nan=False)


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` so readers see the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(Path(path), (dumps(obj, indent=2) + "\n").encode())


def write_series(path: Path, series: dict[str, np.ndarray]) -> None:
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **series)
    atomic_write_bytes(Path(path), buf.getvalue())


def read_json(path: Path) -> Any:
    path = Path(path)
    if not path.is_file():
        raise RunFolderError(f"missing {path.name} in {path.parent}")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"corrupt {path}: {exc}") from None


def read_series(path: Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise RunFolderError(f"missing {path.name} in {path.parent}")
    try:
        with np.load(path) as npz:
            return {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError) as exc:
        raise RunFolderError(f"corrupt {path}: {exc}") from None
    except Exception as exc:  # zipfile.BadZipFile and friends
        raise RunFolderError(f"corrupt {path}: {exc}") from None
