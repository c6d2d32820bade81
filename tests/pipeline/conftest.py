"""Shared helpers of the pipeline tests: compose the project's real configs."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pipeline.settings.config import TrialSettings, build_settings
from tests.pipeline.sweeping import run_sweep

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def compose_plain(overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The resolved trial config for ``overrides``, as plain data (no hydra node)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=list(overrides))
    return cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))


@pytest.fixture
def settings_for(tmp_path: Path) -> Callable[..., TrialSettings]:
    """Build validated settings from overrides, writing results under ``tmp_path``."""

    def make(*overrides: str) -> TrialSettings:
        return build_settings(compose_plain([f"results_dir={tmp_path}", *overrides]))

    return make


@pytest.fixture(scope="session")
def tiny_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """One complete tiny sweep on two joblib workers (read only): results folder and stdout."""
    root = tmp_path_factory.mktemp("tiny")
    proc = run_sweep(root / "results", "hydra.launcher.n_jobs=2", cwd=root)
    return root / "results", proc.stdout


@pytest.fixture
def finished(tiny_sweep: tuple[Path, str], tmp_path: Path) -> Path:
    """A private copy of a complete tiny sweep, free to tamper with."""
    copy = tmp_path / "results"
    shutil.copytree(tiny_sweep[0], copy)
    return copy
