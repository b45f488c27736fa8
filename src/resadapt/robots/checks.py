"""The robot contract as one function: run it on a robot before the tools rely on it.

    from resadapt.robots.checks import check_robot
    check_robot("arm")          # None, or AssertionError naming the robot and the property

Every registered robot passes it in the tests; a new robot that passes it works with
``resadapt run|sweep|report|demo|bench`` and videos. Each run is short (``duration_s``,
0.2 s by default), so the whole check takes a second or two per robot.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from resadapt.errors import ConfigError, UnknownChoiceError
from resadapt.robots import get_robot
from resadapt.robots.spec import Camera, Panel, RobotSpec, TableColumn

__all__ = ["check_robot"]

# how a multi-dimensional channel becomes one line (see Panel)
PANEL_REDUCTIONS = ("norm", "maxabs", "first")
FAULT_KEYS = ("faults.sensor_nan_rate", "faults.dropout_rate")
BAD_RATES = ("-0.1", "2", "nan")
UNKNOWN_CONTROLLER = "not-a-controller"


class _Failed(AssertionError):
    """One violated property; the message names the robot and the property."""


def check_robot(robot: str | RobotSpec, duration_s: float = 0.2, seed: int = 3,
                fault_rate: float = 0.05) -> None:
    """Check that ``robot`` (a registered name, or a :class:`RobotSpec`) keeps the contract.

    Raises AssertionError on the first violated property, in this order:

    1. the spec's fields are consistent: its name, controllers, a default scenario among its
       scenarios (each stored under its own name), metric names, plot panels (known
       ``reduce``), table columns naming metrics, units, a camera, a bench scenario among the
       scenarios (or None), the verdict word;
    2. ``build(config, "not-a-controller", seed)`` raises UnknownChoiceError;
    3. the bad fault rates -0.1, 2 and nan of ``faults.sensor_nan_rate`` and
       ``faults.dropout_rate`` raise ConfigError through the config overrides;
    4. every scenario's overrides apply to the default config and the robot builds with them;
    5. for each controller, a run of ``duration_s`` of the default scenario, clean and with
       sensor faults at ``fault_rate``: the robot has the members of the loop's ``Robot``
       protocol, ``record()`` returns the same keys with the same shapes every step, at least
       one ``torque*`` channel, every ``torque*`` channel (and ``data.ctrl``, if the robot has
       MuJoCo ``data``) finite, some panel channel recorded, the camera body in the model,
       ``metrics(series)`` returning exactly ``metric_names``; and a second run with the same
       seed gives the same summary and the same time series.
    """
    spec = robot if isinstance(robot, RobotSpec) else get_robot(robot)
    where = f"robot {spec.name!r}"
    _check_spec_fields(spec, where)
    _check_unknown_controller(spec, seed, where)
    _check_bad_fault_rates(spec, where)
    _check_scenarios(spec, seed, where)
    for controller in spec.controllers:
        for faulty in (False, True):
            overrides = ({key: str(fault_rate) for key in FAULT_KEYS} if faulty else {})
            label = f"{where}, controller {controller!r}" + (
                f", fault rate {fault_rate}" if faulty else "")
            _check_runs(spec, controller, overrides, duration_s, seed, label)


# ------------------------------------------------------------------------------- pieces
def _require(condition: bool, where: str, what: str) -> None:
    if not condition:
        raise _Failed(f"{where}: {what}")


def _is_names(value) -> bool:
    return (isinstance(value, tuple) and len(value) > 0
            and all(isinstance(x, str) and x for x in value) and len(set(value)) == len(value))


def _check_spec_fields(spec: RobotSpec, where: str) -> None:
    w = f"{where}: spec"
    _require(isinstance(spec.description, str) and bool(spec.description), w,
             "description must be a non-empty string")
    _require(_is_names(spec.controllers), w,
             f"controllers must be a non-empty tuple of distinct names, got {spec.controllers!r}")
    _require(isinstance(spec.scenarios, Mapping) and len(spec.scenarios) > 0, w,
             "scenarios must be a non-empty mapping")
    for key, scenario in spec.scenarios.items():
        _require(getattr(scenario, "name", None) == key, w,
                 f"scenario stored under {key!r} is named {getattr(scenario, 'name', None)!r}")
        duration = scenario.duration_s
        _require(duration is None or (duration > 0 and math.isfinite(duration)), w,
                 f"scenario {key!r} has duration_s {duration!r}; expected None or > 0")
    _require(spec.default_scenario in spec.scenarios, w,
             f"default_scenario {spec.default_scenario!r} is not one of {sorted(spec.scenarios)}")
    _require(spec.default_duration_s > 0 and math.isfinite(spec.default_duration_s), w,
             f"default_duration_s must be > 0, got {spec.default_duration_s!r}")
    _require(_is_names(spec.metric_names), w,
             f"metric_names must be a non-empty tuple of distinct names, got "
             f"{spec.metric_names!r}")
    _require(len(spec.panels) > 0, w, "panels is empty (what would its figures show?)")
    for panel in spec.panels:
        _require(isinstance(panel, Panel) and _is_names(tuple(panel.channels)), w,
                 f"panels must be Panel objects naming channels, got {panel!r}")
        _require(panel.reduce in PANEL_REDUCTIONS, w,
                 f"panel {panel.label!r} has reduce {panel.reduce!r}; valid: "
                 f"{', '.join(PANEL_REDUCTIONS)}")
    _require(len(spec.table_columns) > 0, w, "table_columns is empty")
    for column in spec.table_columns:
        _require(isinstance(column, TableColumn), w,
                 f"table_columns must be TableColumn objects, got {column!r}")
        _require(column.key in spec.metric_names, w,
                 f"table column {column.title!r} shows {column.key!r}, which is not in "
                 f"metric_names {spec.metric_names}")
    _require(isinstance(spec.units, Mapping)
             and all(isinstance(k, str) and isinstance(v, str) for k, v in spec.units.items()),
             w, "units must map channel and metric names to unit strings")
    _require(isinstance(spec.camera, Camera), w, f"camera must be a Camera, got {spec.camera!r}")
    _require(spec.bench_scenario is None or spec.bench_scenario in spec.scenarios, w,
             f"bench_scenario {spec.bench_scenario!r} is not one of {sorted(spec.scenarios)}")
    _require(isinstance(spec.verdict, str) and bool(spec.verdict), w,
             f"verdict must be a non-empty word, got {spec.verdict!r}")


def _check_unknown_controller(spec: RobotSpec, seed: int, where: str) -> None:
    try:
        spec.build(spec.default_config(), UNKNOWN_CONTROLLER, seed)
    except UnknownChoiceError:
        return
    except Exception as exc:
        raise _Failed(f"{where}: build(config, {UNKNOWN_CONTROLLER!r}, seed) raised {exc!r}; "
                      "expected UnknownChoiceError naming the valid controllers") from exc
    raise _Failed(f"{where}: build(config, {UNKNOWN_CONTROLLER!r}, seed) built a robot; "
                  "expected UnknownChoiceError naming the valid controllers")


def _config(spec: RobotSpec, scenario: str | None, overrides: Mapping[str, Any]):
    from resadapt.config import apply_overrides

    return apply_overrides(spec.default_config(),
                           {**spec.scenario(scenario).overrides, **overrides})


def _check_bad_fault_rates(spec: RobotSpec, where: str) -> None:
    for key in FAULT_KEYS:
        for value in BAD_RATES:
            setting = f"{key}={value}"
            try:
                _config(spec, None, {key: value})
            except ConfigError:
                continue
            except UnknownChoiceError as exc:
                raise _Failed(f"{where}: fault rates: the config has no key {key!r} "
                              "(add a sim.faults.FaultConfig named faults)") from exc
            except Exception as exc:
                raise _Failed(f"{where}: fault rates: {setting} raised {exc!r}; expected "
                              "ConfigError") from exc
            raise _Failed(f"{where}: fault rates: {setting} was accepted; expected ConfigError")


def _check_scenarios(spec: RobotSpec, seed: int, where: str) -> None:
    controller = spec.controllers[-1]
    for name in spec.scenarios:
        try:
            spec.build(_config(spec, name, {}), controller, seed)
        except Exception as exc:
            raise _Failed(f"{where}: scenario {name!r} does not build ({controller}): "
                          f"{exc!r}") from exc


def _protocol_members() -> list[str]:
    """What the simulation loop's ``Robot`` protocol declares (attributes and methods)."""
    from resadapt.sim.loop import Robot

    names: set[str] = set()
    for klass in Robot.__mro__:
        if klass is object or klass.__module__ == "typing":
            continue
        names |= set(getattr(klass, "__annotations__", {}))
        names |= {n for n, v in vars(klass).items() if not n.startswith("_") and callable(v)}
    return sorted(names)


