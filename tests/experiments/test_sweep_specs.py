"""Every sweep spec shipped in experiments/ resolves (names, keys and values all valid)."""

from pathlib import Path

import pytest

from resadapt.experiments.sweep import load_spec

SPECS = sorted((Path(__file__).parents[2] / "experiments").glob("*.toml"))


def test_specs_are_shipped():
    assert len(SPECS) >= 8


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_spec_resolves(path):
    spec, cells = load_spec(path)
    assert cells and spec.name.replace("-", "_") == path.stem
