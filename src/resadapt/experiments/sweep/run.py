"""The sweep itself: run every cell of a spec that the results table does not hold yet,
append a row the moment a cell finishes, and rewrite the table in cell order once complete."""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from resadapt.errors import ConfigError
from resadapt.experiments.artifacts import (
    RunFolderError,
    check_out_dir,
    fresh_dir,
    read_json,
    write_json,
)
from resadapt.experiments.progress import Progress
from resadapt.experiments.sweep.executors import (
    RAY_HINT,
    _run_local,
    _run_ray,
    _run_serial,
    join_ray,
)
from resadapt.experiments.sweep.spec import TIMING_COLUMNS, Cell, SweepSpec, load_spec
from resadapt.experiments.table import ResultsTable

MANIFEST = "sweep.json"
TABLE = "results.csv"


def table_header(spec: SweepSpec, metric_names: Sequence[str]) -> list[str]:
    return ["cell_id", "robot", "controller", "scenario", *spec.columns, "seed", "duration_s",
            "status", "error", "survived_s", "fell", "fall_reason", *metric_names,
            "qp_failures", "rejected_samples", *TIMING_COLUMNS, "run_dir"]


def _row(cell: Cell, result: Mapping[str, Any]) -> dict[str, Any]:
    r = cell.request
    row: dict[str, Any] = {
        "cell_id": cell.cell_id, "robot": r.robot, "controller": r.controller,
        "scenario": r.scenario, **cell.grid, "seed": r.seed, "duration_s": r.duration_s,
        "status": result["status"], "error": result.get("error") or "",
        "run_dir": cell.run_subdir,
    }
    summary = result.get("summary")
    if summary:
        row.update(
            survived_s=summary["survived_s"],
            fell="true" if summary["fell"] else "false",
            fall_reason=summary.get("fall_reason") or "",
            qp_failures=summary.get("qp_failures"),
            rejected_samples=summary.get("rejected_samples"),
        )
        row.update(summary.get("metrics", {}))
        row.update({k: v for k, v in summary.get("timing", {}).items() if k in TIMING_COLUMNS})
    return row


def _manifest(spec: SweepSpec, cells: Sequence[Cell], metric_names: Sequence[str]) -> dict:
    return {
        "name": spec.name,
        "description": spec.description,
        "robot": spec.robot,
        "controllers": list(spec.controllers),
        "grid_keys": list(spec.columns),
        "metric_names": list(metric_names),
        "spec": {k: v for k, v in asdict(spec).items() if k != "source"},
        "cells": [
            {"cell_id": c.cell_id, "controller": c.request.controller,
             "scenario": c.request.scenario, "grid": c.grid, "seed": c.request.seed,
             "overrides": c.request.overrides, "duration_s": c.request.duration_s}
            for c in cells
        ],
    }


@dataclass
class SweepResult:
    out_dir: Path
    total: int
    ok: int
    failed: int
    skipped: int  # finished by an earlier attempt

    @property
    def table(self) -> Path:
        return self.out_dir / TABLE


def default_sweep_dir(name: str, root: Path = Path("runs")) -> Path:
    return fresh_dir(root, f"sweep-{name}")


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    quiet: bool = False,
    cells: Sequence[Cell] | None = None,
    stream=None,
) -> SweepResult:
    """Run every cell of ``spec`` that ``out_dir/results.csv`` does not hold yet.

    ``executor``: ``local`` (process pool of ``workers``), ``ray``, or ``serial`` (in this
    process; for debugging). Returns counts; the table is complete when ``ok + failed == total``.
    """
    from resadapt.robots import get_robot

    if executor not in ("local", "ray", "serial"):
        raise ConfigError(f"unknown executor {executor!r}; valid: local, ray")
    cells = list(cells) if cells is not None else spec.cells()
    _check_workers(workers)
    workers = workers if workers is not None else os.cpu_count() or 1
    metric_names = tuple(get_robot(spec.robot).metric_names)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with SweepLock(out_dir):
        return _run_locked(spec, out_dir, executor, workers, address, quiet, cells, stream,
                           metric_names)


LOCK = ".lock"


class SweepLock:
    """An exclusive ``flock`` on ``out_dir/.lock`` for as long as a sweep writes the folder:
    a second sweep on the same ``--out`` is refused at once instead of running every cell
    again. The kernel drops the lock when the process dies, however it dies."""

    _held: dict[Path, int] = {}  # re-entrant within a process: path -> depth

    def __init__(self, out_dir: Path):
        self.path = Path(os.path.abspath(Path(out_dir) / LOCK))
        self._fh = None

    def __enter__(self) -> SweepLock:
        import fcntl

        if self.path in SweepLock._held:
            SweepLock._held[self.path] += 1
            return self
        fh = open(self.path, "a+")  # noqa: SIM115 - held open for as long as the lock
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            fh.close()
            raise RunFolderError(f"{self.path.parent} is in use by another sweep ({holder}); "
                                 "wait for it or give another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}\n")
        fh.flush()
        self._fh = fh
        SweepLock._held[self.path] = 1
        return self

    def __exit__(self, *exc) -> None:
        SweepLock._held[self.path] -= 1
        if SweepLock._held[self.path] == 0:
            del SweepLock._held[self.path]
        if self._fh is not None:
            self._fh.close()  # closing the file releases the lock
            self._fh = None


