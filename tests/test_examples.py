"""Every example runs and prints what its docstring promises (a broken example is a defect)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))
EXPECTED = {  # what each example's output must show
    "01_residual_in_three_lines.py": ("last second (with the residual)",),
    "02_arm_payload.py": ("nominal: rms tracking error 0.7", "residual: rms tracking error 0.0"),
    "03_quadruped_payload.py": ("nominal: fell at", "residual: walked 10 s"),
    "04_biped_mass2x.py": ("nominal: fell at", "residual: walked 5 s", "figure:"),
    "05_residual_in_your_controller.py": ("nominal:  rms tracking error 0.0",
                                          "residual: rms tracking error 0.00",
                                          "skipped across lost readings"),
}


def test_every_example_is_checked():
    assert {p.name for p in EXAMPLES} == set(EXPECTED)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(path, tmp_path):
    proc = subprocess.run([sys.executable, str(path)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for fragment in EXPECTED[path.name]:
        assert fragment in proc.stdout, (fragment, proc.stdout)
