"""Per-step and per-trial safety metrics (S8), judged on the simulated sub-step trajectory."""

from __future__ import annotations

import numpy as np

from pipeline.method.safety import SafetyParams, impact_potential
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


#: ORIGINAL 8.1: samples of the interpolated 1-s transition (spacing 0.01 s, both ends included).
ORIGINAL_JUDGING_SAMPLES = 101


def hermite_path(
    start_position: np.ndarray,
    start_velocity: np.ndarray,
    end_position: np.ndarray,
    end_velocity: np.ndarray,
    duration: float,
    n_samples: int = ORIGINAL_JUDGING_SAMPLES,
) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite spline through ``(p, v)`` at both ends of a step, sampled (ORIGINAL 8.1).

    Parameters
    ----------
    start_position, start_velocity, end_position, end_velocity : ndarray, shape (2,)
        The agent's state at the start and at the end of the step.
    duration : float
        The step's duration in s.
    n_samples : int
        Evenly spaced samples over ``[0, duration]``, both ends included.

    Returns
    -------
    positions, velocities : ndarray, shape (n_samples, 2)
    """
    s = np.linspace(0.0, 1.0, n_samples)[:, None]
    p0, p1 = np.asarray(start_position, float), np.asarray(end_position, float)
    m0 = np.asarray(start_velocity, float) * duration
    m1 = np.asarray(end_velocity, float) * duration
    h00, h10, h01, h11 = (
        2 * s**3 - 3 * s**2 + 1,
        s**3 - 2 * s**2 + s,
        -2 * s**3 + 3 * s**2,
        s**3 - s**2,
    )
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    positions = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
    velocities = (d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1) / duration
    return positions, velocities


def judge_step_original(
    human_position: np.ndarray,
    human_velocity: np.ndarray,
    robot_position: np.ndarray,
    robot_velocity: np.ndarray,
    duration: float,
    collision_distance: float,
    impact: SafetyParams,
) -> Collision | None:
    """Judge a step the original's way (ORIGINAL 8.1, S11.6; ``fidelity.collision_judging``).

    Only the step's end states are used (index 0 and -1 of the ``(S + 1, 2)`` arrays): each
    agent's path is the cubic Hermite spline through them, sampled at 101 instants (both ends
    included). A collision is a sample closer than ``collision_distance``; the transition is
    unsafe if the impact potential exceeds ``Omega_max`` at *any* sample of the second, colliding
    or not.

    Returns
    -------
    Collision or None
        None without a colliding sample; ``max_impact_potential`` and ``max_relative_speed`` are
        over the colliding samples, ``safe`` follows the original's window rule.
    """
    p_h, v_h = hermite_path(
        human_position[0], human_velocity[0], human_position[-1], human_velocity[-1], duration
    )
    p_r, v_r = hermite_path(
        robot_position[0], robot_velocity[0], robot_position[-1], robot_velocity[-1], duration
    )
    distance = np.linalg.norm(p_r - p_h, axis=1)
    colliding = distance < collision_distance
    if not colliding.any():
        return None
    omega = np.asarray(
        impact_potential(v_r, v_h, impact.restitution, impact.robot_mass, impact.human_mass)
    )
    relative = np.linalg.norm(v_r - v_h, axis=1)
    times = np.linspace(0.0, duration, distance.shape[0])
    return Collision(
        n_substeps=int(colliding.sum()),
        first_time=float(times[colliding][0]),
        min_distance=float(distance[colliding].min()),
        max_impact_potential=float(omega[colliding].max()),
        max_relative_speed=float(relative[colliding].max()),
        safe=bool(omega.max() <= impact.omega_max),
    )
