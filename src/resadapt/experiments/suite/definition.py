"""The suite definition: a versioned TOML file of per-robot cases, read into sweep specs.

Shape (``suite.toml`` beside this module is the one ``resadapt suite`` runs)::

    version = 1                              # bump when a case, seed or length changes
    seeds = [0, 1, 2, 3, 4]
    controllers = ["nominal", "residual"]    # preferred order; the robots' specs decide
    [quick]                                  # the --quick subset
    seeds = [0, 1]
    duration = 4.0
    robots = ["quadruped"]
    [robots.quadruped]
    duration = 10.0
    set = { estimator = "kalman" }           # every cell of this robot
    noise = { sensor_noise = 1 }             # every cell, once the robot has these keys
    [[robots.quadruped.cases]]
    name = "payload-6kg"
    set = { "payload.mass" = 6 }
    quick = true                             # also in the --quick subset
    [[robots.quadruped.cases]]
    name = "latency"
    requires = ["delay.sensor"]              # skipped, with a note, until the robot has it
    set = { "delay.sensor" = 0.004 }

:func:`plan_suite` turns it into one :class:`~resadapt.experiments.sweep.SweepSpec` per robot,
fully resolved (every cell as ``resadapt run`` would take it), plus the notes of what was
skipped and why.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.experiments.sweep import Cell, SweepSpec, SweepSpecError, set_text

DEFAULT_DEFINITION = Path(__file__).with_name("suite.toml")

TOP_KEYS = ("version", "name", "description", "seeds", "controllers", "quick", "robots")
QUICK_KEYS = ("seeds", "duration", "robots")
ROBOT_KEYS = ("duration", "set", "noise", "cases")
CASE_KEYS = ("name", "description", "set", "requires", "quick")


class SuiteDefinitionError(ConfigError):
    """A suite definition that cannot run: bad TOML, unknown key, a case that does not
    resolve."""


@dataclass(frozen=True)
class CaseDef:
    name: str
    sets: dict[str, str]
    description: str = ""
    requires: tuple[str, ...] = ()
    quick: bool = False


@dataclass(frozen=True)
class RobotEntry:
    duration_s: float
    fixed: dict[str, str]
    cases: tuple[CaseDef, ...]
    noise: dict[str, str] = field(default_factory=dict)  # the seeds' noise source, if present


@dataclass(frozen=True)
class SuiteDefinition:
    version: int
    name: str
    description: str
    seeds: tuple[int, ...]
    controllers: tuple[str, ...]
    quick_seeds: tuple[int, ...]
    quick_duration_s: float | None
    quick_robots: tuple[str, ...]
    robots: dict[str, RobotEntry]
    source: str = ""


@dataclass(frozen=True)
class RobotPlan:
    """One robot's part of a suite run: its sweep spec, its cells, and what was left out."""

    robot: str
    spec: SweepSpec
    cells: list[Cell]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class SuitePlan:
    definition: SuiteDefinition
    quick: bool
    robots: list[RobotPlan]
    notes: tuple[str, ...] = ()  # robots of the definition that are not registered, ...

    @property
    def label(self) -> str:
        return f"{self.definition.name}-v{self.definition.version}" + ("-quick" if self.quick
                                                                       else "")

    @property
    def n_cells(self) -> int:
        return sum(len(p.cells) for p in self.robots)

    @property
    def all_notes(self) -> list[str]:
        return [*self.notes, *(n for p in self.robots for n in p.notes)]


def _fail(src: str, message: str) -> SuiteDefinitionError:
    return SuiteDefinitionError(f"{src}: {message}")


def _known(table: Mapping, valid: Sequence[str], src: str, where: str) -> None:
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise _fail(src, f"unknown key {unknown[0]!r} in {where}; valid: {', '.join(valid)}")


def _seeds(value: Any, src: str, where: str) -> tuple[int, ...]:
    if not (isinstance(value, list) and value and len(set(value)) == len(value)
            and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)):
        raise _fail(src, f"{where} must be a list of distinct integers >= 0, got {value!r}")
    return tuple(value)


