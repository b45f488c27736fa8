"""Sweeps (SPEC 5): a TOML spec, a grid of cells, one results table that survives interruption.

A spec names a robot, controllers, optional scenarios, seeds, a duration and a ``[grid]`` of
``--set`` keys (cartesian product), plus optional fixed ``[set]`` overrides::

    name = "quadruped-payload"          # optional; default: the file name
    robot = "quadruped"
    controllers = ["nominal", "residual"]   # default: both
    scenarios = ["no-payload"]          # optional; default: the robot's default scenario
    seeds = [0, 1]                      # default: [0]
    duration = 10.0                     # optional; default: each scenario's own length
    address = "ray://head:10001"        # optional; Ray cluster for --executor ray
    [set]                               # optional; the same for every cell
    torque_limit = "inf"
    [grid]
    "payload.mass" = [0, 4, 8, 12, 16, 20]

Distinct perturbations that are not a product (held-out tests) are ``[cases.NAME]`` tables of
``--set`` keys, crossed with scenarios, grid, controllers and seeds; the table gets a ``case``
column (before the grid keys)::

    [cases.femurs3x]
    "mass_scale.left_femur" = 3
    "mass_scale.right_femur" = 3
    [cases."friction0.5"]               # quote a name with a dot (TOML would nest it)
    friction = 0.5

The whole spec is validated before anything runs: every cell's config is resolved exactly as
``resadapt run`` would, and any bad key or value is one ConfigError naming it.

Every cell has a stable id (a hash of robot, controller, scenario, overrides, seed, duration), its
own run folder ``cells/<cell_id>/`` and one row in ``results.csv``, appended and fsynced the
moment the cell finishes. Restarting a sweep on the same folder (``--out``) skips every cell with
a row (``ok`` or ``failed``) and re-runs every cell without one. A cell that raises is a
``failed`` row carrying the error (traceback in ``cells/<cell_id>/error.txt``); the sweep goes on.
While a sweep runs, rows are in completion order; when every cell has a row the table is
rewritten atomically in cell order, so the same spec gives the same table with either executor
(apart from the timing columns). With Ray the workers may be other machines: each cell's folder
is written on its worker into a scratch directory and shipped back with the result, and the
driver writes it under ``cells/`` (every node needs resadapt installed, not a shared disk).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import sys
import tempfile
import traceback
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from resadapt.errors import ConfigError, ResadaptError
from resadapt.experiments.artifacts import (
    RunFolderError,
    atomic_write_bytes,
    fresh_dir,
    read_json,
    write_json,
)
from resadapt.experiments.progress import Progress
from resadapt.experiments.run import RunRequest, execute, resolve, save_run
from resadapt.experiments.table import ResultsTable

SPEC_KEYS = ("name", "description", "robot", "controllers", "scenarios", "seeds", "duration",
             "address", "set", "grid", "cases")
TIMING_COLUMNS = ("wall_s", "realtime_factor", "control_step_us_median", "control_step_us_p99")
MANIFEST = "sweep.json"
TABLE = "results.csv"
MAX_POOL_CRASHES = 2  # a cell in flight when a worker process died this often is 'failed'
RAY_HINT = "the ray executor needs Ray: pip install 'resadapt[ray]'"


class SweepSpecError(ConfigError):
    """A sweep spec that cannot run: bad TOML, unknown key, or a cell that does not resolve."""


# ----------------------------------------------------------------------------- spec and cells


def set_text(value: Any) -> str:
    """The ``--set`` text of a TOML value: ``2`` -> "2", ``[0.05, 0, 0]`` -> "0.05,0,0",
    ``[[0.9, 5], [5.4, 10]]`` -> "0.9:5,5.4:10". Integral floats print as integers so that
    ``2`` and ``2.0`` name the same cell."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value) and value.is_integer() and abs(value) < 1e15:
            return str(int(value))
        return repr(value)
    if isinstance(value, str):
        return value.strip()
    if isinstance(value, (list, tuple)):
        if any(isinstance(v, (list, tuple)) for v in value):
            return ",".join(":".join(set_text(x) for x in v) if isinstance(v, (list, tuple))
                            else set_text(v) for v in value)
        return ",".join(set_text(v) for v in value)
    raise ConfigError(f"unsupported value {value!r} ({type(value).__name__})")


