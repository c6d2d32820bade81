"""The original's integration of the human's step (envs2d.original_sde, ORIGINAL 2.4)."""

from __future__ import annotations

import numpy as np
import pytest

from envs2d.original_sde import original_human_path

CONTROLS = np.array([[0.43, 0.44], [0.1, 0.09], *([[-0.01, 0.002]] * 13)])


def _path(increments: np.ndarray, per_interval: int = 2) -> tuple[np.ndarray, np.ndarray]:
    return original_human_path(
        np.array([0.3, 0.0]), np.zeros(2), CONTROLS, 0.1, 0.5, 1.0, increments, per_interval
    )


def test_noise_is_additive_and_the_recorded_walk_is_the_drawn_one() -> None:
    """The drift does not depend on the position, so the noise adds to the noise-free path at
    every recorded instant: the recorded walk is exactly the cumulated draws."""
    draws = np.random.default_rng(3).normal(0.0, 0.005, size=(100, 2))
    noisy, noisy_v = _path(draws)
    quiet, quiet_v = _path(np.zeros((100, 2)))
    walk = np.vstack([np.zeros(2), np.cumsum(draws, axis=0)])
    np.testing.assert_allclose(noisy - quiet, walk, atol=1e-15)
    np.testing.assert_array_equal(noisy_v, quiet_v)


def test_heun_velocity_lags_the_exact_one() -> None:
    """Heun's trapezoid on a 0.02-s grid over piecewise-constant forces: the end velocity is
    ``D sum(u_1..u_10) / mH`` minus ``(h / 2) (u_1 - u_11) / mH`` plus, at knots that rounding puts
    after a grid point, ``(h / 2) (u_k - u_{k+1}) / mH``; here every u_k from u_3 on is equal, so
    only the first two terms remain."""
    _, velocity = _path(np.zeros((100, 2)))
    exact = 0.1 * CONTROLS[:10].sum(axis=0) / 0.5
    lag = 0.01 * (CONTROLS[0] - CONTROLS[10]) / 0.5
    shifted = 0.01 * (CONTROLS[1] - CONTROLS[2]) / 0.5  # the knot at 0.2 s, if it shifts
    deviation = velocity[-1] - (exact - lag)
    assert np.all((np.abs(deviation) < 1e-12) | (np.abs(deviation + shifted) < 1e-12))
    assert np.abs(velocity[-1] - exact).max() > 0.008


def test_sub_steps_must_fill_grid_steps() -> None:
    with pytest.raises(ValueError, match="not a multiple of 3"):
        _path(np.zeros((100, 2)), per_interval=3)
