"""The one module that composes the project's configs with Hydra's compose API, for code that
runs outside ``python -m pipeline.run`` (the benchmarks, the NLP cache, tests).

``pipeline.run`` gets its composed config from ``@hydra.main``; both end in
:func:`pipeline.settings.config.build_settings`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from envs2d.files import CONF_DIR
from pipeline.settings.config import TrialSettings, build_settings

#: The paper's planners (conf/planner/): CA and CASI at Omega_max 0.6 and 0.3.
PLANNERS = ("ca", "casi_06", "casi_03")


def compose_config(
    overrides: Sequence[str] = (), conf_dir: Path = CONF_DIR, *, with_hydra: bool = False
) -> dict[str, Any]:
    """The resolved config of one trial as plain data (no ``hydra`` node).

    Parameters
    ----------
    overrides : sequence of str
        Command-line style overrides (``planner=ca``, ``world.noise_sigma=0``).
    conf_dir : Path
        The config folder holding ``config.yaml`` (the project's ``conf/`` by default).
    with_hydra : bool
        Keep the ``hydra`` node, unresolved (its interpolations need Hydra's runtime): the
        whole tree of keys a user can override.
    """
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        cfg = compose(
            config_name="config", overrides=list(overrides), return_hydra_config=with_hydra
        )
    return cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=not with_hydra))


def compose_settings(overrides: list[str]) -> TrialSettings:
    """Settings of one trial from the project's configs and ``overrides``."""
    return build_settings(compose_config(overrides))
