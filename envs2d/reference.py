"""The reference trajectory the human tracks during one environment step (S2.2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from envs2d.grid import Cell, FloatArray
from envs2d.mdp import Policy

if TYPE_CHECKING:  # imported where the spline is built: scipy.interpolate is slow to import
    from scipy.interpolate import CubicSpline


@dataclass(frozen=True)
class ReferenceParams:
    """Timing of the reference trajectory (S2.2)."""

    seconds_per_cell: float = 0.5
    """Time between consecutive cells (S2.2: 0.1 m/s straight, 0.14 m/s diagonal)."""
    min_cells: int = 4
    """Minimum number of cells; the goal is repeated to reach it (S2.2)."""

    def __post_init__(self) -> None:
        if not self.seconds_per_cell > 0.0:
            raise ValueError(f"seconds_per_cell must be > 0, got {self.seconds_per_cell}")
        # CubicSpline accepts 2 or 3 knots too (a line, a parabola); S2.2 always has >= 4.
        if self.min_cells < 2:
            raise ValueError(f"min_cells must be >= 2, got {self.min_cells}")


@dataclass(frozen=True)
class Reference:
    """The reference ``r(t)`` on ``[0, duration]`` (S2.2).

    Attributes
    ----------
    cells : tuple of Cell
        The policy's cells from the human's current cell, ending with the goal.
    times : ndarray, shape (M,)
        Knot times ``0, 0.5, 1.0, ...`` s.
    points : ndarray, shape (M, 2)
        Knots: cell centres, the first replaced by the human's exact position.
    spline : CubicSpline
        Not-a-knot cubic spline through the knots, both axes at once.
    """

    cells: tuple[Cell, ...]
    times: FloatArray
    points: FloatArray
    spline: CubicSpline

    @property
    def duration(self) -> float:
        """``T_ref``: the time of the last knot, in s."""
        return float(self.times[-1])

    def __call__(self, t: npt.ArrayLike) -> FloatArray:
        """Evaluate ``r(t)``, shape ``t.shape + (2,)``; times past ``T_ref`` hold the end point."""
        clipped = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        return np.asarray(self.spline(clipped), dtype=float)


def reference_cells(policy: Policy, start: Cell, min_cells: int) -> list[Cell]:
    """Roll the policy from ``start`` until the goal is appended and ``min_cells`` are held (S2.2).

    The goal is repeated if the path is shorter than ``min_cells``.
    """
    cells = policy.path(start)
    cells.extend([policy.goal_cell] * max(0, min_cells - len(cells)))
    return cells


def reference_trajectory(
    policy: Policy, position: npt.ArrayLike, params: ReferenceParams | None = None
) -> Reference:
    """Build the reference of one environment step from the human's position (S2.2).

    Parameters
    ----------
    policy : Policy
        The environment's MDP policy (S2.1).
    position : array_like, shape (2,)
        The human's exact current position ``pH``.
    params : ReferenceParams, optional
        Timing; the values of S2.2 if omitted.

    Returns
    -------
    Reference
    """
    from scipy.interpolate import CubicSpline  # here, not at start-up (docs/performance.md)

    params = params if params is not None else ReferenceParams()
    p = np.asarray(position, dtype=float)
    cells = reference_cells(policy, policy.grid.cell_of(p), params.min_cells)
    points = np.array([policy.grid.centre_of(cell) for cell in cells])
    points[0] = p
    times = params.seconds_per_cell * np.arange(len(cells), dtype=float)
    spline = CubicSpline(times, points, axis=0, bc_type="not-a-knot")
    return Reference(tuple(cells), times, points, spline)
