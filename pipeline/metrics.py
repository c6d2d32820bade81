"""Per-step and per-trial safety metrics (S8), judged on the simulated sub-step trajectory."""

from __future__ import annotations

import numpy as np

from pipeline.safety import SafetyParams, impact_potential
from records import Collision


def judge_step(
    time: np.ndarray,
    human_position: np.ndarray,
    human_velocity: np.ndarray,
    robot_position: np.ndarray,
    robot_velocity: np.ndarray,
    collision_distance: float,
    impact: SafetyParams,
) -> Collision | None:
    """Judge one step's sub-step trajectory (S8).

    Parameters
    ----------
    time : numpy.ndarray
        ``(S + 1,)`` time within the step.
    human_position, human_velocity, robot_position, robot_velocity : numpy.ndarray
        ``(S + 1, 2)`` states; index 0 is the start of the step (the end of the previous one),
        so only indices 1..S are judged and no instant is counted twice.
    collision_distance : float
        S8 collision distance (0.05 m).
    impact : SafetyParams
        Masses, restitution and the judging threshold ``omega_max``.

    Returns
    -------
    records.Collision or None
        The collision transition (fields in :class:`records.Collision`); None if no sub-step
        collides.
    """
    distance = np.linalg.norm(robot_position[1:] - human_position[1:], axis=1)
    colliding = distance < collision_distance
    if not colliding.any():
        return None
    omega = np.asarray(
        impact_potential(
            robot_velocity[1:][colliding],
            human_velocity[1:][colliding],
            impact.restitution,
            impact.robot_mass,
            impact.human_mass,
        )
    )
    relative = np.linalg.norm(robot_velocity[1:][colliding] - human_velocity[1:][colliding], axis=1)
    max_omega = float(omega.max())
    return Collision(
        n_substeps=int(colliding.sum()),
        first_time=float(time[1:][colliding][0]),
        min_distance=float(distance[colliding].min()),
        max_impact_potential=max_omega,
        max_relative_speed=float(relative.max()),
        safe=bool(max_omega <= impact.omega_max),
    )