def _run_locked(spec, out_dir, executor, workers, address, quiet, cells, stream,
                metric_names) -> SweepResult:
    manifest = _manifest(spec, cells, metric_names)
    manifest_path = out_dir / MANIFEST
    if manifest_path.exists():
        old = read_json(manifest_path)
        if [c.get("cell_id") for c in old.get("cells", [])] != [c.cell_id for c in cells]:
            raise RunFolderError(f"{out_dir} holds a different sweep ({old.get('name')!r}, "
                                 f"{len(old.get('cells', []))} cells); use a new --out")
    else:
        write_json(manifest_path, manifest)

    table = ResultsTable(out_dir / TABLE, table_header(spec, metric_names))
    rows = table.open()
    by_id = {c.cell_id: c for c in cells}
    foreign = sorted(set(rows) - set(by_id))
    if foreign:
        raise RunFolderError(f"{table.path} has rows of cells not in this spec "
                             f"({foreign[0]}, ...); use a new --out")
    todo = [c for c in cells if c.cell_id not in rows]
    skipped = len(rows)
    progress = Progress(len(cells), already_done=skipped,
                        already_failed=sum(r["status"] != "ok" for r in rows.values()),
                        quiet=quiet, stream=stream, label=f"sweep {spec.name}")

    def on_result(result: dict[str, Any]) -> None:
        cell = by_id[result["cell_id"]]
        row = _row(cell, result)
        table.append(row)
        rows[cell.cell_id] = row
        s = result.get("summary") or {}
        detail = result.get("error", "") if result["status"] != "ok" else (
            f"{cell.request.controller} survived {s.get('survived_s')} s")
        progress.update(cell.cell_id, result["status"], detail)

    tasks = [
        {"cell_id": c.cell_id, "request": asdict(c.request), "run_dir": str(out_dir / c.run_subdir)}
        for c in todo
    ]
    progress.begin()
    try:
        if tasks:
            if executor == "serial":
                _run_serial(tasks, on_result)
            elif executor == "local":
                _run_local(tasks, workers, on_result)
            else:
                _run_ray(tasks, workers, address or spec.address, on_result)
    finally:
        progress.end()
    if len(rows) == len(cells):  # complete: the final table, in cell order
        table.rewrite(rows[c.cell_id] for c in cells)
    n_failed = sum(r["status"] != "ok" for r in rows.values())
    return SweepResult(out_dir, len(cells), len(rows) - n_failed, n_failed, skipped)


def _check_workers(workers: int | None) -> None:
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ConfigError(f"bad --workers {workers}; expected at least 1")


def run_sweep_command(args) -> int:
    """``resadapt sweep``: 0 all cells ok, 1 some cells failed (see the table), 2 bad spec."""
    _check_workers(args.workers)
    if args.out is not None:
        check_out_dir(args.out, reuse=(MANIFEST, TABLE))
    spec, cells = load_spec(args.spec)
    if args.address and args.executor != "ray":
        raise ConfigError("--address only applies to --executor ray")
    joined = False
    if args.executor == "ray":
        try:
            import ray
        except ImportError:
            raise ConfigError(RAY_HINT) from None
        if args.address or spec.address:  # fail in seconds, before anything is written
            join_ray(args.address or spec.address)
            joined = True
    try:
        return _sweep_and_report(args, spec, cells)
    finally:
        if joined:
            ray.shutdown()


def _sweep_and_report(args, spec: SweepSpec, cells: Sequence[Cell]) -> int:
    out_dir = Path(args.out or default_sweep_dir(spec.name))
    check_out_dir(out_dir, reuse=(MANIFEST, TABLE))
    out_dir.mkdir(parents=True, exist_ok=True)
    with SweepLock(out_dir):  # refused here, before a word is printed, if in use
        print(f"sweep {spec.name}: {len(cells)} cells ({args.executor}) -> {out_dir}",
              file=sys.stderr)
        try:
            result = run_sweep(spec, out_dir, executor=args.executor, workers=args.workers,
                               address=args.address, quiet=args.quiet, cells=cells)
        except KeyboardInterrupt:
            print(f"sweep interrupted; resume with: resadapt sweep {args.spec} --out "
                  f"{out_dir}", file=sys.stderr)
            raise
    print(f"sweep {spec.name}: {result.ok} ok, {result.failed} failed of {result.total} cells "
          f"({result.skipped} from an earlier attempt) -> {result.table}")
    print(f"next: resadapt report {out_dir}")
    return 0 if result.failed == 0 else 1
