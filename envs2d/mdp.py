"""The human's grid MDP and its value-iteration policy (S1.1, S2.1).

States are the cells of the grid, actions the nine king moves of S1.1, transitions deterministic
with each axis clamped to the grid. Value iteration runs with discount 1 from ``V = 0`` and the
policy takes the first maximal action, so the tie-break order of :data:`ACTIONS` is part of the
method (the test vectors of S2.1 depend on it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from envs2d.environment import Environment
from envs2d.grid import Cell, Grid

ACTIONS: tuple[tuple[int, int], ...] = (
    (0, 0),  # 0 stay
    (1, 0),  # 1 right
    (0, 1),  # 2 up
    (-1, 0),  # 3 left
    (0, -1),  # 4 down
    (1, 1),  # 5 up-right
    (1, -1),  # 6 down-right
    (-1, 1),  # 7 up-left
    (-1, -1),  # 8 down-left
)
"""The nine king moves ``(dix, diy)`` in the order of S1.1, which is also the tie-break order."""


@dataclass(frozen=True)
class MDPParams:
    """Rewards and stopping rule of the value iteration (S1.1, S2.1)."""

    step_reward: float = -1.0
    """Reward of every cell (S1.1: the ``-1`` of ``R(s)``)."""
    goal_bonus: float = 1.0
    """Added at the goal cell (S1.1: ``+1[s is goal]``, so the goal's reward is 0)."""
    obstacle_penalty: float = -10.0
    """Added at obstacle cells (S1.1: ``-10[s is an obstacle cell]``)."""
    tolerance: float = 1e-5
    """Stop when ``max(dV) - min(dV)`` falls below this (S2.1)."""
    max_sweeps: int = 10_000
    """Guard against a non-converging configuration; S2.1 converges in a few dozen sweeps."""


@dataclass(frozen=True)
class Policy:
    """The deterministic MDP policy of one environment (S2.1).

    Attributes
    ----------
    grid : Grid
        The grid the cells refer to.
    values : ndarray, shape (n_cells, n_cells)
        Converged values ``V[ix, iy]``.
    actions : ndarray of int, shape (n_cells, n_cells)
        Index into :data:`ACTIONS` of the chosen move at ``[ix, iy]``.
    goal_cell : Cell
        The goal cell (its action is "stay").
    n_sweeps : int
        Number of value-iteration sweeps run.
    """

    grid: Grid
    values: npt.NDArray[np.float64]
    actions: npt.NDArray[np.int_]
    goal_cell: Cell
    n_sweeps: int

    def next_cell(self, cell: Cell) -> Cell:
        """The cell reached from ``cell`` by the policy's move (clamped, S1.1)."""
        self.grid.check_cell(cell)
        move = ACTIONS[int(self.actions[cell])]
        return _clamped_move(cell, move, self.grid.n_cells)

    def path(self, start: Cell) -> list[Cell]:
        """The policy's cells from ``start`` to the goal, both included (S2.1).

        Raises
        ------
        RuntimeError
            If the policy does not reach the goal (cannot happen for a converged policy).
        """
        cells = [start]
        for _ in range(self.grid.n_cells**2):
            if cells[-1] == self.goal_cell:
                return cells
            cells.append(self.next_cell(cells[-1]))
        raise RuntimeError(f"the policy does not reach the goal {self.goal_cell} from {start}")


def _clamped_move(cell: Cell, move: tuple[int, int], n_cells: int) -> Cell:
    ix = min(max(cell[0] + move[0], 0), n_cells - 1)
    iy = min(max(cell[1] + move[1], 0), n_cells - 1)
    return ix, iy


def rewards(grid: Grid, environment: Environment, params: MDPParams) -> npt.NDArray[np.float64]:
    """Cell rewards ``R[ix, iy] = -1 + 1[goal] - 10[obstacle]`` (S1.1)."""
    reward = np.full((grid.n_cells, grid.n_cells), params.step_reward)
    reward[environment.human_goal_cell] += params.goal_bonus
    reward[environment.obstacle_mask(grid)] += params.obstacle_penalty
    return reward


def solve_policy(grid: Grid, environment: Environment, params: MDPParams | None = None) -> Policy:
    """Run value iteration with discount 1 and first-wins tie-break (S2.1).

    Each sweep computes ``Q(s, a) = R(s) + V(next(s, a))`` and ``V = max_a Q`` from ``V = 0``,
    until ``max(dV) - min(dV) < tolerance``. The policy is the first maximal action of the last
    sweep's ``Q``.

    Parameters
    ----------
    grid : Grid
        The cell grid (S1.1).
    environment : Environment
        Supplies the obstacle cells and the goal cell.
    params : MDPParams, optional
        Rewards and stopping rule; the values of S1.1 and S2.1 if omitted.

    Returns
    -------
    Policy

    Raises
    ------
    RuntimeError
        If the stopping rule is not met within ``params.max_sweeps`` sweeps.
    """
    params = params if params is not None else MDPParams()
    n = grid.n_cells
    reward = rewards(grid, environment, params)
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    # next_ix[a], next_iy[a]: the clamped successor of every cell under action a (S1.1).
    next_ix = np.stack([np.clip(ix + dx, 0, n - 1) for dx, _ in ACTIONS])
    next_iy = np.stack([np.clip(iy + dy, 0, n - 1) for _, dy in ACTIONS])
    values = np.zeros((n, n))
    for sweep in range(1, params.max_sweeps + 1):
        q = reward[np.newaxis] + values[next_ix, next_iy]
        new_values = q.max(axis=0)
        change = new_values - values
        values = new_values
        if change.max() - change.min() < params.tolerance:
            # np.argmax returns the first maximum: the tie-break order of ACTIONS (S2.1).
            actions = np.argmax(q, axis=0)
            return Policy(grid, values, actions, environment.human_goal_cell, sweep)
    raise RuntimeError(f"value iteration did not converge in {params.max_sweeps} sweeps")
