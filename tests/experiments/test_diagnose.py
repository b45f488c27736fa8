"""``resadapt diagnose``: the residual step's internals recorded every control step, for every
robot; the recorded labels recompute from the recorded sample; the recorder changes nothing."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import without_timing

from resadapt.cli import main
from resadapt.experiments.artifacts import dumps
from resadapt.experiments.diagnose import NothingToDiagnoseError, diagnose, parse_window
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots import ROBOT_NAMES

DURATION_S = 0.3  # past the biped's 100-sample warm-up, so every robot's residual is in use


def recorded_run(tmp_path, robot: str, overrides=None, window=None):
    request = RunRequest(robot, "residual", None, dict(overrides or {}), DURATION_S, 0)
    return request, *diagnose(request, tmp_path / robot, window)


def assert_labels_recompute(diag: dict, step) -> None:
    """label_t = ydd_t - (a_bar_{t-1} u_{t-1} + b_bar_{t-1}) on the learned rows and covariate_t
    = u_{t-1} * input_scale, for every sample learned at t (a step without sample filter or
    label averaging: the label is the paper's eq. 5 as is)."""
    r = diag["label"].shape[1]
    learned = np.flatnonzero(diag["learned"])
    assert learned.size > 0 and learned[0] >= 1  # step 0 has no held sample
    prev = learned - 1
    u = diag["u_held"][prev]
    expected = (diag["ydd"][learned, :r]
                - np.einsum("tij,tj->ti", diag["a_bar"][prev, :r], u) - diag["b_bar"][prev, :r])
    np.testing.assert_allclose(diag["label"][learned], expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(diag["covariate"][learned], u * step.input_scale, rtol=1e-12)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_every_robot_records_its_residual(tmp_path, robot):
    request, outcome, diag, folder = recorded_run(tmp_path, robot)
    step = outcome.robot.residual
    m, d = step.n_inputs, step.n_outputs
    r = d if step.learned_rows is None else step.learned_rows
    n = len(outcome.series["t"])
    shapes = {"t": (n,), "learned": (n,), "refused": (n,), "skipped": (n,), "fallback": (n,),
              "ydd": (n, d), "label": (n, r), "covariate": (n, m), "prediction": (n, r),
              "a_bar": (n, d, m), "b_bar": (n, d), "a_res": (n, d, m), "b_res": (n, d),
              "a_res_norm": (n,), "b_res_norm": (n,), "u_held": (n, m)}
    assert {k: v.shape for k, v in diag.items()} == shapes
    # one row per control step, and the step's own counters agree with the rows
    assert int(diag["learned"].sum()) == step.learned > 0
    assert int(diag["fallback"].sum()) == step.fallbacks
    assert int(diag["refused"].sum()) == step.refused
    assert int(diag["skipped"].sum()) == step.skipped
    # a label and covariate exactly where a sample was learned
    assert np.isfinite(diag["label"][diag["learned"]]).all()
    assert np.isnan(diag["label"][~diag["learned"]]).all()
    assert np.isfinite(diag["prediction"][diag["learned"]]).all()
    # the correction read after the last step is the step's own
    np.testing.assert_array_equal(diag["a_res"][-1], step.a_res())
    np.testing.assert_array_equal(diag["b_res"][-1], step.b_res())
    np.testing.assert_allclose(diag["a_res_norm"], np.linalg.norm(diag["a_res"], axis=(1, 2)))
    np.testing.assert_array_equal(diag["u_held"][-1], step.u_held)
    if step.filter_alpha == 1.0 and step.label_average == 1:
        assert_labels_recompute(diag, step)
    # the folder: the run's own files, the diagnostics and the figure
    for name in ("config.json", "series.npz", "summary.json", "diagnostics.npz",
                 "diagnostics.png"):
        assert (folder / name).is_file(), name
    with np.load(folder / "diagnostics.npz") as saved:
        assert sorted(saved.files) == sorted(diag)
        np.testing.assert_array_equal(saved["label"], diag["label"])
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["diagnosis"]["learned"] == step.learned
    assert len(summary["diagnosis"]["rows"]) == r
    # recording changes nothing: the same run without the recorder gives the same summary
    plain = execute(request).summary
    del summary["diagnosis"]
    assert without_timing(summary) == without_timing(json.loads(dumps(plain)))


def test_biped_labels_recompute_without_the_sample_filter(tmp_path):
    # the biped filters its samples by default (sample_cutoff_hz); without it the labels are
    # eq. 5 as is, touchdowns and the impact hold-off included
    _, outcome, diag, _ = recorded_run(tmp_path, "biped", {"sample_cutoff_hz": "0"})
    step = outcome.robot.residual
    assert step.filter_alpha == 1.0
    assert_labels_recompute(diag, step)


def test_window_limits_the_statistics(tmp_path):
    _, outcome, diag, _ = recorded_run(tmp_path, "arm", window=(0.1, 0.2))
    s = outcome.summary["diagnosis"]
    inside = (diag["t"] >= 0.1) & (diag["t"] <= 0.2)
    assert s["window_s"] == [0.1, 0.2]
    assert s["steps"] == int(inside.sum()) < len(diag["t"])
    assert s["learned_in_window"] == int((inside & diag["learned"]).sum())
    assert s["learned"] == outcome.robot.residual.learned  # the counters stay whole-run


def test_nominal_controller_has_nothing_to_diagnose(tmp_path):
    with pytest.raises(NothingToDiagnoseError, match="nothing to diagnose"):
        diagnose(RunRequest("arm", "nominal", None, {}, DURATION_S, 0), tmp_path / "x")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("text", ["1", "2,1", "a,b", "1,2,3", "nan,1"])
def test_bad_window_raises(text):
    with pytest.raises(ValueError, match="--window"):
        parse_window(text)


def test_cli_diagnose_writes_a_folder_and_prints_one_line(tmp_path, capsys):
    out = tmp_path / "d"
    code = main(["diagnose", "arm", "--duration", "0.2", "--out", str(out),
                 "--window", "0.05,0.2", "--set", "learner.window=20"])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and "learned" in lines[0] and str(out) in lines[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["overrides"] == {"learner.window": "20"}
    assert summary["diagnosis"]["window_s"] == [0.05, 0.2]


@pytest.mark.parametrize("argv, expect", [
    (["arm", "--controller", "nominal"], "nothing to diagnose"),
    (["arm", "--controller", "residul"], "residual"),
    (["arm", "--scenario", "nope"], "nope"),
    (["arm", "--set", "no.such.key=1"], "no.such.key"),
    (["arm", "--window", "2,1"], "--window"),
], ids=["nominal", "controller", "scenario", "key", "window"])
def test_cli_misuse_exits_2_with_one_line(tmp_path, capsys, argv, expect):
    code = main(["diagnose", *argv, "--duration", "0.1", "--out", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and expect in err[0]
    assert not (tmp_path / "d").exists()


def test_cli_unknown_robot_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["diagnose", "hexapod"])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
