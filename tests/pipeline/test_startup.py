"""Start-up: ``@hydra.main``'s probe of ``hydra.mode`` is reused, never wrongly
(:func:`pipeline.settings.compose.reuse_mode_probe`, docs/performance.md)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from hydra import initialize_config_dir
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import ConfigCompositionException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from pipeline.settings import compose
from tests.pipeline.conftest import CONF_DIR


@pytest.fixture
def loader(monkeypatch: pytest.MonkeyPatch) -> Iterator[ConfigLoaderImpl]:
    """The config loader ``@hydra.main`` would use, with the probe's reuse installed for this
    test only."""
    monkeypatch.setattr(ConfigLoaderImpl, "load_configuration", _unpatched())
    compose.reuse_mode_probe()
    compose._PROBE.clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        config_loader = GlobalHydra.instance().config_loader()
        assert isinstance(config_loader, ConfigLoaderImpl)
        yield config_loader
    compose._PROBE.clear()


def _unpatched() -> Any:
    """Hydra's own ``load_configuration`` (unwrapped if an earlier test installed the reuse)."""
    load = ConfigLoaderImpl.load_configuration
    return getattr(load, "hydra_load", load)


def _probe(loader: ConfigLoaderImpl, overrides: list[str]) -> DictConfig:
    """What ``Hydra.get_mode`` composes."""
    return loader.load_configuration(
        "config", list(overrides), RunMode.MULTIRUN, validate_sweep_overrides=False
    )


def _tree(cfg: DictConfig) -> Any:
    return OmegaConf.to_container(cfg, resolve=False)


@pytest.mark.parametrize("mode", [RunMode.RUN, RunMode.MULTIRUN])
def test_the_reused_probe_is_the_config_hydra_composes(
    loader: ConfigLoaderImpl, mode: RunMode
) -> None:
    overrides = ["planner=ca", "trial=3", "results_dir=/tmp/x"]
    probe = _probe(loader, overrides)
    assert probe.hydra.mode is None  # so _run_app appends hydra.mode=<mode>
    with_mode = [*overrides, f"hydra.mode={mode.name}"]
    reused = loader.load_configuration("config", with_mode, mode)
    assert reused is probe
    fresh = loader.load_configuration("config", with_mode, mode)  # given once: composed anew
    assert fresh is not probe
    assert _tree(reused) == _tree(fresh)
    assert reused.hydra.mode == mode
    assert list(reused.hydra.overrides.hydra) == [f"hydra.mode={mode.name}"]


def test_a_probe_of_other_overrides_is_not_reused(loader: ConfigLoaderImpl) -> None:
    probe = _probe(loader, ["planner=ca"])
    cfg = loader.load_configuration("config", ["planner=casi_06", "hydra.mode=RUN"], RunMode.RUN)
    assert cfg is not probe
    assert (probe.planner.name, cfg.planner.name) == ("ca", "casi_06")  # not ca's, reused
    assert OmegaConf.select(cfg, "hydra.runtime.choices.planner") == "casi_06"


def test_a_probe_is_not_reused_after_the_environment_changed(
    loader: ConfigLoaderImpl, monkeypatch: pytest.MonkeyPatch
) -> None:
    probe = _probe(loader, ["planner=ca"])
    monkeypatch.setenv("CASI_STARTUP_TEST", "changed")  # hydra.job.env_copy could read it
    cfg = loader.load_configuration("config", ["planner=ca", "hydra.mode=RUN"], RunMode.RUN)
    assert cfg is not probe


def test_a_sweep_in_a_single_run_is_still_refused(loader: ConfigLoaderImpl) -> None:
    _probe(loader, ["planner=ca,casi_06"])
    with pytest.raises(ConfigCompositionException, match="Ambiguous value"):
        loader.load_configuration("config", ["planner=ca,casi_06", "hydra.mode=RUN"], RunMode.RUN)