def _duration(value: Any, src: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise _fail(src, f"{where} must be a positive number of seconds, got {value!r}")
    return float(value)


def _names(value: Any, src: str, where: str) -> tuple[str, ...]:
    if not (isinstance(value, list) and all(isinstance(v, str) and v for v in value)):
        raise _fail(src, f"{where} must be a list of names, got {value!r}")
    return tuple(value)


def _sets(value: Any, src: str, where: str) -> dict[str, str]:
    from resadapt.experiments.sweep.spec import _flatten

    if not isinstance(value, dict):
        raise _fail(src, f"{where} must be a table of --set keys")
    out = {}
    for key, v in _flatten(value).items():
        try:
            out[key] = set_text(v)
        except ConfigError:
            raise _fail(src, f"bad value {v!r} for {key} in {where}") from None
    return out


def parse_definition(raw: Mapping[str, Any], source: str = "suite definition") -> SuiteDefinition:
    """Check the shape of a loaded definition; names and values are checked by
    :func:`plan_suite` against the registered robots."""
    src = source
    _known(raw, TOP_KEYS, src, "the definition")
    version = raw.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise _fail(src, f"version must be an integer >= 1, got {version!r}")
    name = raw.get("name", "suite")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise _fail(src, f"name must be letters, digits, '_', '.' or '-', got {name!r}")
    seeds = _seeds(raw.get("seeds"), src, "seeds")
    controllers = _names(raw.get("controllers", []), src, "controllers")
    quick = raw.get("quick", {})
    if not isinstance(quick, dict):
        raise _fail(src, "[quick] must be a table")
    _known(quick, QUICK_KEYS, src, "[quick]")
    robots_raw = raw.get("robots")
    if not isinstance(robots_raw, dict) or not robots_raw:
        raise _fail(src, "[robots.NAME] tables are required")
    robots: dict[str, RobotEntry] = {}
    for robot, entry in robots_raw.items():
        where = f"[robots.{robot}]"
        if not isinstance(entry, dict):
            raise _fail(src, f"{where} must be a table")
        _known(entry, ROBOT_KEYS, src, where)
        cases_raw = entry.get("cases")
        if not isinstance(cases_raw, list) or not cases_raw:
            raise _fail(src, f"{where} needs [[robots.{robot}.cases]] entries")
        cases: list[CaseDef] = []
        for k, case in enumerate(cases_raw):
            cwhere = f"case {k + 1} of {where}"
            if not isinstance(case, dict):
                raise _fail(src, f"{cwhere} must be a table")
            _known(case, CASE_KEYS, src, cwhere)
            cname = case.get("name")
            if not isinstance(cname, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.+-]*",
                                                              cname):
                raise _fail(src, f"{cwhere}: name must be letters, digits, '_', '.', '+' or "
                                 f"'-', got {cname!r}")
            if any(c.name == cname for c in cases):
                raise _fail(src, f"{where}: case {cname!r} is declared twice")
            quick_flag = case.get("quick", False)
            if not isinstance(quick_flag, bool):
                raise _fail(src, f"{cwhere}: quick must be true or false")
            cases.append(CaseDef(cname, _sets(case.get("set", {}), src, f"case {cname}"),
                                 str(case.get("description", "")),
                                 _names(case.get("requires", []), src,
                                        f"requires of case {cname}"), quick_flag))
        robots[robot] = RobotEntry(_duration(entry.get("duration"), src, f"{where} duration"),
                                   _sets(entry.get("set", {}), src, f"{where} set"),
                                   tuple(cases),
                                   _sets(entry.get("noise", {}), src, f"{where} noise"))
    quick_robots = _names(quick.get("robots", list(robots)), src, "[quick] robots")
    for r in quick_robots:
        if r not in robots:
            raise _fail(src, f"[quick] robots names {r!r}, which has no [robots.{r}]")
    quick_duration = quick.get("duration")
    return SuiteDefinition(
        version=version, name=name, description=str(raw.get("description", "")), seeds=seeds,
        controllers=controllers,
        quick_seeds=_seeds(quick["seeds"], src, "[quick] seeds") if "seeds" in quick else seeds,
        quick_duration_s=(None if quick_duration is None
                          else _duration(quick_duration, src, "[quick] duration")),
        quick_robots=quick_robots, robots=robots, source=src)


def load_definition(path: Path | None = None) -> SuiteDefinition:
    """Read the definition at ``path`` (default: the packaged, versioned one)."""
    from resadapt.experiments.sweep.spec import _load_toml

    path = Path(path) if path is not None else DEFAULT_DEFINITION
    try:
        raw = _load_toml(path)
    except SweepSpecError as exc:
        raise SuiteDefinitionError(str(exc).replace("sweep spec", "suite definition")) from None
    return parse_definition(raw, source=str(path))


def _settable(robot: str) -> set[str]:
    from resadapt.config import settable_keys
    from resadapt.robots import get_robot

    return set(settable_keys(get_robot(robot).default_config()))