class _Watch:
    """Wraps a built robot's ``record`` to check every step's record as the loop takes it."""

    def __init__(self, robot, where: str):
        self.robot, self.where, self.step = robot, where, 0
        self.shapes: dict[str, tuple[int, ...]] | None = None
        self._record: Callable[[], dict] = robot.record
        robot.record = self.record
        ctrl = getattr(getattr(robot, "data", None), "ctrl", None)
        self._ctrl = ctrl if isinstance(ctrl, np.ndarray) else None

    def record(self) -> dict:
        rec = self._record()
        shapes = {key: np.shape(value) for key, value in rec.items()}
        where = f"{self.where}, step {self.step}"
        if self.shapes is None:
            self.shapes = shapes
            _require(any(key.startswith("torque") for key in shapes), where,
                     f"record() has no torque channel (keys: {sorted(shapes)})")
        elif shapes != self.shapes:
            changed = sorted(set(shapes) ^ set(self.shapes)) or sorted(
                k for k in shapes if shapes[k] != self.shapes[k])
            raise _Failed(f"{where}: record() keys or shapes changed since step 0: {changed}")
        for key, value in rec.items():
            if key.startswith("torque") and not np.isfinite(value).all():
                raise _Failed(f"{where}: non-finite {key}: {value!r}")
        if self._ctrl is not None and not np.isfinite(self._ctrl).all():
            raise _Failed(f"{where}: non-finite torque applied (data.ctrl): {self._ctrl!r}")
        self.step += 1
        return rec


