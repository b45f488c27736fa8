"""Sweep specs: read and validate a TOML spec (see :mod:`resadapt.experiments.sweep` for
its format) into :class:`SweepSpec`, and expand it into resolved, uniquely identified cells."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from resadapt.errors import ConfigError, ResadaptError
from resadapt.experiments.run import RunRequest, resolve

SPEC_KEYS = ("name", "description", "robot", "controllers", "scenarios", "seeds", "duration",
             "address", "set", "grid", "cases")
# the results table's timing columns (also reserved: no [grid] key may take their names)
TIMING_COLUMNS = ("wall_s", "realtime_factor", "control_step_us_median", "control_step_us_p99")


# More cells than this is a grid typo: resolving them alone would take minutes and gigabytes.
MAX_CELLS = 100_000


class SweepSpecError(ConfigError):
    """A sweep spec that cannot run: bad TOML, unknown key, or a cell that does not resolve."""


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
    from resadapt.robots import ROBOT_NAMES, get_robot

    src = source
    unknown = sorted(set(raw) - set(SPEC_KEYS))
    if unknown:
        raise SweepSpecError(f"{src}: unknown key {unknown[0]!r}; valid: {', '.join(SPEC_KEYS)}")
    robot = raw.get("robot")
    if not isinstance(robot, str):
        raise SweepSpecError(f"{src}: robot is required, one of {', '.join(ROBOT_NAMES)}")
    try:
        robot_spec = get_robot(robot)
        controllers = _str_list(raw, "controllers", src) or robot_spec.controllers
        for c in controllers:  # each robot names its own controllers
            robot_spec.check_controller(c)
    except SweepSpecError:
        raise
    except ResadaptError as exc:
        raise SweepSpecError(f"{src}: {exc}") from None
    scenarios: tuple[str | None, ...] = _str_list(raw, "scenarios", src) or (None,)
    seeds = raw.get("seeds", [0])
    if not (isinstance(seeds, list) and seeds
            and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
        raise SweepSpecError(f"{src}: seeds must be a non-empty list of integers >= 0 "
                             f"(e.g. seeds = [0, 1]), got {seeds!r}")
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
    n_cells = len(scenarios) * max(len(cases), 1) * len(controllers or ("",)) * len(seeds)
    for values in grid.values():
        n_cells *= len(values)
    if n_cells > MAX_CELLS:
        raise SweepSpecError(f"{src}: {n_cells:.3g} cells, more than {MAX_CELLS}; split the "
                             "sweep into smaller specs")
    return SweepSpec(robot=robot, name=name, controllers=controllers, scenarios=scenarios,
                     seeds=tuple(seeds), duration_s=duration, fixed=fixed, grid=grid,
                     address=address, description=str(description), source=src, cases=cases)


def load_spec(path: Path) -> tuple[SweepSpec, list[Cell]]:
    """Read and fully validate the spec at ``path``: (spec, cells)."""
    path = Path(path)
    spec = parse_spec(_load_toml(path), source=str(path))
    return spec, spec.cells()
