"""How the robot executes its control (S7, ORIGINAL 2.4): the corrected and the original way."""

from __future__ import annotations

import numpy as np


def original_robot_step(
    control: np.ndarray, position_bounds: tuple[float, float], velocity_bound: float, margin: float
) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The original's robot execution (ORIGINAL 2.4): float32 control and the clipping box.

    Parameters
    ----------
    control : ndarray, shape (2,)
        The control to execute.
    position_bounds : (float, float)
        The robot's position box per axis (S6.1).
    velocity_bound : float
        The robot's velocity bound per axis (S6.1).
    margin : float
        The original's clipping margin (1e-5).

    Returns
    -------
    acceleration : ndarray, shape (2,)
        The control as the simulator applies it (rounded to float32, as a float64 array).
    robot_box : (low, high, speed)
        The clipping box for :meth:`envs2d.world.World.step`.
    """
    acceleration = np.asarray(control, dtype=np.float32).astype(np.float64)
    low, high = position_bounds
    return acceleration, (low + margin, high - margin, velocity_bound - margin)