def cell_id(robot: str, controller: str, scenario: str, overrides: Mapping[str, str],
            seed: int, duration_s: float) -> str:
    """12 hex digits identifying a cell; stable across runs, machines and executors."""
    key = json.dumps(
        {
            "robot": robot,
            "controller": controller,
            "scenario": scenario,
            "overrides": [[k, set_text(v)] for k, v in overrides.items()],
            "seed": int(seed),
            "duration_s": set_text(float(duration_s)),
        },
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(key.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Cell:
    """One run of a sweep. ``request`` is fully resolved (scenario name and duration)."""

    index: int
    cell_id: str
    request: RunRequest
    grid: dict[str, str]  # this cell's grid values, as --set text

    @property
    def run_subdir(self) -> str:
        return f"cells/{self.cell_id}"


@dataclass(frozen=True)
class SweepSpec:
    robot: str
    name: str
    controllers: tuple[str, ...]
    scenarios: tuple[str | None, ...]
    seeds: tuple[int, ...]
    duration_s: float | None
    fixed: dict[str, str] = field(default_factory=dict)
    grid: dict[str, tuple[str, ...]] = field(default_factory=dict)
    address: str | None = None
    description: str = ""
    source: str = ""  # where the spec came from, for error messages
    cases: dict[str, dict[str, str]] = field(default_factory=dict)  # name -> --set overrides

    @property
    def columns(self) -> tuple[str, ...]:
        """The table's per-cell setting columns: ``case`` (if any cases), then the grid keys."""
        return (("case",) if self.cases else ()) + tuple(self.grid)

    def cells(self) -> list[Cell]:
        """Every cell, in spec order (scenario, case, grid point, controller, seed), resolved.

        Raises SweepSpecError on the first cell that does not resolve, naming the problem.
        """
        keys = list(self.grid)
        out: list[Cell] = []
        seen: dict[tuple, int] = {}  # the run's identity, whatever order its keys were given in
        cases = list(self.cases.items()) or [(None, {})]
        points = list(itertools.product(*(self.grid[k] for k in keys)))
        for scenario, (case, case_sets), point in itertools.product(self.scenarios, cases,
                                                                     points):
            swept = dict(zip(keys, point, strict=True))
            grid = ({"case": case} if case is not None else {}) | swept
            overrides = {**self.fixed, **case_sets, **swept}
            for controller in self.controllers:
                for seed in self.seeds:
                    request = RunRequest(self.robot, controller, scenario, overrides,
                                         self.duration_s, seed)
                    try:
                        _, sc, _, duration = resolve(request)
                    except ResadaptError as exc:
                        where = ", ".join(f"{k}={v}" for k, v in grid.items())
                        at = f" (grid point {where})" if where else ""
                        raise SweepSpecError(f"{self.source}: {exc}{at}") from None
                    request = RunRequest(self.robot, controller, sc.name, dict(overrides),
                                         duration, seed)
                    cid = cell_id(self.robot, controller, sc.name, overrides, seed, duration)
                    same = (controller, sc.name, seed, duration, tuple(sorted(overrides.items())))
                    if same in seen:
                        raise SweepSpecError(
                            f"{self.source}: cells {seen[same]} and {len(out)} are the same run "
                            "(a value repeated in seeds, scenarios, [grid] or [cases])"
                        )
                    seen[same] = len(out)
                    out.append(Cell(len(out), cid, request, grid))
        return out


def _load_toml(path: Path) -> dict[str, Any]:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise SweepSpecError("reading sweep specs on Python 3.10 needs tomli: "
                                 "pip install tomli") from None
    path = Path(path)
    if not path.is_file():
        raise SweepSpecError(f"no such sweep spec: {path}")
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SweepSpecError(f"{path}: bad TOML: {exc}") from None


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{payload: {mass: [..]}}`` (unquoted dotted TOML keys) -> ``{"payload.mass": [..]}``."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _str_list(raw: dict, key: str, src: str) -> tuple[str, ...] | None:
    if key not in raw:
        return None
    value = raw[key]
    if isinstance(value, str):
        value = [value]
    if not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
        raise SweepSpecError(f"{src}: {key} must be a non-empty list of names, got {value!r}")
    return tuple(value)


def _overlap(a: str, b: str) -> bool:
    """Do two --set keys touch the same setting (equal, or one a group of the other:
    ``push`` and ``push.force``)?"""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def parse_spec(raw: Mapping[str, Any], source: str = "sweep spec") -> SweepSpec:
    """Check the shape of a loaded spec; names and values are checked by :meth:`SweepSpec.cells`."""
    from resadapt.robots import CONTROLLERS, ROBOT_NAMES

    src = source
    unknown = sorted(set(raw) - set(SPEC_KEYS))
    if unknown:
        raise SweepSpecError(f"{src}: unknown key {unknown[0]!r}; valid: {', '.join(SPEC_KEYS)}")
    robot = raw.get("robot")
    if not isinstance(robot, str):
        raise SweepSpecError(f"{src}: robot is required, one of {', '.join(ROBOT_NAMES)}")
    controllers = _str_list(raw, "controllers", src) or tuple(CONTROLLERS)
    for c in controllers:
        if c not in CONTROLLERS:
            raise SweepSpecError(
                f"{src}: unknown controller {c!r}; valid: {', '.join(CONTROLLERS)}")
    scenarios: tuple[str | None, ...] = _str_list(raw, "scenarios", src) or (None,)
    seeds = raw.get("seeds", [0])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if not (isinstance(seeds, list) and seeds
            and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
        raise SweepSpecError(f"{src}: seeds must be a non-empty list of integers >= 0, "
                             f"got {seeds!r}")
    duration = raw.get("duration")
    if duration is not None:
        if (isinstance(duration, bool) or not isinstance(duration, (int, float))
                or not (duration > 0 and math.isfinite(duration))):
            raise SweepSpecError(f"{src}: duration must be a positive number of seconds, "
                                 f"got {duration!r}")
        duration = float(duration)
    name = raw.get("name", Path(source).stem if source.endswith(".toml") else "sweep")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise SweepSpecError(f"{src}: name must be letters, digits, '_', '.' or '-', got {name!r}")
    address = raw.get("address")
    if address is not None and not isinstance(address, str):
        raise SweepSpecError(f"{src}: address must be a string like 'ray://host:10001'")
    description = raw.get("description", "")

    def table(key: str) -> dict[str, Any]:
        value = raw.get(key, {})
        if not isinstance(value, dict):
            raise SweepSpecError(f"{src}: [{key}] must be a table of --set keys")
        return _flatten(value)

    fixed: dict[str, str] = {}
    for key, value in table("set").items():
        try:
            fixed[key] = set_text(value)
        except ConfigError:
            raise SweepSpecError(f"{src}: bad [set] value {value!r} for {key}") from None
    grid: dict[str, tuple[str, ...]] = {}
    reserved = {"cell_id", "robot", "controller", "scenario", "seed", "duration_s", "status",
                "error", "survived_s", "fell", "fall_reason", "run_dir", *TIMING_COLUMNS}
    for key, values in table("grid").items():
        if not isinstance(values, list) or not values:
            raise SweepSpecError(f"{src}: [grid] {key} must be a non-empty list of values, "
                                 f"got {values!r}")
        if any(_overlap(key, k) for k in fixed):
            raise SweepSpecError(f"{src}: {key} is in both [set] and [grid]")
        if key in reserved:
            raise SweepSpecError(f"{src}: [grid] key {key!r} clashes with a results column")
        texts = []
        for value in values:
            try:
                texts.append(set_text(value))
            except ConfigError:
                raise SweepSpecError(f"{src}: bad [grid] value {value!r} for {key}") from None
        grid[key] = tuple(texts)
    cases_raw = raw.get("cases", {})
    if not isinstance(cases_raw, dict) or not all(isinstance(v, dict) for v in cases_raw.values()):
        raise SweepSpecError(f"{src}: cases must be [cases.NAME] tables of --set keys")
    cases: dict[str, dict[str, str]] = {}
    for case, sets in cases_raw.items():
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.+-]*", case):
            raise SweepSpecError(f"{src}: case name must be letters, digits, '_', '.', '+' or "
                                 f"'-', got {case!r}")
        cases[case] = {}
        for key, value in _flatten(sets).items():
            if any(_overlap(key, k) for k in grid):
                raise SweepSpecError(f"{src}: {key} is in both [cases.{case}] and [grid]")
            try:
                cases[case][key] = set_text(value)
            except ConfigError:
                raise SweepSpecError(f"{src}: bad [cases.{case}] value {value!r} for {key}"
                                     ) from None
    if cases and "case" in grid:
        raise SweepSpecError(f"{src}: [grid] key 'case' clashes with the [cases] column")
    return SweepSpec(robot=robot, name=name, controllers=controllers, scenarios=scenarios,
                     seeds=tuple(seeds), duration_s=duration, fixed=fixed, grid=grid,
                     address=address, description=str(description), source=src, cases=cases)


def load_spec(path: Path) -> tuple[SweepSpec, list[Cell]]:
    """Read and fully validate the spec at ``path``: (spec, cells)."""
    path = Path(path)
    spec = parse_spec(_load_toml(path), source=str(path))
    return spec, spec.cells()


# ----------------------------------------------------------------------------- one cell


def run_cell(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one cell and write its folder; never raises: a failure comes back as data.

    ``task`` is plain data (picklable for a process pool or Ray): ``cell_id``, ``request`` (the
    RunRequest fields) and ``run_dir``. With ``ship_files`` true (Ray: the task may run on
    another machine) the folder is written to a scratch directory on the worker and comes back
    as ``files`` ({relative path: bytes}) for the driver to write with :func:`store_files`.
    """
    if task.get("ship_files"):
        with tempfile.TemporaryDirectory(prefix="resadapt-cell-") as scratch:
            result = run_cell({**task, "ship_files": False, "run_dir": scratch})
            root = Path(scratch)
            result["files"] = {str(p.relative_to(root)): p.read_bytes()
                               for p in sorted(root.rglob("*")) if p.is_file()}
        return result
    request = RunRequest(**task["request"])
    run_dir = Path(task["run_dir"])
    try:
        outcome = execute(request)
        save_run(outcome, request, run_dir)
    except Exception as exc:  # runtime failure is data: the sweep goes on
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "error.txt").write_text(traceback.format_exc())
        except OSError:
            pass
        return {"cell_id": task["cell_id"], "status": "failed",
                "error": f"{type(exc).__name__}: {exc}", "summary": None}
    return {"cell_id": task["cell_id"], "status": "ok", "error": "",
            "summary": outcome.summary}


def _first_line(exc: BaseException) -> str:
    text = str(exc)
    return f"{type(exc).__name__}: {text.splitlines()[0] if text else ''}"


def store_files(run_dir: Path, files: Mapping[str, bytes]) -> None:
    """Write a shipped cell folder (see :func:`run_cell`) into ``run_dir``, each file
    atomically and ``summary.json`` last, so that its presence still marks a complete folder.
    Files already in ``run_dir`` and not shipped are left alone (as the local executor does)."""
    run_dir = Path(run_dir)
    for name in sorted(files, key=lambda n: n == "summary.json"):
        path = (run_dir / name).resolve()
        if run_dir.resolve() not in path.parents:
            raise ValueError(f"shipped file {name!r} escapes {run_dir}")
        atomic_write_bytes(path, files[name])


def _failed(task: Mapping[str, Any], message: str) -> dict[str, Any]:
    return {"cell_id": task["cell_id"], "status": "failed", "error": message, "summary": None}


# ----------------------------------------------------------------------------- executors

OnResult = Callable[[dict[str, Any]], None]


def _run_serial(tasks: Sequence[dict], on_result: OnResult) -> None:
    """In this process, one after another (debugging and tests)."""
    for task in tasks:
        on_result(run_cell(task))


def _run_local(tasks: Sequence[dict], workers: int, on_result: OnResult) -> None:
    """A process pool (spawned workers: safe with MuJoCo and BLAS threads).

    If a worker process dies (segfault, out of memory) the pool breaks; the cells in flight are
    retried in a fresh pool, and a cell caught in MAX_POOL_CRASHES breaks is recorded as failed.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pending = {t["cell_id"]: t for t in tasks}
    crashes: Counter[str] = Counter()
    while pending:
        pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(pending))), mp_context=ctx)
        try:
            futures = {pool.submit(run_cell, task): cid for cid, task in pending.items()}
            for future in as_completed(futures):
                cid = futures[future]
                try:
                    result = future.result()
                except BrokenProcessPool:
                    crashes[cid] += 1
                    if crashes[cid] < MAX_POOL_CRASHES:
                        continue  # retried in the next pool
                    result = _failed(pending[cid], "worker process died (crash in native code "
                                                   "or out of memory?)")
                del pending[cid]
                on_result(result)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


