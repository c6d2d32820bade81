"""The cell grid (S1.1)."""

from __future__ import annotations

import numpy as np
import pytest

from envs2d.grid import Grid, GridParams


def test_centres_and_box(grid: Grid) -> None:
    assert grid.n_cells == 15
    np.testing.assert_allclose(grid.centres, np.linspace(-0.1, 0.6, 15))
    assert grid.spacing == pytest.approx(0.05)
    assert grid.box == pytest.approx((-0.125, 0.625))


@pytest.mark.parametrize(
    ("position", "cell"),
    [
        ((0.3, 0.0), (8, 2)),
        ((0.3, 0.5), (8, 12)),
        ((-0.1, 0.6), (0, 14)),
        ((0.324, 0.026), (8, 3)),
        ((-5.0, 5.0), (0, 14)),  # clamped
        ((0.6249, -0.1249), (14, 0)),
    ],
)
def test_cell_of_nearest_centre_clamped(grid: Grid, position: tuple, cell: tuple) -> None:
    assert grid.cell_of(position) == cell


def test_centre_of_roundtrip(grid: Grid) -> None:
    for ix in range(15):
        for iy in range(15):
            assert grid.cell_of(grid.centre_of((ix, iy))) == (ix, iy)
    with pytest.raises(ValueError, match="outside"):
        grid.centre_of((15, 0))


def test_invalid_params() -> None:
    with pytest.raises(ValueError, match="n_cells"):
        GridParams(n_cells=1)
