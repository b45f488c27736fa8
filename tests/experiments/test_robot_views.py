"""What the tools show of a robot comes from its RobotSpec: panels, summary-table columns,
units, camera, bench scenario and verdict word. One test over every registered robot, and a
check that experiments/ itself names no robot."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from resadapt.experiments import demo, plots
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots import ROBOT_NAMES, get_robot
from resadapt.robots.spec import Camera, Panel, TableColumn


@pytest.fixture(scope="module", params=ROBOT_NAMES)
def short_run(request):
    """(spec, outcome) of 0.1 s of the robot's default scenario, nominal controller."""
    spec = get_robot(request.param)
    return spec, execute(RunRequest(spec.name, "nominal", None, {}, 0.1, 0))


def test_spec_declares_every_view(short_run):
    spec, outcome = short_run
    assert spec.panels and all(isinstance(p, Panel) for p in spec.panels)
    assert all(p.reduce in ("norm", "maxabs", "first") for p in spec.panels)
    assert spec.table_columns and all(isinstance(c, TableColumn) for c in spec.table_columns)
    assert isinstance(spec.camera, Camera)
    assert spec.verdict and " " not in spec.verdict
    assert spec.bench_scenario is None or spec.bench_scenario in spec.scenarios
    assert spec.controllers and spec.check_controller(spec.controllers[0])
    # every table column is a metric the robot computes, with the unit its units say
    metrics = outcome.summary["metrics"]
    for column in spec.table_columns:
        assert column.key in spec.metric_names and column.key in metrics, column.key
        assert spec.units.get(column.key) == column.unit, column.key
    assert set(spec.metric_names) <= set(spec.units), "every metric needs a unit"
    # every panel but the shared optional ones plots channels the robot records
    series = outcome.series
    for panel in spec.panels:
        if panel.channels[0] in ("payload_mass",):
            continue
        assert any(c in series for c in panel.channels), panel.label


def test_camera_names_a_body_of_the_model(short_run):
    spec, outcome = short_run
    model = outcome.robot.model
    if spec.camera.body is not None:
        assert spec.camera.body in [model.body(i).name for i in range(model.nbody)]


def test_run_plot_has_one_axis_per_declared_panel_present(short_run, tmp_path):
    spec, outcome = short_run
    panels = plots.panels_for(spec.name, outcome.series)
    expected = [p.label for p in spec.panels if any(c in outcome.series for c in p.channels)]
    assert [p.label for p in panels] == expected
    png = plots.plot_run(tmp_path, outcome.series, outcome.summary)
    assert png is not None and png.is_file() and (tmp_path / "timeseries.pdf").is_file()


def test_demo_table_uses_the_declared_columns_and_verdict(short_run):
    spec, outcome = short_run
    header, rows = demo.summary_table({"nominal": outcome.summary})
    assert header == ["controller", "result"] + [f"{c.title} [{c.unit}]"
                                                 for c in spec.table_columns]
    if not outcome.summary["fell"]:
        assert rows[0][1] == f"{spec.verdict} 0.10 s"


def test_unregistered_robot_gets_one_panel_per_channel():
    import numpy as np

    series = {"t": np.arange(3.0), "speed": np.ones(3), "speed_cmd": np.ones(3)}
    panels = plots.panels_for("not-a-robot", series)
    assert [(p.label, p.channels, p.unit) for p in panels] == [("speed", ("speed",), "-")]
    header, _ = demo.summary_table({"x": {"robot": "not-a-robot", "fell": False,
                                          "survived_s": 1.0, "metrics": {"m": 1.0}}})
    assert header == ["controller", "result", "m"]


def test_commanded_and_applied_torque_are_named_apart():
    """The A1's peak commanded torque can be many times what its motors apply; the table
    shows both under names that say which."""
    titles = {c.key: c.title for c in get_robot("quadruped").table_columns}
    assert titles["peak_torque"] == "peak commanded torque"
    assert titles["peak_torque_applied"] == "peak applied torque"
    for name in ROBOT_NAMES:
        for column in get_robot(name).table_columns:
            if "torque" in column.title:
                assert "commanded" in column.title or "applied" in column.title, column
        for panel in get_robot(name).panels:
            if "torque" in panel.channels:
                assert panel.label in ("commanded torque", "applied torque"), panel


SRC = Path(__file__).parents[2] / "src" / "resadapt"
OWN_FILES = sorted((SRC / "experiments").rglob("*.py")) + [SRC / "cli.py"]


def _robot_names_in_code(path: Path) -> list[tuple[int, str]]:
    """(line, name) of robot-name string constants that are not docstrings and not the
    demo's default robot."""
    tree = ast.parse(path.read_text())
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    allowed = set()
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name) and node.targets[0].id == "DEMO_ROBOT"):
            allowed.add(id(node.value))
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and node.value in ROBOT_NAMES
            and id(node) not in docstrings and id(node) not in allowed]


@pytest.mark.parametrize("path", OWN_FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_experiments_and_cli_name_no_robot(path):
    assert _robot_names_in_code(path) == []
