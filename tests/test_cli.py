"""The command-line contract of SPEC 4, through the real entry point."""

import json
import subprocess
import sys

import pytest


def resadapt(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "resadapt", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["run", "dog"], "invalid choice: 'dog'"),
        (["run", "arm", "--scenario", "moon"], "unknown arm scenario 'moon'; valid: heavy-links"),
        (["run", "arm", "--set", "payload.mas=1"], "unknown key 'payload.mas'; valid:"),
        (["run", "arm", "--set", "payload.mass=heavy"], "bad value 'heavy' for payload.mass"),
        (["run", "arm", "--set", "payload.mass=-1"], "payload.mass"),
        (["run", "arm", "--set", "kp"], "expected KEY=VALUE"),
        (["run", "arm", "--controller", "magic"], "invalid choice: 'magic'"),
        (["run", "arm", "--duration", "-1"], "bad duration"),
    ],
)
def test_misuse_exits_2_with_one_line(args, fragment, tmp_path):
    proc = resadapt(*args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert fragment in lines[0]
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "runs").exists()  # nothing written for a bad request


def test_run_json_last_line_and_run_folder(tmp_path):
    out = tmp_path / "run1"
    proc = resadapt("run", "arm", "--scenario", "payload", "--duration", "0.3", "--json",
                    "--out", str(out), "--set", "kp=120")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("robot", "controller", "scenario", "overrides", "seed", "duration_s",
                "survived_s", "fell", "fall_reason", "metrics", "timing", "qp_failures",
                "rejected_samples"):
        assert key in summary
    assert summary["overrides"] == {"kp": "120"}
    assert summary["survived_s"] == pytest.approx(0.3)
    assert set(summary["timing"]) >= {"wall_s", "realtime_factor", "control_step_us_median",
                                      "control_step_us_p99"}
    assert json.loads((out / "summary.json").read_text())["metrics"] == summary["metrics"]
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["kp"] == 120.0 and config["config"]["payload"]["mass"] == 2.0
    assert (out / "series.npz").is_file() and (out / "timeseries.png").is_file()


def test_scenarios_lists_keys_and_defaults():
    proc = resadapt("scenarios", "arm")
    assert proc.returncode == 0
    assert "payload" in proc.stdout and "payload.mass" in proc.stdout
    assert "learner.window" in proc.stdout and "100" in proc.stdout
