"""Value iteration and the policy's test vectors (S2.1)."""

from __future__ import annotations

import numpy as np
import pytest

from envs2d.mdp import ACTIONS, Policy

PATHS = {
    "env1": [(8, 2), (9, 3), (10, 4), (11, 5), (12, 6), (12, 7), (12, 8), (12, 9), (11, 10),
             (10, 10), (9, 11), (8, 12)],
    "env2": [(8, 2), (7, 2), (6, 2), (5, 3), (5, 4), (5, 5), (5, 6), (5, 7), (5, 8), (5, 9),
             (6, 10), (7, 11), (8, 12)],
    "env3": [(8, 2), (8, 3), (8, 4), (9, 5), (10, 6), (10, 7), (10, 8), (10, 9), (10, 10),
             (9, 11), (8, 12)],
    "env4": [(8, 2), (9, 2), (10, 3), (11, 4), (12, 5), (12, 6), (12, 7), (12, 8), (12, 9),
             (11, 10), (10, 10), (9, 11), (8, 12)],
    "env5": [(8, 2), (8, 3), (9, 4), (10, 5), (11, 6), (12, 7), (13, 8), (13, 9), (13, 10),
             (13, 11), (12, 12), (11, 12), (10, 12), (9, 12), (8, 12)],
}  # fmt: skip
VALUES = {"env1": -11.0, "env2": -12.0, "env3": -10.0, "env4": -12.0, "env5": -14.0}


@pytest.mark.parametrize("name", sorted(PATHS))
def test_paths_and_values_of_s2_1(name: str, policies: dict[str, Policy]) -> None:
    policy = policies[name]
    assert policy.path((8, 2)) == PATHS[name]
    assert policy.values[8, 2] == VALUES[name]
    assert policy.values[8, 12] == 0.0
    assert ACTIONS[int(policy.actions[8, 12])] == (0, 0)  # stay at the goal
    assert policy.n_sweeps < 60  # "a few dozen sweeps"


def test_extra_start_cells_of_s2_1(policies: dict[str, Policy]) -> None:
    env1 = policies["env1"].path((7, 2))
    assert len(env1) - 1 == 12
    assert env1[1:] == PATHS["env1"]
    env2 = policies["env2"].path((9, 2))
    assert len(env2) - 1 == 13
    assert env2[1:] == PATHS["env2"]


def test_values_are_king_move_distances_away_from_obstacle(policies: dict[str, Policy]) -> None:
    # Far from the obstacle, -V is the Chebyshev distance to the goal.
    values = policies["env2"].values
    for cell in [(8, 14), (0, 12), (14, 14), (8, 11)]:
        assert values[cell] == -max(abs(cell[0] - 8), abs(cell[1] - 12))
    assert np.all(values <= 0.0)
