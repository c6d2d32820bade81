"""The reference trajectory (S2.2)."""

from __future__ import annotations

import numpy as np
import pytest

from envs2d.grid import Grid
from envs2d.mdp import Policy
from envs2d.reference import ReferenceParams, reference_trajectory


def test_knots_from_the_policy_path(policies: dict[str, Policy], grid: Grid) -> None:
    position = np.array([0.31, -0.012])
    reference = reference_trajectory(policies["env1"], position)
    path = policies["env1"].path((8, 2))
    assert list(reference.cells) == path
    np.testing.assert_array_equal(reference.points[0], position)
    for cell, point in zip(reference.cells[1:], reference.points[1:], strict=True):
        np.testing.assert_array_equal(point, grid.centre_of(cell))
    np.testing.assert_allclose(reference.times, 0.5 * np.arange(len(path)))
    assert reference.duration == pytest.approx(0.5 * (len(path) - 1))
    np.testing.assert_allclose(reference(reference.times), reference.points, atol=1e-14)


def test_not_a_knot_third_derivative_continuous(policies: dict[str, Policy]) -> None:
    reference = reference_trajectory(policies["env2"], (0.3, 0.0))
    third = reference.spline.derivative(3)
    for knot in (reference.times[1], reference.times[-2]):
        np.testing.assert_allclose(third(knot - 1e-9), third(knot + 1e-9), atol=1e-6)


def test_goal_repeated_to_four_cells(policies: dict[str, Policy], grid: Grid) -> None:
    at_goal = reference_trajectory(policies["env3"], (0.301, 0.499))
    assert at_goal.cells == ((8, 12),) * 4
    assert at_goal.duration == pytest.approx(1.5)
    near_goal = reference_trajectory(policies["env3"], grid.centre_of((9, 11)))
    assert near_goal.cells == ((9, 11), (8, 12), (8, 12), (8, 12))


def test_end_point_held_after_duration(policies: dict[str, Policy]) -> None:
    reference = reference_trajectory(policies["env1"], (0.3, 0.0), ReferenceParams())
    np.testing.assert_array_equal(reference(reference.duration + 3.0), reference.points[-1])
