"""The human's 15 x 15 cell grid world (S1.1).

A cell is an integer pair ``(ix, iy)``; a continuous position is an array ``[x, y]`` in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

Cell = tuple[int, int]
"""A grid cell ``(ix, iy)``, each index in ``0 .. n_cells - 1``."""

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GridParams:
    """Geometry of the cell grid (S1.1)."""

    n_cells: int = 15
    """Cells per axis (S1.1: 15 x 15)."""
    first_centre: float = -0.1
    """Centre of cell 0 on each axis, in m (S1.1)."""
    last_centre: float = 0.6
    """Centre of the last cell on each axis, in m (S1.1)."""

    def __post_init__(self) -> None:
        if self.n_cells < 2:
            raise ValueError(f"GridParams.n_cells must be >= 2, got {self.n_cells}")
        if not self.last_centre > self.first_centre:
            raise ValueError(
                f"GridParams.last_centre ({self.last_centre}) must exceed "
                f"first_centre ({self.first_centre})"
            )


@dataclass(frozen=True)
class Grid:
    """The square cell grid shared by every environment (S1.1).

    Parameters
    ----------
    params : GridParams
        Number of cells and the first and last cell centre (same on both axes).
    """

    params: GridParams = field(default_factory=GridParams)

    @property
    def n_cells(self) -> int:
        """Number of cells per axis."""
        return self.params.n_cells

    @cached_property
    def centres(self) -> FloatArray:
        """Cell centres per axis, shape ``(n_cells,)``, evenly spaced (S1.1)."""
        return np.linspace(self.params.first_centre, self.params.last_centre, self.n_cells)

    @property
    def spacing(self) -> float:
        """Distance between neighbouring cell centres, in m (0.05 by default)."""
        return (self.params.last_centre - self.params.first_centre) / (self.n_cells - 1)

    @property
    def half_width(self) -> float:
        """Half the width of one cell, in m (0.025 by default)."""
        return self.spacing / 2.0

    @property
    def box(self) -> tuple[float, float]:
        """The hard box ``(low, high)`` per axis: the outer cell edges (S1.1).

        ``(-0.125, 0.625)`` by default; the box is the same on both axes.
        """
        return (
            self.params.first_centre - self.half_width,
            self.params.last_centre + self.half_width,
        )

    def cell_of(self, position: npt.ArrayLike) -> Cell:
        """Return the cell whose centre is nearest on each axis, clamped (S1.1).

        Parameters
        ----------
        position : array_like, shape (2,)
            Continuous position ``[x, y]`` in m.

        Returns
        -------
        Cell
            ``(ix, iy)``. A position exactly half-way between two centres maps to the upper cell.
        """
        p = np.asarray(position, dtype=float)
        index = np.floor((p - self.params.first_centre) / self.spacing + 0.5)
        ix, iy = np.clip(index, 0, self.n_cells - 1).astype(int)
        return int(ix), int(iy)

    def centre_of(self, cell: Cell) -> FloatArray:
        """Return the centre ``[x, y]`` of ``cell``, shape ``(2,)``."""
        self.check_cell(cell)
        return np.array([self.centres[cell[0]], self.centres[cell[1]]])

    def edges_of(self, low_index: int, high_index: int) -> tuple[float, float]:
        """Return the outer edges ``(low, high)`` of the inclusive index range, in m."""
        return (
            float(self.centres[low_index]) - self.half_width,
            float(self.centres[high_index]) + self.half_width,
        )

    def contains_cell(self, cell: Cell) -> bool:
        """Whether both indices of ``cell`` lie in ``0 .. n_cells - 1``."""
        return all(0 <= index < self.n_cells for index in cell)

    def check_cell(self, cell: Cell) -> None:
        """Raise ``ValueError`` if ``cell`` is not a cell of this grid."""
        if not self.contains_cell(cell):
            raise ValueError(f"cell {cell} is outside the {self.n_cells} x {self.n_cells} grid")
