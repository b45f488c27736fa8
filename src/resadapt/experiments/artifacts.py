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


# Files whose presence makes a folder one of ours (a run, a sweep or a demo), so that writing
# over it loses nothing the user did not make with resadapt.
OUR_FILES = ("summary.json", "config.json", "table.jsonl", "spec.toml", "report.md")
RUN_FILES = ("summary.json", "config.json")  # a run folder: what `resadapt run` may replace


def _first_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_out_dir(path: Path, reuse: tuple[str, ...] = OUR_FILES) -> Path:
    """Refuse an output folder that cannot be written, before any work is done.

    ``path`` must be a folder or not exist, must not lie under a file, and its nearest existing
    ancestor must let us create a folder (probed by creating and removing one, which also
    catches read-only file systems and root squash). An existing non-empty folder must hold
    one of ``reuse`` (it is a folder of ours); anything else would be overwritten unasked.
    """
    path = Path(path)
    label = f"--out {str(path)!r}"
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"{label} is a file, not a folder")
    anchor = _first_existing(path)
    if not anchor.is_dir():
        raise RunFolderError(f"{label} lies under {str(anchor)!r}, which is a file")
    if path.is_dir():
        # hidden entries are ours too (a sweep's .lock, a killed run's staging folder)
        entries = [p.name for p in path.iterdir() if not p.name.startswith(".")]
        if entries and not any(name in entries for name in reuse):
            raise RunFolderError(f"{label} is a folder with other files in it (none of "
                                 f"{', '.join(reuse)}); give an empty or new folder")
    probe_in = path.parent if path.parent.is_dir() else anchor
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".resadapt-probe-", dir=probe_in))
    except OSError as exc:
        raise RunFolderError(f"{label} cannot be written: {exc.strerror or exc}") from None
    return path


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one step (Linux renameat2 RENAME_EXCHANGE); False if the
    system cannot."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = renameat2(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)),
                   rename_exchange)
    return rc == 0


def _remove_stale_stages(out_dir: Path) -> None:
    """Remove staging folders of ``out_dir`` left by processes that no longer exist."""
    prefix = f".{out_dir.name}.tmp-"
    for stage in out_dir.parent.glob(f"{prefix}*"):
        pid_text = stage.name[len(prefix):].split("-", 1)[0]
        if not pid_text.isdigit():
            continue
        try:
            os.kill(int(pid_text), 0)
        except ProcessLookupError:
            import shutil

            shutil.rmtree(stage, ignore_errors=True)
        except OSError:
            pass


class staged_dir:
    """``with staged_dir(out) as tmp: ...write into tmp...``: on success ``out`` becomes
    ``tmp`` in one rename, so ``out`` is always either the complete old folder or the complete
    new one, never a mix (a kill mid-write leaves only a hidden ``.out.tmp-<pid>-*`` sibling,
    removed by the next writer). On an exception ``tmp`` is removed and ``out`` is untouched."""

    def __init__(self, out_dir: Path):
        self.out_dir = Path(os.path.abspath(out_dir))  # "." has no name to stage beside
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        out = self.out_dir
        out.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_stages(out)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{os.getpid()}-",
                                         dir=out.parent))
        os.chmod(self.tmp, 0o777 & ~_umask())
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        import shutil

        tmp, out = self.tmp, self.out_dir
        if exc_type is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            return
        if out.exists():
            if _exchange(tmp, out):  # tmp now holds the old folder
                shutil.rmtree(tmp, ignore_errors=True)
                return
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-{os.getpid()}-",
                                        dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
