"""How the robot executes its control (S7.2c, ORIGINAL 2.4): the corrected and the original way.

``fidelity.robot_execution`` picks one implementation once per trial (:func:`robot_execution`);
the loop then calls its :meth:`RobotExecution.step` every step and never asks again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from envs2d.world import StepTrajectory, World
from pipeline.method.planner import RobotParams
from pipeline.settings.fidelity import FidelityParams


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


class RobotExecution(Protocol):
    """One way of executing the robot's control for one environment step."""

    def step(self, world: World, velocity: np.ndarray, control: np.ndarray) -> StepTrajectory:
        """Advance ``world`` by one step, the robot starting at ``velocity`` under ``control``."""
        ...


@dataclass(frozen=True)
class PlannedExecution:
    """``robot_execution: planned`` (S2.4, S6.2): the robot moves at ``vR + u`` for the whole
    step, exactly as the planner's model predicts."""

    def step(self, world: World, velocity: np.ndarray, control: np.ndarray) -> StepTrajectory:
        """:meth:`RobotExecution.step`."""
        return world.step(velocity + control)


@dataclass(frozen=True)
class OriginalExecution:
    """``robot_execution: original`` (ORIGINAL 2.4): the control cast to float32 and applied as
    a constant acceleration, then the robot clipped into its box shrunk by ``margin``
    (:func:`original_robot_step`)."""

    position_bounds: tuple[float, float]
    velocity_bound: float
    margin: float

    def step(self, world: World, velocity: np.ndarray, control: np.ndarray) -> StepTrajectory:
        """:meth:`RobotExecution.step`."""
        acceleration, robot_box = original_robot_step(
            control, self.position_bounds, self.velocity_bound, self.margin
        )
        return world.step(velocity, robot_acceleration=acceleration, robot_box=robot_box)


def robot_execution(
    fidelity: FidelityParams, robot: RobotParams, clip_margin: float
) -> RobotExecution:
    """The robot execution that ``fidelity.robot_execution`` selects.

    Parameters
    ----------
    fidelity : FidelityParams
        The trial's fidelity switches.
    robot : RobotParams
        The robot's box and velocity bound (S6.1), used by the original's clipping.
    clip_margin : float
        The original's clipping margin (``world.clip_margin``).

    Returns
    -------
    RobotExecution
    """
    if fidelity.is_original("robot_execution"):
        return OriginalExecution(robot.position_bounds, robot.velocity_bound, clip_margin)
    return PlannedExecution()
