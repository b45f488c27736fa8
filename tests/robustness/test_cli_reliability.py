"""Bad input is refused up front: exit 2, one line naming the problem, no traceback, nothing
written. Run in-process through ``resadapt.cli.main`` (an uncaught exception fails the test,
which is what a traceback would be), so each case costs a config check, not a simulation."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from resadapt.cli import main

SPEC_OK = 'robot = "arm"\nseeds = [0]\nduration = 0.05\n[grid]\n"payload.mass" = [0, 1]\n'


def _read_only_dir(tmp_path: Path) -> Path:
    """A folder nothing can be created in: chmod 555, or (as root, whom modes do not stop)
    /sys, which refuses new entries to everyone."""
    if os.geteuid() == 0:
        return Path("/sys")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    return ro


def _out_cases(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    afile = tmp_path / "afile"
    afile.write_text("not a folder\n")
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine\n")
    return {
        "file": (afile, "is a file"),
        "under-file": (afile / "run", "which is a file"),
        "read-only": (_read_only_dir(tmp_path) / "run", "cannot be written"),
        "foreign-folder": (other, "other files in it"),
    }


def _refused(args, capsys, fragment: str) -> str:
    rc = main([str(a) for a in args])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert fragment in lines[0], lines[0]
    return lines[0]


def _entries(path: Path) -> set[str]:
    return {p.name for p in path.iterdir()}


@pytest.mark.parametrize("case", ["file", "under-file", "read-only", "foreign-folder"])
@pytest.mark.parametrize("command", ["run", "sweep", "demo", "diagnose"])
def test_bad_out_refused_before_any_work(command, case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out, fragment = _out_cases(tmp_path)[case]
    spec = tmp_path / "ok.toml"
    spec.write_text(SPEC_OK)
    before = _entries(tmp_path)
    args = {
        "run": ["run", "arm", "--duration", "0.05", "--no-plots"],
        "sweep": ["sweep", spec, "--workers", "1", "--quiet"],
        "demo": ["demo", "--robot", "arm", "--duration", "0.05", "--no-video"],
        "diagnose": ["diagnose", "arm", "--duration", "0.05"],
    }[command]
    if command == "sweep" and case == "foreign-folder":
        fragment = "other files in it"
    _refused([*args, "--out", out], capsys, fragment)
    assert _entries(tmp_path) == before  # nothing written (no runs/, no partial folder)
    if case == "foreign-folder":
        assert _entries(out) == {"notes.txt"}


BAD_RUNS = [
    (["--seed", "-1"], "bad seed -1"),
    (["--duration", "1e9"], "bad duration"),
    (["--duration", "0.0001"], "bad duration"),
    (["--duration", "nan"], "bad duration"),
    (["--set", "mass_scale=0"], "mass_scale"),
    (["--set", "mass_scale=inf"], "mass_scale"),
    (["--set", "reference.amplitude_rad=1,2,3"], "reference.amplitude_rad"),
    (["--set", "reference.center_rad=1"], "reference.center_rad"),
    (["--set", "learner.window=1000000000"], "learner.window"),
    (["--set", "learner.window=0"], "learner.window"),
    (["--set", "torque_limit=0"], "torque_limit"),
    (["--set", "torque_limit=-5"], "torque_limit"),
    (["--set", "sensor_noise=-1"], "sensor_noise"),
    (["--set", "kp=inf"], "kp"),
    (["--set", "learner.forgetting=0.9"], "setting of learner.method=rls"),
    (["--set", "learner.method=rls", "--set", "learner.window=10"],
     "setting of learner.method=window"),
]
BAD_QUADRUPED = [
    ("friction=0", "friction"),
    ("gains.mu=-0.1", "gains.mu"),
    ("gains.r_weight=-1", "gains.r_weight"),
    ("gains.fz_min_ratio=100", "fz_max_ratio"),
    ("sensor_noise=-1", "sensor_noise"),
    ("substeps=1000000000", "substeps"),
    ("gait.duty=1.5", "gait.duty"),
]


@pytest.mark.parametrize("args,fragment", BAD_RUNS, ids=lambda v: str(v))
def test_bad_arm_run_refused(args, fragment, tmp_path, capsys):
    out = tmp_path / "run"
    _refused(["run", "arm", "--out", out, *args], capsys, fragment)
    assert not out.exists() and _entries(tmp_path) == set()


@pytest.mark.parametrize("setting,fragment", BAD_QUADRUPED, ids=lambda v: str(v))
def test_bad_quadruped_settings_refused(setting, fragment, tmp_path, capsys):
    out = tmp_path / "run"
    _refused(["run", "quadruped", "--out", out, "--set", setting], capsys, fragment)
    assert _entries(tmp_path) == set()


def test_setting_order_does_not_matter_for_cross_field_rules(tmp_path, capsys):
    rc = main(["run", "quadruped", "--duration", "0.02", "--no-plots", "--quiet",
               "--out", str(tmp_path / "r"), "--set", "gains.fz_min_ratio=12",
               "--set", "gains.fz_max_ratio=20"])
    assert rc == 0, capsys.readouterr().err


def test_biped_friction_and_torque_limit_refused(tmp_path, capsys):
    _refused(["run", "biped", "--out", tmp_path / "r", "--set", "friction=0"], capsys,
             "friction")
    _refused(["run", "biped", "--out", tmp_path / "r", "--set", "torque_limit=0"], capsys,
             "torque_limit")


@pytest.mark.parametrize(
    "spec_text,extra,fragment",
    [
        ('robot = "arm"\nseeds = 0\n', [], "seeds must be a non-empty list"),
        (SPEC_OK, ["--workers", "0"], "bad --workers 0"),
        ('robot = "arm"\nduration = 0.05\n[grid]\n"learner.window" = [10, 0]\n', [],
         "learner.window"),
        ('robot = "arm"\n[grid]\n' + "".join(
            f'"{k}" = [{", ".join(str(i + 1) for i in range(10))}]\n'
            for k in ("payload.mass", "kp", "kd", "sensor_noise", "mass_scale", "learner.ridge",
                      "learner.window", "torque_limit", "learner.min_samples")),
         [], "more than 100000"),
    ],
    ids=["seeds-int", "workers-0", "bad-cell", "1e9-cells"],
)
def test_bad_sweep_refused_before_any_cell(spec_text, extra, fragment, tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text)
    out = tmp_path / "sweep"
    _refused(["sweep", spec, "--out", out, "--quiet", *extra], capsys, fragment)
    assert not out.exists()


# -- run folders are never torn -------------------------------------------------------------

def _cli(*args, cwd=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "resadapt", *map(str, args)], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _run_folder(path: Path) -> tuple[int, float, int]:
    """(seed, duration) as config.json and summary.json both say them, and the series length;
    fails if the two files disagree."""
    config = json.loads((path / "config.json").read_text())
    summary = json.loads((path / "summary.json").read_text())
    assert (config["seed"], config["duration_s"]) == (summary["seed"], summary["duration_s"])
    with np.load(path / "series.npz") as npz:
        n = len(npz["t"])
    return config["seed"], config["duration_s"], n


def test_sigkill_while_writing_leaves_the_complete_old_run(tmp_path):
    out = tmp_path / "X"
    assert main(["run", "arm", "--duration", "0.5", "--seed", "0", "--quiet",
                 "--out", str(out)]) == 0
    old = _run_folder(out)
    assert old == (0, 0.5, 500)
    assert (out / "timeseries.png").exists()
    # The sequence: a second run on X killed right after its config.json is written.
    proc = _cli("run", "arm", "--duration", "3", "--seed", "5", "--out", out, cwd=tmp_path)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if any(tmp_path.glob(".X.tmp-*/config.json")):
            break
        time.sleep(0.005)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert _run_folder(out) == old  # still the complete old run, nothing of the new one
    assert main(["report", str(out)]) == 0
    # The next writer replaces it whole and cleans the killed run's staging folder.
    assert main(["run", "biped", "--duration", "0.05", "--seed", "5", "--quiet", "--no-plots",
                 "--out", str(out)]) == 0
    assert _run_folder(out) == (5, 0.05, 50)
    assert not (out / "timeseries.png").exists()  # no stale file of the arm run
    assert not list(tmp_path.glob(".X.*")), list(tmp_path.iterdir())


def test_run_out_refuses_a_sweep_folder(tmp_path, capsys):
    spec = tmp_path / "ok.toml"
    spec.write_text(SPEC_OK)
    sweep = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(sweep), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    before = sorted(p.name for p in sweep.iterdir())
    _refused(["run", "arm", "--duration", "0.05", "--out", sweep], capsys, "other files in it")
    assert sorted(p.name for p in sweep.iterdir()) == before


def test_failed_run_leaves_no_staging_folder(tmp_path, monkeypatch):
    from resadapt.experiments import plots

    def boom(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "plot_run", boom)
    assert main(["run", "arm", "--duration", "0.05", "--out", str(tmp_path / "X")]) == 130
    assert list(tmp_path.iterdir()) == []


# -- divergence is a fall, with its reason; MuJoCo's warnings go into the summary -----------

@pytest.mark.parametrize("setting,reason", [
    ("kp=1e12", "diverged"),
    ("kp=-100", "tracking diverged"),
    ("sensor_noise=1e6", "diverged"),
    ("reference.frequency_hz=1e6,1e6", ""),
])
def test_divergent_arm_runs_fall_with_a_reason(setting, reason, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    assert main(["run", "arm", "--set", setting, "--duration", "1", "--json", "--no-plots",
                 "--out", str(out)]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out.splitlines()[-1])
    assert summary["fell"] and reason in summary["fall_reason"], summary["fall_reason"]
    assert any(word in summary["fall_reason"] for word in ("diverged", "unstable"))
    assert summary["survived_s"] < 1.0
    assert "WARNING" not in captured.err  # MuJoCo's own printing is captured
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert json.loads((out / "summary.json").read_text())["fell"]


def test_mujoco_instability_is_a_fall_and_its_warnings_are_in_the_summary(tmp_path, capsys,
                                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "quadruped", "--set", "torque_limit=inf", "--set", "gait.swing_kp=1e9",
                 "--duration", "0.5", "--json", "--no-plots", "--out", "q"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out.splitlines()[-1])
    assert summary["fell"]
    assert summary["fall_reason"].startswith(("simulation unstable", "state diverged",
                                              "torque diverged"))
    assert any("unstable" in w for w in summary["sim_warnings"]) or "diverged" in summary[
        "fall_reason"]
    assert "WARNING" not in captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q"]  # no MUJOCO_LOG.TXT


def test_warning_handler_is_restored_after_a_run():
    import mujoco

    from resadapt.experiments.run import RunRequest, execute

    before = mujoco.get_mju_user_warning()
    execute(RunRequest("arm", "nominal", None, {"kp": "1e12"}, 0.01))
    assert mujoco.get_mju_user_warning() is before


def test_divergence_checks_of_the_loop():
    from types import SimpleNamespace

    from resadapt.sim.loop import divergence

    def data(qpos=(0.0,), qvel=(0.0,), ctrl=(0.0,)):
        return SimpleNamespace(qpos=np.array(qpos), qvel=np.array(qvel), ctrl=np.array(ctrl))

    assert divergence(data()) is None
    assert "non-finite" in divergence(data(qpos=(np.inf,)))
    assert "non-finite" in divergence(data(qvel=(np.nan,)))
    assert "non-finite" in divergence(data(ctrl=(np.nan,)))
    assert "speed" in divergence(data(qvel=(-2e3,)))
    assert "torque" in divergence(data(ctrl=(3.3e14,)))


# -- concurrency and clean-up --------------------------------------------------------------

def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has finished, only its exit status is left


def test_locked_sweep_folder_and_no_worker_outlives_a_killed_driver(tmp_path, capsys):
    spec = tmp_path / "slow.toml"
    spec.write_text('robot = "arm"\nseeds = [0, 1, 2, 3, 4, 5, 6, 7]\nduration = 5\n')
    out = tmp_path / "sweep"
    driver = _cli("sweep", spec, "--out", out, "--workers", "2", "--quiet", cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        workers: set[int] = set()
        while time.monotonic() < deadline and driver.poll() is None:
            workers = _children(driver.pid)
            if len(workers) >= 2 and (out / "sweep.json").exists():
                break
            time.sleep(0.1)
        assert driver.poll() is None and len(workers) >= 2, driver.stderr.read()
        # A second sweep on the same folder is refused at once.
        _refused(["sweep", spec, "--out", out, "--quiet"], capsys, "in use by another sweep")
        driver.send_signal(signal.SIGKILL)
        driver.wait(timeout=30)
        time.sleep(5)
        assert not [pid for pid in workers if _alive(pid)]
    finally:
        if driver.poll() is None:
            driver.kill()


def test_unreachable_ray_address_fails_fast_with_one_line(tmp_path, capsys):
    pytest.importorskip("ray")
    spec = tmp_path / "ok.toml"
    spec.write_text(SPEC_OK)
    start = time.monotonic()
    _refused(["sweep", spec, "--executor", "ray", "--address", "127.0.0.1:1", "--out",
              tmp_path / "sweep"], capsys, "no Ray cluster answers at 127.0.0.1:1")
    assert time.monotonic() - start < 10
    assert not (tmp_path / "sweep").exists()


@pytest.mark.slow
def test_sigint_of_a_ray_sweep_exits_130_and_shuts_ray_down(tmp_path):
    pytest.importorskip("ray")
    spec = tmp_path / "slow.toml"
    spec.write_text('robot = "arm"\nseeds = [0, 1, 2, 3, 4, 5, 6, 7]\nduration = 5\n')
    out = tmp_path / "sweep"
    driver = _cli("sweep", spec, "--executor", "ray", "--workers", "2", "--out", out,
                  "--quiet", cwd=tmp_path)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and driver.poll() is None:
        if (out / "results.csv").exists() and len((out / "results.csv").read_text()
                                                  .splitlines()) >= 2:
            break
        time.sleep(0.2)
    assert driver.poll() is None
    ray_pids = {pid for pid in _children(driver.pid) if _alive(pid)}
    driver.send_signal(signal.SIGINT)
    assert driver.wait(timeout=60) == 130
    time.sleep(5)
    assert not [pid for pid in ray_pids if _alive(pid)]


# -- help and listings ----------------------------------------------------------------------

def test_version(capsys):
    from resadapt import __version__

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"resadapt {__version__}"


def test_missing_command_lists_the_commands(capsys):
    from resadapt.cli import COMMANDS

    with pytest.raises(SystemExit) as exit_info:
        main([])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert all(name in err for name in COMMANDS), err


@pytest.mark.parametrize("robot", ["arm", "biped", "quadruped"])
def test_scenarios_listing_is_readable(robot, capsys):
    assert main(["scenarios", robot]) == 0
    out = capsys.readouterr().out
    assert "(group: sets all)" not in out
    keys = out.split("keys (--set KEY=VALUE):")[1].splitlines()
    for line in keys:
        if not line.strip() or len(line) <= 36:
            continue
        value = line[36:].split("  ")[0]  # the default column, as typed after --set KEY=
        assert value == "(empty)" or (", " not in value and not value.startswith("(")), line
        # a long default gets its own line, so it never runs into the help text
        assert len(line) == 36 + len(value) or line[36 + len(value):].startswith("  "), line
    if robot in ("arm", "quadruped"):
        assert any("payload" == ln.split()[0] and "sets payload.mass only" in ln
                   for ln in keys if ln.strip())


def test_run_whose_set_replaces_its_scenario_says_so(tmp_path, capsys):
    assert main(["run", "arm", "--scenario", "payload", "--set", "payload.mass=0",
                 "--duration", "0.05", "--no-plots", "--json", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "payload.mass replaced by --set" in out[0]
    assert json.loads(out[-1])["scenario_overridden"] == ["payload.mass"]
    assert main(["run", "arm", "--scenario", "payload", "--duration", "0.05", "--no-plots",
                 "--json", "--out", str(tmp_path / "r")]) == 0
    assert "scenario_overridden" not in json.loads(capsys.readouterr().out.splitlines()[-1])


# -- a robot that stays up but stops walking is "stalled", not walking ---------------------

def _walk(t, speed, step_period=0.2):
    return {"t": t, "hip_x": speed * t, "stance": np.floor(t / step_period) % 2}


def test_biped_stall_is_no_step_or_no_progress_for_2_s():
    from resadapt.robots.biped.robot import biped_stalled_at

    t = np.arange(0, 6, 0.001)
    assert biped_stalled_at(_walk(t, 0.7)) is None
    standing = _walk(t, 0.7)
    standing["stance"] = np.where(t < 1.0, standing["stance"], 0.0)  # last step before 1 s
    standing["hip_x"] = np.minimum(standing["hip_x"], 0.7)
    assert 2.75 < biped_stalled_at(standing) < 3.05  # last step at 0.8 s, 2 s later
    rocking = _walk(t, 0.01)  # keeps switching stance, goes nowhere
    assert biped_stalled_at(rocking) == pytest.approx(2.0, abs=0.01)
    assert biped_stalled_at(_walk(np.arange(0, 1.5, 0.001), 0.0)) is None  # too short to say


def test_quadruped_stall_is_not_following_the_command():
    from resadapt.robots.quadruped.robot import quadruped_stalled_at

    t = np.arange(0, 8, 0.002)
    cmd = np.full_like(t, 0.5)
    follows = {"t": t, "vx": 0.47 + 0.05 * np.sin(20 * t), "vx_cmd": cmd}
    assert quadruped_stalled_at(follows) is None
    stops = {"t": t, "vx": np.where(t < 3, 0.5, 0.0), "vx_cmd": cmd}
    assert 3.5 < quadruped_stalled_at(stops) < 5.0
    in_place = {"t": t, "vx": np.zeros_like(t), "vx_cmd": np.zeros_like(t)}
    assert quadruped_stalled_at(in_place) is None  # nothing commanded, nothing to follow


def test_stalled_biped_run_is_reported_as_stalled_and_keeps_fell(tmp_path, capsys):
    from resadapt.experiments.demo import verdict

    assert main(["run", "biped", "--controller", "nominal", "--set", "mass_scale.left_femur=3",
                 "--set", "mass_scale.right_femur=3", "--duration", "3", "--no-plots", "--json",
                 "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out.splitlines()
    summary = json.loads(out[-1])
    assert summary["stalled"] and 2.0 <= summary["stalled_at_s"] <= 3.0
    assert summary["fell"] is False and summary["fall_reason"] is None
    assert "STALLED at" in out[0] and "walked" not in out[0]
    assert verdict(summary, "walked").startswith("stalled at")
    assert main(["report", str(tmp_path / "r")]) == 0
    assert "stalled at" in (tmp_path / "r" / "report.md").read_text()


def test_walking_run_is_not_stalled(tmp_path, capsys):
    assert main(["run", "arm", "--duration", "0.05", "--no-plots", "--json",
                 "--out", str(tmp_path / "r")]) == 0
    summary = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert summary["stalled"] is False and summary["stalled_at_s"] is None


def test_sweep_folder_with_only_its_lock_is_resumed(tmp_path, capsys):
    spec = tmp_path / "ok.toml"
    spec.write_text(SPEC_OK)
    out = tmp_path / "sweep"
    out.mkdir()
    (out / ".lock").write_text("pid 1\n")  # a driver killed before it wrote sweep.json
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert (out / "results.csv").exists()


def test_report_refuses_a_folder_whose_files_are_of_two_runs(tmp_path, capsys):
    out = tmp_path / "X"
    assert main(["run", "arm", "--duration", "0.05", "--no-plots", "--quiet",
                 "--out", str(out)]) == 0
    config = json.loads((out / "config.json").read_text())
    (out / "config.json").write_text(json.dumps({**config, "seed": 5, "duration_s": 40.0}))
    _refused(["report", out], capsys, "torn run folder")


def test_interrupted_demo_leaves_no_folder(tmp_path, monkeypatch):
    from resadapt.experiments import report

    def boom(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "report_run", boom)
    assert main(["demo", "--robot", "arm", "--duration", "0.05", "--no-video",
                 "--out", str(tmp_path / "demo")]) == 130
    assert list(tmp_path.iterdir()) == []
