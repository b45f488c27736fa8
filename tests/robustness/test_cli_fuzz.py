"""Fuzz of ``--set`` values for every key of every robot: the command line exits 0 (a run, its
folder complete) or 2 (one line, nothing written), never anything else. In-process through
``resadapt.cli.main`` with a 10 ms run, so the whole fuzz costs seconds, not minutes."""

from __future__ import annotations

import contextlib
import io
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from resadapt.cli import main
from resadapt.config import settable_keys
from resadapt.robots import ROBOT_NAMES, get_robot

RUN_FILES = {"config.json", "series.npz", "summary.json"}

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**12, 10**12).map(str),
    st.sampled_from(["0", "-0", "1", "-1", "1e-12", "1e300", "inf", "-inf", "nan", "0.5"]),
)
values = st.one_of(
    numbers,
    st.lists(numbers, min_size=0, max_size=7).map(",".join),
    st.lists(st.tuples(numbers, numbers).map(":".join), max_size=3).map(",".join),
    st.sampled_from(["true", "false", "abc", "", "window", "rls", "kalman", "none"]),
    st.text(max_size=8),
)

CASES = [(robot, key) for robot in ROBOT_NAMES
         for key in settable_keys(get_robot(robot).default_config())]


def _run(robot: str, key: str, value: str) -> tuple[object, str, Path]:
    root = Path(tempfile.mkdtemp(prefix="resadapt-fuzz-"))
    out = root / "run"
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["run", robot, "--set", f"{key}={value}", "--duration", "0.01",
                       "--no-plots", "--quiet", "--out", str(out)])
    except SystemExit as exc:  # argparse's own exit
        rc = exc.code
    return rc, err.getvalue(), root


@pytest.mark.parametrize("robot,key", CASES, ids=[f"{r}-{k}" for r, k in CASES])
@settings(max_examples=3, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(value=values)
@example(value="nan")
@example(value="-1")
@example(value="1e9")
@example(value="0")
def test_any_set_value_exits_0_or_2_and_never_leaves_a_partial_folder(robot, key, value):
    rc, err, root = _run(robot, key, value)
    try:
        assert rc in (0, 2), (rc, err)
        entries = {p.name for p in root.iterdir()}
        if rc == 0:
            assert entries == {"run"}, entries  # no staging folder left beside it
            assert RUN_FILES <= {p.name for p in (root / "run").iterdir()}
        else:
            assert entries == set(), entries  # nothing written
            lines = [ln for ln in err.splitlines() if ln.strip()]
            assert len(lines) == 1 and "Traceback" not in err, err
    finally:
        shutil.rmtree(root, ignore_errors=True)
