"""Shared fixtures of the envs2d tests: the configs under conf/ as envs2d objects."""

from __future__ import annotations

import pytest

from envs2d.behaviour import HumanBehaviour
from envs2d.environment import Environment
from envs2d.files import CONF_DIR, load_behaviour_file, load_environment_file
from envs2d.grid import Grid
from envs2d.mdp import Policy, solve_policy

ENV_NAMES = ("env1", "env2", "env3", "env4", "env5")
BEHAVIOUR_NAMES = ("indep", "to_robot", "away_robot")


@pytest.fixture(scope="session")
def grid() -> Grid:
    return Grid()


@pytest.fixture(scope="session")
def environments() -> dict[str, Environment]:
    return {name: load_environment_file(CONF_DIR / "env" / f"{name}.yaml") for name in ENV_NAMES}


@pytest.fixture(scope="session")
def behaviours() -> dict[str, HumanBehaviour]:
    return {
        name: load_behaviour_file(CONF_DIR / "human" / f"{name}.yaml") for name in BEHAVIOUR_NAMES
    }


@pytest.fixture(scope="session")
def policies(grid: Grid, environments: dict[str, Environment]) -> dict[str, Policy]:
    return {name: solve_policy(grid, env) for name, env in environments.items()}
