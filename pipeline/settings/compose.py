"""The one module that composes the project's configs with Hydra's compose API, for code that
runs outside ``python -m pipeline.run`` (the benchmarks, the NLP cache, tests).

``pipeline.run`` gets its composed config from ``@hydra.main``; both end in
:func:`pipeline.settings.config.build_settings`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pipeline.settings.config import TrialSettings, build_settings

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
#: The paper's planners (conf/planner/): CA and CASI at Omega_max 0.6 and 0.3.
PLANNERS = ("ca", "casi_06", "casi_03")


def compose_settings(overrides: list[str]) -> TrialSettings:
    """Settings of one trial from the project's configs and ``overrides``."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    plain = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
    return build_settings(plain)