def plan_suite(definition: SuiteDefinition, quick: bool = False,
               robots: Sequence[str] | None = None,
               controllers: Sequence[str] | None = None) -> SuitePlan:
    """Every robot's sweep spec and cells, resolved; ConfigError on anything that does not.

    ``robots`` (default: every robot of the definition, or of ``[quick]``) and ``controllers``
    (default: every one each robot registers) narrow the suite; a name that is not a robot, or
    a controller no chosen robot has, is an UnknownChoiceError. A robot of the definition that
    is not registered, a controller the definition names and a robot lacks, and a case whose
    ``requires`` a robot lacks are skipped with a note.
    """
    from resadapt.robots import ROBOT_NAMES, get_robot

    src = definition.source or "suite definition"
    notes: list[str] = []
    if robots:
        for r in robots:
            if r not in ROBOT_NAMES:
                raise UnknownChoiceError("robot", r, ROBOT_NAMES)
            if r not in definition.robots:
                raise ConfigError(f"the suite defines no cases for {r}; defined: "
                                  f"{', '.join(definition.robots)}")
        chosen = list(dict.fromkeys(robots))
    else:
        chosen = []
        for r in (definition.quick_robots if quick else definition.robots):
            if r in ROBOT_NAMES:
                chosen.append(r)
            else:
                notes.append(f"{r}: not a registered robot in this resadapt (skipped)")
    registered = {r: get_robot(r).controllers for r in chosen}
    if controllers:
        every = sorted({c for cs in registered.values() for c in cs})
        for c in controllers:
            if c not in every:
                raise UnknownChoiceError("controller", c, every)
    seeds = definition.quick_seeds if quick else definition.seeds
    plans = []
    for robot in chosen:
        entry = definition.robots[robot]
        have = registered[robot]
        robot_notes = []
        preferred = [c for c in definition.controllers if c in have]
        missing = [c for c in definition.controllers if c not in have]
        if missing:
            robot_notes.append(f"{robot}: no controller {', '.join(missing)} (skipped)")
        order = preferred + [c for c in have if c not in preferred]
        if controllers:
            order = [c for c in order if c in controllers]
            absent = [c for c in controllers if c not in have]
            if absent:
                robot_notes.append(f"{robot}: no controller {', '.join(absent)} (skipped)")
        if not order:
            robot_notes.append(f"{robot}: none of the chosen controllers (skipped)")
            notes.extend(robot_notes)
            continue
        keys = _settable(robot)
        fixed = dict(entry.fixed)
        lacking = [k for k in entry.noise if k not in keys]
        if lacking:
            robot_notes.append(f"{robot}: no {', '.join(lacking)} in this resadapt yet, so its "
                               "seeds are identical runs")
        else:
            fixed.update(entry.noise)
        cases: dict[str, dict[str, str]] = {}
        for case in entry.cases:
            if quick and not case.quick:
                continue
            lacking = [k for k in case.requires if k not in keys]
            if lacking:
                robot_notes.append(f"{robot}: case {case.name} needs {', '.join(lacking)}, "
                                   "not in this resadapt yet (skipped)")
                continue
            cases[case.name] = case.sets
        if not cases:
            robot_notes.append(f"{robot}: no case to run (skipped)")
            notes.extend(robot_notes)
            continue
        duration = (definition.quick_duration_s if quick and definition.quick_duration_s
                    else entry.duration_s)
        label = f"{definition.name}-v{definition.version}{'-quick' if quick else ''}"
        spec = SweepSpec(robot=robot, name=f"{label}-{robot}", controllers=tuple(order),
                         scenarios=(None,), seeds=seeds, duration_s=duration,
                         fixed=fixed, cases=cases, source=src,
                         description=definition.description)
        plans.append(RobotPlan(robot, spec, spec.cells(), tuple(robot_notes)))
    if not plans:
        raise ConfigError("nothing to run: " + "; ".join(notes))
    return SuitePlan(definition, quick, plans, tuple(notes))


@dataclass(frozen=True)
class CaseInfo:
    """What the leaderboard says of a case: its name, overrides and description."""

    name: str
    sets: dict[str, str] = field(default_factory=dict)
    description: str = ""


def case_infos(definition: SuiteDefinition, robot: str) -> dict[str, CaseInfo]:
    entry = definition.robots.get(robot)
    if entry is None:
        return {}
    return {c.name: CaseInfo(c.name, c.sets, c.description) for c in entry.cases}
