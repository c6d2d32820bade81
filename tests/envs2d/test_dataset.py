"""The initial dataset (S2.5)."""

from __future__ import annotations

import numpy as np

from envs2d.behaviour import HumanBehaviour
from envs2d.dataset import DatasetParams, initial_dataset
from envs2d.environment import Environment


def test_shape_and_pair_rule(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    inputs, outputs = initial_dataset(
        environments["env2"], behaviours["away_robot"], np.random.default_rng(1)
    )
    assert inputs.shape == (45, 4)
    assert outputs.shape == (45, 2)
    np.testing.assert_array_equal(inputs[:, 2:], np.tile((0.4, 0.0), (45, 1)))  # robot held still
    for rollout, start in enumerate(((0.3, 0.0), (0.25, 0.0), (0.35, 0.0))):
        rows = slice(15 * rollout, 15 * (rollout + 1))
        human = inputs[rows, :2]
        np.testing.assert_array_equal(human[0], start)
        # Output t is pH_{t+1} - pH_t: the next input's position minus this one's.
        np.testing.assert_allclose(human[1:] - human[:-1], outputs[rows][:-1], atol=1e-15)
    assert np.all(np.linalg.norm(outputs, axis=1) < 0.5)


def test_parameters_and_determinism(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    params = DatasetParams(starts=((0.3, 0.0), (0.2, -0.05)), steps_per_rollout=4)
    assert params.n_pairs == 8
    a = initial_dataset(environments["env1"], behaviours["indep"], np.random.default_rng(9), params)
    b = initial_dataset(environments["env1"], behaviours["indep"], np.random.default_rng(9), params)
    assert a.inputs.shape == (8, 4)
    assert np.array_equal(a.inputs, b.inputs)
    assert np.array_equal(a.outputs, b.outputs)
