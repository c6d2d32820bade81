"""The industrial standard's two model-free baselines, ISO/TS 15066 (S13.5).

* **Speed and separation monitoring (SSM)**: a protective stop whenever the measured separation
  falls below the protective separation distance
  ``S_p = S_h + S_r + S_s + C + Z_d + Z_r``, ``S_h = v_h (T_r + T_s)``, ``S_r = v_r T_r``.
* **Power and force limiting (PFL)**: the robot's speed is capped at ``rho - v_h``, so that an
  impact with a human at speed ``<= v_h`` has ``Omega <= Omega_max`` (S5).

Everything here is numbers in the benchmark's units (m, s, m/s); the planner's speed cap as an
NLP row is :mod:`pipeline.method.planner`'s, the monitor is :mod:`pipeline.loop.controller`'s.
The robot's dynamics are those of S6.2: a control ``u`` changes the velocity at the start of a
step by ``u``, ``|u_j| <= u_max`` per axis, and the velocity stays constant for the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.method.safety import safe_relative_speed

#: Dimension of velocities and controls (2-D benchmark).
DIM = 2


@dataclass(frozen=True)
class SeparationParams:
    """The quantities of ISO/TS 15066's protective separation distance, in the benchmark's units.

    Attributes
    ----------
    human_speed : float
        ``v_h``, the bound on the human's speed (m/s).
    reaction_time : float
        ``T_r``, from a separation below ``S_p`` to the first braking control (s).
    intrusion_distance : float
        ``C``, the separation (centre to centre) at which a contact counts (m).
    human_position_uncertainty : float
        ``Z_d``, the uncertainty of the measured human position (m).
    robot_position_uncertainty : float
        ``Z_r``, the uncertainty of the robot's own position (m).
    """

    human_speed: float
    reaction_time: float
    intrusion_distance: float
    human_position_uncertainty: float = 0.0
    robot_position_uncertainty: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "human_speed",
            "reaction_time",
            "intrusion_distance",
            "human_position_uncertainty",
            "robot_position_uncertainty",
        ):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class SpeedLimitParams:
    """PFL's one quantity besides ``Omega_max`` (S5): the human's bounding speed.

    Attributes
    ----------
    human_speed : float
        ``v_h``, the bound on the human's speed (m/s).
    """

    human_speed: float

    def __post_init__(self) -> None:
        if not self.human_speed >= 0.0:
            raise ValueError(f"human_speed must be >= 0, got {self.human_speed}")


def protective_stop_control(velocity: np.ndarray, control_bound: float) -> np.ndarray:
    """The control that brings the robot to rest as fast as its bound allows (S6.2 dynamics).

    Each axis is braked by ``min(|v_j|, u_max)``: ``u = -clip(v, -u_max, u_max)``. (``u = 0``
    is no stop in these dynamics, where ``u`` is a velocity change: it keeps the velocity.)
    """
    return -np.clip(np.asarray(velocity, dtype=float), -control_bound, control_bound)


def braking_velocities(velocity: np.ndarray, control_bound: float) -> np.ndarray:
    """The velocities after each protective-stop control from ``velocity``, ``(n, 2)``.

    ``n = ceil(max_j |v_j| / u_max)`` controls; the last row is exactly zero (at rest: an axis
    with ``|v_j| <= u_max`` is braked by ``-v_j``). ``n = 0`` at rest.
    """
    v = np.asarray(velocity, dtype=float)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"velocity must be finite, got {v}")
    rows = []
    while np.any(v != 0.0):
        v = v + protective_stop_control(v, control_bound)
        rows.append(v)
    return np.array(rows).reshape(-1, DIM)


def protective_stop_plan(velocity: np.ndarray, control_bound: float, horizon: int) -> np.ndarray:
    """The protective stop as a plan of ``horizon`` controls, ``(T, 2)``: braking from
    ``velocity`` (:func:`protective_stop_control`), then ``u = 0`` at rest."""
    plan = np.zeros((horizon, DIM))
    v = np.asarray(velocity, dtype=float)
    for t in range(horizon):
        plan[t] = protective_stop_control(v, control_bound)
        v = v + plan[t]
    return plan


def stopping_time(velocity: np.ndarray, control_bound: float, dt: float) -> float:
    """``T_s``: how long the robot still moves after its first braking control (s).

    A braking control takes effect at the start of its step, so a robot that needs ``n``
    controls moves for ``n - 1`` more steps: ``T_s = (n - 1) dt`` (0 at rest).
    """
    n = braking_velocities(velocity, control_bound).shape[0]
    return max(n - 1, 0) * dt


def stopping_distance(velocity: np.ndarray, control_bound: float, dt: float) -> float:
    """``S_s``: the path length of the robot from its first braking control to rest (m)."""
    after = braking_velocities(velocity, control_bound)
    return float(np.sum(np.linalg.norm(after, axis=-1)) * dt)


def protective_separation_distance(
    robot_velocity: np.ndarray, params: SeparationParams, control_bound: float, dt: float
) -> float:
    """``S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r`` (ISO/TS 15066, S13.5).

    Parameters
    ----------
    robot_velocity : numpy.ndarray
        The velocity the robot moves at during the reaction time, ``(2,)``: the one it will
        have this step unless stopped (``v_r = ||robot_velocity||``); ``T_s`` and ``S_s`` are
        those of braking from it.
    params : SeparationParams
        ``v_h``, ``T_r``, ``C``, ``Z_d``, ``Z_r``.
    control_bound : float
        ``u_max`` per axis (S6.1).
    dt : float
        Step duration (S6.2).
    """
    v_r = float(np.linalg.norm(robot_velocity))
    t_s = stopping_time(robot_velocity, control_bound, dt)
    s_h = params.human_speed * (params.reaction_time + t_s)
    s_r = v_r * params.reaction_time
    s_s = stopping_distance(robot_velocity, control_bound, dt)
    z = params.human_position_uncertainty + params.robot_position_uncertainty
    return s_h + s_r + s_s + params.intrusion_distance + z


def pfl_speed_cap(
    omega_max: float,
    human_speed: float,
    restitution: float,
    robot_mass: float,
    human_mass: float,
) -> float:
    """PFL's cap on the robot's speed, ``rho - v_h`` (S5, S13.5); may be ``<= 0``.

    ``||vR|| <= rho - v_h`` and ``||vH|| <= v_h`` give ``||vR - vH|| <= rho``, hence
    ``Omega(vR, vH) <= Omega_max``.
    """
    return safe_relative_speed(omega_max, restitution, robot_mass, human_mass) - human_speed