def _run(spec: RobotSpec, controller: str, overrides: Mapping[str, Any], duration_s: float,
         seed: int, where: str) -> tuple[dict, dict, Any, _Watch]:
    """(summary without timing, series, robot, watch) of one run of the default scenario."""
    from resadapt.sim.loop import run_loop

    robot = spec.build(_config(spec, None, overrides), controller, seed)
    watch = _Watch(robot, where)
    loop = run_loop(robot, duration_s)
    summary = {
        "survived_s": loop.survived_s, "fell": loop.fell, "fall_reason": loop.fall_reason,
        "metrics": robot.metrics(loop.series), "qp_failures": robot.qp_failures,
        "rejected_samples": robot.rejected_samples,
        "sensor_faults": getattr(robot, "sensor_faults", 0),
    }
    return summary, loop.series, robot, watch


def _same(a, b) -> bool:
    """Equal, with NaN equal to NaN (a metric of a too-short run may be NaN)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


def _check_runs(spec: RobotSpec, controller: str, overrides: Mapping[str, Any],
                duration_s: float, seed: int, where: str) -> None:
    summary, series, robot, watch = _run(spec, controller, overrides, duration_s, seed, where)
    _require(watch.step > 0, where, "the run recorded no step")
    missing = [name for name in _protocol_members() if not hasattr(robot, name)]
    _require(not missing, where, f"the robot lacks {missing} of sim.loop.Robot")
    channels = {c for panel in spec.panels for c in panel.channels}
    _require(bool(channels & set(series)), where,
             f"no panel channel is recorded (panels show {sorted(channels)}, record() has "
             f"{sorted(series)})")
    _check_camera(spec, robot, where)
    metrics = summary["metrics"]
    _require(isinstance(metrics, Mapping), where,
             f"metrics(series) returned {type(metrics).__name__}; expected a dict")
    extra, absent = set(metrics) - set(spec.metric_names), set(spec.metric_names) - set(metrics)
    _require(not extra and not absent, where,
             f"metrics(series) keys differ from spec.metric_names: not declared "
             f"{sorted(extra)}, not returned {sorted(absent)}")
    again, series_again, _, _ = _run(spec, controller, overrides, duration_s, seed, where)
    _require(_same(again, summary), where,
             f"the same seed gave another summary:\n  {summary}\n  {again}")
    differ = sorted(k for k in series if k not in series_again
                    or not np.array_equal(series[k], series_again[k], equal_nan=True))
    _require(not differ, where, f"the same seed gave other time series: {differ}")


def _check_camera(spec: RobotSpec, robot, where: str) -> None:
    body = spec.camera.body
    model = getattr(robot, "model", None)
    if body is None or model is None:
        return
    import mujoco

    _require(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body) >= 0, where,
             f"camera body {body!r} is not a body of the robot's model")
