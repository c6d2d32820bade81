"""Reading environment and behaviour YAML files (for the render command and the tests).

The experiment itself never reads these files here: its config layer composes them and hands
plain mappings to :func:`envs2d.environment.load_environment` and
:func:`envs2d.behaviour.load_behaviour`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from envs2d.behaviour import BehaviourError, HumanBehaviour, load_behaviour
from envs2d.environment import Environment, load_environment

REPO_ROOT = Path(__file__).resolve().parent.parent
"""The repository holding this package (``conf/`` lives beside it)."""
CONF_DIR = REPO_ROOT / "conf"
"""The default config directory."""


def read_yaml(path: str | Path) -> Any:
    """Return the parsed content of the YAML file at ``path``."""
    with Path(path).open(encoding="utf-8") as stream:
        return yaml.safe_load(stream)


def load_environment_file(path: str | Path) -> Environment:
    """Read and validate an environment file such as ``conf/env/env1.yaml`` (S1.2)."""
    return load_environment(read_yaml(path), str(path))


def load_behaviour_file(path: str | Path) -> HumanBehaviour:
    """Read and validate a behaviour file such as ``conf/human/indep.yaml`` (S1.3).

    Raises
    ------
    BehaviourError
        Also when the behaviour's ``name`` is not the file's name (the name chooses the records'
        folder, so a copied file must be renamed inside too).
    """
    behaviour = load_behaviour(read_yaml(path), str(path))
    stem = Path(path).stem
    if behaviour.name != stem:
        raise BehaviourError(
            str(path),
            "name",
            behaviour.name,
            f"must equal the file name {stem!r}: the name chooses the records' folder; "
            f"write name: {stem}",
        )
    return behaviour
