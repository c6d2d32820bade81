"""An environment: one box obstacle in the cell grid, the human's start and goal (S1.2).

An environment is data: a new one is a new YAML file under ``conf/env/`` (S9), turned into
an :class:`Environment` by :func:`load_environment`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from envs2d.grid import Cell, Grid
from envs2d.validation import Checker, ConfigError

_REQUIRED_KEYS = ("name", "obstacle", "human_start", "human_goal_cell")
_OBSTACLE_KEYS = ("ix", "iy")


class EnvironmentConfigError(ConfigError):
    """An environment mapping is malformed; the message names file, key and value."""


@dataclass(frozen=True)
class ObstacleBox:
    """An axis-aligned box ``[x0, x1] x [y0, y1]`` in m."""

    x0: float
    x1: float
    y0: float
    y1: float

    def contains(self, position: npt.ArrayLike, margin: float = 0.0) -> bool:
        """Whether ``position`` lies inside the box grown by ``margin`` on every side."""
        x, y = np.asarray(position, dtype=float)
        return bool(
            self.x0 - margin < x < self.x1 + margin and self.y0 - margin < y < self.y1 + margin
        )


@dataclass(frozen=True)
class Environment:
    """One environment of the benchmark (S1.2).

    Attributes
    ----------
    name : str
        Environment name, e.g. ``env1``.
    obstacle_ix, obstacle_iy : tuple of int
        Inclusive cell-index ranges ``(low, high)`` of the box obstacle (S1.2).
    human_start : tuple of float
        The human's start position ``(x, y)`` in m (S2.5: ``(0.3, 0.0)``).
    human_goal_cell : Cell
        The human's goal cell (S1.1: ``(8, 12)``, centre ``(0.3, 0.5)``).
    """

    name: str
    obstacle_ix: tuple[int, int]
    obstacle_iy: tuple[int, int]
    human_start: tuple[float, float] = (0.3, 0.0)
    human_goal_cell: Cell = (8, 12)

    def is_obstacle_cell(self, cell: Cell) -> bool:
        """Whether ``cell`` lies in the obstacle's inclusive index ranges (S1.1)."""
        return (
            self.obstacle_ix[0] <= cell[0] <= self.obstacle_ix[1]
            and self.obstacle_iy[0] <= cell[1] <= self.obstacle_iy[1]
        )

    def obstacle_mask(self, grid: Grid) -> npt.NDArray[np.bool_]:
        """Boolean mask ``[ix, iy]`` of obstacle cells, shape ``(n_cells, n_cells)``."""
        mask = np.zeros((grid.n_cells, grid.n_cells), dtype=bool)
        mask[
            self.obstacle_ix[0] : self.obstacle_ix[1] + 1,
            self.obstacle_iy[0] : self.obstacle_iy[1] + 1,
        ] = True
        return mask

    def obstacle_box(self, grid: Grid) -> ObstacleBox:
        """The area the obstacle covers, from its cells' outer edges (S1.2)."""
        x0, x1 = grid.edges_of(*self.obstacle_ix)
        y0, y1 = grid.edges_of(*self.obstacle_iy)
        return ObstacleBox(x0, x1, y0, y1)


def load_environment(
    mapping: Mapping[str, Any], source: str, grid: Grid | None = None
) -> Environment:
    """Validate a plain mapping and build an :class:`Environment` (S1.2, S9).

    Expected keys: ``name`` (str), ``obstacle: {ix: [lo, hi], iy: [lo, hi]}`` (inclusive cell
    indices), ``human_start: [x, y]`` (m) and ``human_goal_cell: [ix, iy]``.

    Parameters
    ----------
    mapping : Mapping
        The environment's config (the top level of a ``conf/env/*.yaml`` file).
    source : str
        Where ``mapping`` came from; repeated in every error message.
    grid : Grid, optional
        The grid the indices refer to; the default grid of S1.1 if omitted.

    Returns
    -------
    Environment

    Raises
    ------
    EnvironmentConfigError
        If a key is missing or unknown, a value has the wrong type, an index lies outside the grid,
        a range is reversed, or the start or goal lies in the obstacle or outside the box.
    """
    grid = grid if grid is not None else Grid()
    check = Checker(source, EnvironmentConfigError)
    top = check.mapping(mapping, "<top level>")
    check.keys(top, "", _REQUIRED_KEYS)
    name = check.string(top["name"], "name")
    obstacle = check.mapping(top["obstacle"], "obstacle")
    check.keys(obstacle, "obstacle", _OBSTACLE_KEYS)
    ranges = []
    for axis in _OBSTACLE_KEYS:
        key = f"obstacle.{axis}"
        low, high = check.integer_pair(obstacle[axis], key)
        if not 0 <= low <= high < grid.n_cells:
            raise check.fail(key, [low, high], f"expected 0 <= low <= high <= {grid.n_cells - 1}")
        ranges.append((low, high))
    human_start = check.real_pair(top["human_start"], "human_start")
    goal_cell = check.integer_pair(top["human_goal_cell"], "human_goal_cell")
    if not grid.contains_cell(goal_cell):
        raise check.fail("human_goal_cell", list(goal_cell), "cell outside the grid")
    environment = Environment(name, ranges[0], ranges[1], human_start, goal_cell)
    box_low, box_high = grid.box
    if not all(box_low < coordinate < box_high for coordinate in human_start):
        raise check.fail(
            "human_start", list(human_start), f"outside the box ({box_low}, {box_high})^2"
        )
    if environment.obstacle_box(grid).contains(human_start):
        raise check.fail("human_start", list(human_start), "inside the obstacle")
    if environment.is_obstacle_cell(goal_cell):
        raise check.fail("human_goal_cell", list(goal_cell), "an obstacle cell")
    return environment
