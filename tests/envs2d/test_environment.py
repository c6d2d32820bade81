"""Environments and their loader (S1.2, S9)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs2d.behaviour import load_behaviour
from envs2d.environment import Environment, EnvironmentConfigError, load_environment
from envs2d.files import load_environment_file
from envs2d.grid import Grid
from envs2d.mdp import solve_policy
from envs2d.world import World

# S1.2: inclusive ranges and the area they cover.
TABLE = {
    "env1": ((2, 11), (6, 9), (-0.025, 0.475, 0.175, 0.375)),
    "env2": ((6, 13), (3, 7), (0.175, 0.575, 0.025, 0.275)),
    "env3": ((0, 9), (6, 9), (-0.125, 0.375, 0.175, 0.375)),
    "env4": ((4, 11), (5, 9), (0.075, 0.475, 0.125, 0.375)),
    "env5": ((3, 12), (8, 11), (0.025, 0.525, 0.275, 0.475)),
}

VALID: dict[str, Any] = {
    "name": "envx",
    "obstacle": {"ix": [2, 11], "iy": [6, 9]},
    "human_start": [0.3, 0.0],
    "human_goal_cell": [8, 12],
}


@pytest.mark.parametrize("name", sorted(TABLE))
def test_table_of_s1_2(name: str, environments: dict[str, Environment], grid: Grid) -> None:
    env = environments[name]
    ix, iy, area = TABLE[name]
    assert (env.obstacle_ix, env.obstacle_iy) == (ix, iy)
    box = env.obstacle_box(grid)
    assert (box.x0, box.x1, box.y0, box.y1) == pytest.approx(area)
    assert env.obstacle_mask(grid).sum() == 40
    assert env.human_start == (0.3, 0.0)
    assert env.human_goal_cell == (8, 12)
    assert not env.is_obstacle_cell((8, 2))
    assert not env.is_obstacle_cell((8, 12))


def _with(path: tuple[str, ...], value: Any) -> dict[str, Any]:
    mapping = copy.deepcopy(VALID)
    target = mapping
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return mapping


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        (("name",), KeyError, "name"),
        (("colour",), "red", "colour"),
        (("obstacle", "ix"), [2, 15], "obstacle.ix"),
        (("obstacle", "ix"), [11, 2], "obstacle.ix"),
        (("obstacle", "iy"), [6.0, 9], "obstacle.iy[0]"),
        (("obstacle", "iz"), [6, 9], "obstacle.iz"),
        (("human_start",), [0.3], "human_start"),
        (("human_start",), [0.3, "0"], "human_start[1]"),
        (("human_start",), [0.3, 0.25], "human_start"),  # inside the obstacle
        (("human_start",), [0.3, 0.7], "human_start"),  # outside the box
        (("human_goal_cell",), [8, 7], "human_goal_cell"),  # an obstacle cell
        (("human_goal_cell",), [True, 12], "human_goal_cell[0]"),
    ],
)
def test_loader_errors_name_file_key_value(path: tuple, value: Any, key: str) -> None:
    with pytest.raises(EnvironmentConfigError) as info:
        load_environment(_with(path, value), "conf/env/bad.yaml")
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert message.startswith("conf/env/bad.yaml: ")
    assert info.value.key == key
    assert f": {key}: " in message


def test_loader_accepts_valid() -> None:
    env = load_environment(VALID, "inline")
    assert env.name == "envx"


def test_new_environment_file_runs_without_code_change(tmp_path: Path) -> None:
    path = tmp_path / "env_wall.yaml"
    path.write_text(
        "name: env_wall\nobstacle: {ix: [3, 14], iy: [7, 8]}\n"
        "human_start: [0.3, 0.0]\nhuman_goal_cell: [8, 12]\n"
    )
    environment = load_environment_file(path)
    policy = solve_policy(Grid(), environment)
    path_cells = policy.path((8, 2))
    assert path_cells[-1] == (8, 12)
    assert not any(environment.is_obstacle_cell(cell) for cell in path_cells)
    indep = load_behaviour(
        {
            "name": "indep",
            "label": "H-Indep-R",
            "terms": [
                {"kind": "tracking", "weight": 1.0},
                {"kind": "control_effort", "weight": 1e-4},
            ],
        },
        "inline",
    )
    world = World(environment, indep, np.random.default_rng(0), policy=policy)
    world.reset((0.3, 0.0), (0.0, 0.0), (0.4, 0.0), (0.0, 0.0))
    assert world.step((0.0, 0.0)).human_position.shape == (101, 2)