def _run_ray(tasks: Sequence[dict], workers: int, address: str | None,
             on_result: OnResult) -> None:
    """Every cell a Ray task; results consumed with ``ray.wait`` as they finish.

    Without ``address``, starts a local Ray with ``num_cpus=workers``; with one, joins that
    cluster (each node must have resadapt installed). Ray is shut down again if started here.
    """
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_HINT) from None

    started = False
    if not ray.is_initialized():
        common = {"logging_level": "ERROR", "log_to_driver": False}
        if address:
            ray.init(address=address, **common)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, **common)
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=1)(run_cell)
        # workers may be other machines: cell folders come back with the result
        by_ref = {remote.remote({**task, "ship_files": True}): task for task in tasks}
        waiting = list(by_ref)
        try:
            while waiting:
                ready, waiting = ray.wait(waiting, num_returns=1)
                for ref in ready:
                    task = by_ref.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as exc:  # worker died, node lost, ...
                        result = _failed(task, f"ray task failed: {_first_line(exc)}")
                    else:
                        try:
                            store_files(Path(task["run_dir"]), result.pop("files", {}))
                        except (OSError, ValueError) as exc:  # disk full, bad path, ...
                            result = _failed(task, "writing the cell folder failed: "
                                                   f"{_first_line(exc)}")
                    on_result(result)
        except BaseException:
            for ref in waiting:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()


