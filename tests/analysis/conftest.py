"""Shared fixtures: one full synthetic sweep, analysed once per session."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from analysis.__main__ import main
from analysis.figure_files import encoding
from tests.analysis import synthetic


@pytest.fixture(scope="session")
def sweep_template(tmp_path_factory: pytest.TempPathFactory) -> synthetic.Sweep:
    """A complete synthetic sweep (2 envs x 3 behaviours x 3 planners x 5 trials); read only."""
    return synthetic.write_sweep(tmp_path_factory.mktemp("template") / "sweep")


@pytest.fixture
def sweep(sweep_template: synthetic.Sweep, tmp_path: Path) -> synthetic.Sweep:
    """A private copy of the synthetic sweep, free to tamper with."""
    root = tmp_path / "sweep"
    shutil.copytree(sweep_template.root, root)
    return synthetic.Sweep(root, sweep_template.keys, sweep_template.written, sweep_template.omegas)


@pytest.fixture(scope="session")
def analysed(sweep_template: synthetic.Sweep, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Report directory of `python -m analysis` run on the complete sweep (exit status 0), its
    figures saved as real files."""
    out = tmp_path_factory.mktemp("report")
    with encoding():
        assert main([str(sweep_template.root), "--out", str(out)]) == 0
    return out
