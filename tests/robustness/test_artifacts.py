"""Interrupted and failed writes leave no half files; damaged run folders get one clear error."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from resadapt.experiments import artifacts
from resadapt.experiments.artifacts import (
    RunFolderError,
    read_json,
    read_series,
    write_json,
)
from resadapt.experiments.report import make_report
from resadapt.experiments.run import RunRequest, execute, save_run


def _raise(exc: BaseException):
    raise exc


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.parametrize("stage", ["write", "fsync", "replace"])
def test_failed_write_keeps_the_old_file_and_no_temp(tmp_path, monkeypatch, stage):
    target = tmp_path / "summary.json"
    write_json(target, {"version": 1})
    if stage == "write":
        real_fdopen = os.fdopen

        class HalfWriter:
            def __init__(self, fh):
                self.fh = fh

            def write(self, data):
                self.fh.write(data[: len(data) // 2])
                raise OSError(28, "No space left on device")

            def __getattr__(self, name):
                return getattr(self.fh, name)

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                self.fh.close()

        monkeypatch.setattr(artifacts.os, "fdopen",
                            lambda fd, mode: HalfWriter(real_fdopen(fd, mode)))
    elif stage == "fsync":
        monkeypatch.setattr(artifacts.os, "fsync", lambda fd: _raise(OSError(5, "I/O error")))
    else:
        monkeypatch.setattr(artifacts.os, "replace", lambda a, b: _raise(KeyboardInterrupt()))
    with pytest.raises((OSError, KeyboardInterrupt)):
        write_json(target, {"version": 2, "big": list(range(1000))})
    monkeypatch.undo()
    assert read_json(target) == {"version": 1}
    assert _leftovers(tmp_path) == []


def test_interrupted_save_leaves_an_incomplete_folder_report_names(tmp_path, monkeypatch):
    request = RunRequest("arm", "residual", "payload", {}, 0.1, 0)
    outcome = execute(request)

    def interrupted(path, series):
        raise KeyboardInterrupt

    monkeypatch.setattr("resadapt.experiments.run.write_series", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_run(outcome, request, tmp_path / "run")
    names = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert names == ["config.json"]  # summary.json, written last, marks completion
    with pytest.raises(RunFolderError, match="incomplete run folder"):
        make_report(tmp_path / "run")


WRITER = textwrap.dedent("""
    import os, sys, numpy as np
    from resadapt.experiments import artifacts
    real_fdopen = os.fdopen

    class SlowFile:  # the disk write in 64 kB chunks, announcing the first one
        def __init__(self, fh):
            self.fh = fh
        def write(self, data):
            for start in range(0, len(data), 1 << 16):
                self.fh.write(data[start:start + (1 << 16)])
                self.fh.flush()
                if start == 0:
                    print("writing", flush=True)
                    sys.stdin.readline()  # wait here until the parent has seen it
        def __getattr__(self, name):
            return getattr(self.fh, name)
        def __enter__(self):
            return self
        def __exit__(self, *exc):
            self.fh.close()

    artifacts.os.fdopen = lambda fd, mode: SlowFile(real_fdopen(fd, mode))
    path = sys.argv[1]
    series = {"t": np.arange(100_000.0), "x": np.random.default_rng(0).normal(size=(100_000, 4))}
    for i in range(2):
        series["t"][0] = i
        artifacts.write_series(path, series)
        print(f"wrote {i}", flush=True)
""")


def test_killed_writer_never_leaves_a_half_file(tmp_path):
    """SIGKILL a process in the middle of writing a large series over an existing one: the
    file keeps the complete earlier version; only a hidden partial temporary file is left."""
    target = tmp_path / "series.npz"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(target)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        proc.stdin.write("\n")
        proc.stdin.flush()
        assert proc.stdout.readline().strip() == "wrote 0"
        assert proc.stdout.readline().strip() == "writing"  # version 1 is half on disk
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    series = read_series(target)
    assert series["t"][0] == 0 and np.array_equal(series["t"][1:], np.arange(1.0, 100_000.0))
    assert series["x"].shape == (100_000, 4)
    partial = _leftovers(tmp_path)
    assert len(partial) == 1 and partial[0].startswith(".series.npz.")
    assert (tmp_path / partial[0]).stat().st_size < target.stat().st_size


@pytest.fixture
def run_dir(tmp_path):
    request = RunRequest("arm", "residual", "payload", {}, 0.1, 0)
    out = tmp_path / "run"
    save_run(execute(request), request, out)
    return out


def _truncate(path: Path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize(
    "damage,fragment",
    [
        (lambda d: _truncate(d / "series.npz", 0.5), "corrupt"),
        (lambda d: _truncate(d / "series.npz", 0.0), "corrupt"),
        (lambda d: _truncate(d / "summary.json", 0.5), "corrupt"),
        (lambda d: (d / "summary.json").write_text(""), "corrupt"),
        (lambda d: (d / "summary.json").write_bytes(b"\xff\xfe\x00garbage"), "corrupt"),
        (lambda d: _truncate(d / "config.json", 0.3), "corrupt"),
        (lambda d: ((d / "series.npz").unlink(), (d / "series.npz").mkdir()), "series.npz"),
        (lambda d: np.savez(d / "series.npz", x=np.zeros(3)), "no time channel"),
    ],
    ids=["npz-half", "npz-empty", "summary-half", "summary-empty", "summary-binary",
         "config-cut", "npz-is-a-folder", "npz-no-time"],
)
def test_damaged_run_folders_give_one_clear_error(run_dir, damage, fragment):
    damage(run_dir)
    with pytest.raises(RunFolderError, match=fragment):
        make_report(run_dir)


def test_stale_temp_files_of_a_killed_write_do_not_confuse_report(run_dir):
    (run_dir / ".series.npz.abc123.tmp").write_bytes(b"PK\x03\x04half")
    assert make_report(run_dir).is_file()


def test_cli_report_on_a_truncated_folder_exits_2_with_one_line(run_dir):
    _truncate(run_dir / "series.npz", 0.4)
    proc = subprocess.run([sys.executable, "-m", "resadapt", "report", str(run_dir)],
                          capture_output=True, text=True, timeout=120)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "series.npz" in lines[0]
    assert json.loads((run_dir / "summary.json").read_text())["robot"] == "arm"  # untouched


def test_written_files_are_readable_by_others_like_open_would_make_them(tmp_path):
    """mkstemp's 0600 would hide results from collaborators on a shared disk."""
    import os
    import stat

    from resadapt.experiments.artifacts import FILE_MODE, write_json

    path = tmp_path / "summary.json"
    write_json(path, {"a": 1})
    plain = tmp_path / "plain.txt"
    plain.write_text("x")  # what open() gives under this process's umask
    assert stat.S_IMODE(os.stat(path).st_mode) == stat.S_IMODE(os.stat(plain).st_mode) == FILE_MODE