# ----------------------------------------------------------------------------- the sweep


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
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ConfigError(f"bad --workers {workers}; expected at least 1")
    metric_names = tuple(get_robot(spec.robot).metric_names)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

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


def run_sweep_command(args) -> int:
    """``resadapt sweep``: 0 all cells ok, 1 some cells failed (see the table), 2 bad spec."""
    spec, cells = load_spec(args.spec)
    if args.address and args.executor != "ray":
        raise ConfigError("--address only applies to --executor ray")
    if args.executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ConfigError(RAY_HINT) from None
    out_dir = args.out or default_sweep_dir(spec.name)
    quiet = args.quiet
    print(f"sweep {spec.name}: {len(cells)} cells ({args.executor}) -> {out_dir}",
          file=sys.stderr)
    try:
        result = run_sweep(spec, out_dir, executor=args.executor, workers=args.workers,
                           address=args.address, quiet=quiet, cells=cells)
    except KeyboardInterrupt:
        print(f"sweep interrupted; resume with: resadapt sweep {args.spec} --out {out_dir}",
              file=sys.stderr)
        raise
    print(f"sweep {spec.name}: {result.ok} ok, {result.failed} failed of {result.total} cells "
          f"({result.skipped} from an earlier attempt) -> {result.table}")
    print(f"next: resadapt report {out_dir}")
    return 0 if result.failed == 0 else 1
