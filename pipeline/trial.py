"""One closed-loop trial (S7) and its record (docs/design.md, "The trial record").

:func:`run_trial` is pure computation: settings and a built planner in, a :class:`TrialOutcome`
(the record as plain data plus the sub-step trajectory arrays) out. Writing it to disk is
:func:`write_outcome`; running it safely (a failing trial still leaves a ``failed`` record) is
:func:`execute`.
"""

from __future__ import annotations

import dataclasses
import functools
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envs2d.dataset import initial_dataset
from envs2d.grid import Grid
from envs2d.mdp import Policy, solve_policy
from envs2d.world import World
from pipeline import record as rec
from pipeline.config import TrialSettings
from pipeline.ellipsoids import contains
from pipeline.gp import GPPosterior, fit_hyperparameters
from pipeline.metrics import CollisionEvent, judge_step
from pipeline.planner import Planner, PlannerSpec, RecedingHorizon, rollout
from pipeline.provenance import code_version, environment_info, utc_now
from pipeline.seeds import trial_generators, trial_seed

#: Trajectory arrays written per trial, each ``(n_steps, S + 1, 2)``.
TRAJECTORY_KEYS = ("human_position", "human_velocity", "robot_position", "robot_velocity")


@dataclass(frozen=True)
class TrialOutcome:
    """A finished trial: its record (plain JSON-able data) and sub-step trajectory arrays."""

    record: dict[str, Any]
    trajectory: dict[str, np.ndarray]


#: Built planners of this process, by the text of their spec (specs hold dicts: unhashable).
_PLANNERS: dict[str, Planner] = {}


def planner_for(spec: PlannerSpec) -> Planner:
    """The process-wide planner of ``spec``, built on first use (S6.1: build once, reuse)."""
    key = repr(spec)
    if key not in _PLANNERS:
        _PLANNERS[key] = Planner(spec)
    return _PLANNERS[key]


def built_planners() -> list[Planner]:
    """The planners this process has built so far (for the benchmark's build times)."""
    return [_PLANNERS[k] for k in sorted(_PLANNERS)]


@functools.lru_cache(maxsize=32)
def _policy(environment: Any, grid: Grid, mdp: Any) -> Policy:
    return solve_policy(grid, environment, mdp)


def _vector(x: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(x).ravel()]


def _matrix(x: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.asarray(x)]


def run_trial(settings: TrialSettings, planner: Planner | None = None) -> TrialOutcome:
    """Run one trial end to end (S7) and summarise it (S8).

    Parameters
    ----------
    settings : TrialSettings
        Validated settings (:func:`pipeline.config.build_settings`).
    planner : Planner, optional
        A built planner to use for every step. By default the process-wide planner of
        ``settings.planner`` whose GP buffer is the smallest that holds the current data
        (``gp.buffer_sizes``).

    Returns
    -------
    TrialOutcome
    """
    started_at, started = utc_now(), time.perf_counter()
    key = settings.key
    seed = trial_seed(settings.base_seed, key.env, key.human, key.trial)
    generators = trial_generators(seed)
    world_params = settings.world
    grid = Grid(world_params.grid)
    policy = _policy(settings.environment, grid, world_params.mdp)

    # S7.1: initial dataset with the robot parked (S2.5), GP fitted once (S3).
    data = initial_dataset(
        settings.environment,
        settings.behaviour,
        generators.dataset,
        settings.dataset,
        world_params,
        policy,
    )
    gp_settings = settings.gp
    hyperparameters = fit_hyperparameters(
        data.inputs,
        data.outputs,
        initial_signal_variance=gp_settings.initial_signal_variance,
        initial_lengthscale=gp_settings.initial_lengthscale,
        initial_noise_variance=gp_settings.initial_noise_variance,
        noise_jitter=gp_settings.noise_jitter,
    )
    posterior = GPPosterior(data.inputs, data.outputs, hyperparameters)

    robot = settings.planner.robot
    goal = np.asarray(robot.goal, dtype=float)
    world = World(settings.environment, settings.behaviour, generators.world, world_params, policy)
    world.reset(settings.environment.human_start, (0.0, 0.0), robot.start, (0.0, 0.0))
    receding = RecedingHorizon(robot.horizon)
    judge = settings.judge
    dt = robot.dt

    steps: list[dict[str, Any]] = []
    arrays: dict[str, list[np.ndarray]] = {k: [] for k in TRAJECTORY_KEYS}
    time_axis: np.ndarray | None = None
    reached = False
    n_itr = settings.loop.max_steps
    for i in range(settings.loop.max_steps + 1):
        state = world.state
        p_r, v_r = state.robot_position, state.robot_velocity
        p_h, v_h = state.human_position, state.human_velocity
        if np.linalg.norm(p_r - goal) < robot.goal_tolerance:  # S7.2a
            reached, n_itr = True, i
            break
        if i == settings.loop.max_steps:
            break  # S7.3: #Itr = max_steps, flagged by reached_goal = False

        # S7.2b: plan with the TRUE current human position and the current posterior.
        step_planner = (
            planner
            if planner is not None
            else planner_for(
                dataclasses.replace(
                    settings.planner, gp_max_points=gp_settings.buffer_size(posterior.n_points)
                )
            )
        )
        result = step_planner.solve(p_r, v_r, p_h, step_planner.gp.pack(posterior))
        control, plan_status = receding.step(result)
        stored = receding.plan
        plan_positions, plan_velocities = rollout(p_r, v_r, list(stored), dt)

        # S7.2c: the robot moves exactly as the planner's model predicts (S2.4, S6.2).
        trajectory = world.step(v_r + control)
        for k in TRAJECTORY_KEYS:
            arrays[k].append(getattr(trajectory, k))
        time_axis = trajectory.time

        # S7.2d: judge the transition (S8) and check the one-step prediction.
        event: CollisionEvent | None = judge_step(
            trajectory.time,
            trajectory.human_position,
            trajectory.human_velocity,
            trajectory.robot_position,
            trajectory.robot_velocity,
            settings.safety.collision_distance,
            judge,
        )
        p_h_next = trajectory.human_position[-1]
        displacement = p_h_next - p_h
        steps.append(
            {
                "i": i,
                "robot_position": _vector(p_r),
                "robot_velocity": _vector(v_r),
                "human_position": _vector(p_h),
                "human_velocity": _vector(v_h),
                "plan_status": plan_status,
                "solver_status": result.solver_status,
                "plan_time": result.plan_time,
                "iterations": result.iterations,
                "violated": list(result.violated),
                "max_violation": result.max_violation,
                "control": _vector(control),
                "plan": {
                    "robot_position": [_vector(p) for p in plan_positions],
                    "robot_velocity": [_vector(v) for v in plan_velocities],
                    "control": _matrix(stored),
                },
                "solver_plan": {
                    "robot_position": _matrix(result.robot_position),
                    "control": _matrix(result.control),
                },
                "ellipsoids": {
                    "position": [e.to_dict() for e in result.position_ellipsoids],
                    "velocity": [e.to_dict() for e in result.velocity_ellipsoids],
                },
                "contained_position": contains(result.position_ellipsoids[0], p_h_next),
                "contained_velocity": contains(result.velocity_ellipsoids[0], displacement / dt),
                "collision": None if event is None else event.as_dict(),
            }
        )
        # S7.2e: new pair (input [pH_t, pR_t], output the 1-s displacement), posterior only.
        posterior = posterior.with_data(np.concatenate([p_h, p_r]), displacement)

    n_sub = world_params.substeps_per_step + 1
    trajectory_arrays = {
        k: (np.stack(v) if v else np.zeros((0, n_sub, 2))) for k, v in arrays.items()
    }
    trajectory_arrays["time"] = time_axis if time_axis is not None else np.zeros(n_sub)
    summary = summarise(
        steps, n_itr, reached, data.inputs.shape[0], minimum_distance(trajectory_arrays)
    )
    finished_at = utc_now()
    wall = time.perf_counter() - started
    summary["wall_time_s"] = wall
    record = {
        "schema_version": rec.SCHEMA_VERSION,
        "status": rec.STATUS_OK,
        "error": None,
        "key": key.as_dict(),
        "seed": seed,
        "config": settings.config,
        "config_hash": rec.config_hash(settings.config),
        "provenance": provenance(started_at, finished_at, wall),
        "gp": {
            "n_initial": int(data.inputs.shape[0]),
            "hyperparameters": hyperparameters.to_dict(),
        },
        "omega_max_judged": settings.planner_config.omega_max_judged,
        "steps": steps,
        "summary": summary,
    }
    return TrialOutcome(record=record, trajectory=trajectory_arrays)


def minimum_distance(trajectory: dict[str, np.ndarray]) -> float:
    """Smallest robot-human distance over every judged sub-step (indices 1..S) of a trial."""
    p_r, p_h = trajectory["robot_position"], trajectory["human_position"]
    if p_r.shape[0] == 0:
        return float("nan")
    return float(np.linalg.norm(p_r[:, 1:] - p_h[:, 1:], axis=-1).min())


def summarise(
    steps: list[dict[str, Any]], n_itr: int, reached: bool, n_initial: int, min_distance: float
) -> dict[str, Any]:
    """Per-trial metrics of S8 from the per-step entries."""
    collisions = [s["collision"] for s in steps if s["collision"] is not None]
    n_safe = sum(1 for c in collisions if c["safe"])
    plan_times = [s["plan_time"] for s in steps]
    return {
        "n_itr": int(n_itr),
        "reached_goal": bool(reached),
        "n_collisions": len(collisions),
        "n_safe_collisions": n_safe,
        "n_unsafe_collisions": len(collisions) - n_safe,
        "plan_time_mean": float(np.mean(plan_times)) if plan_times else float("nan"),
        "feasible_share": (
            float(np.mean([s["plan_status"] == "feasible" for s in steps]))
            if steps
            else float("nan")
        ),
        "min_distance": min_distance,
        "containment_position_rate": _share([s["contained_position"] for s in steps]),
        "containment_velocity_rate": _share([s["contained_velocity"] for s in steps]),
        "n_initial": int(n_initial),
    }


def _share(flags: list[bool]) -> float:
    """Share of true flags; NaN for a trial without steps."""
    return float(np.mean(flags)) if flags else float("nan")


def provenance(started_at: str, finished_at: str | None, wall: float | None) -> dict[str, Any]:
    """Code version, environment and timing of a trial."""
    return {
        **code_version(),
        **environment_info(),
        "started_at": started_at,
        "finished_at": finished_at,
        "wall_time_s": wall,
    }


def failed_record(
    settings: TrialSettings, error: BaseException, started_at: str, wall: float
) -> dict[str, Any]:
    """The record of a trial that raised: key, seed, config and the traceback, no summary."""
    key = settings.key
    return {
        "schema_version": rec.SCHEMA_VERSION,
        "status": rec.STATUS_FAILED,
        "error": {
            "type": type(error).__name__,
            "message": str(error),
            "traceback": "".join(traceback.format_exception(error)),
        },
        "key": key.as_dict(),
        "seed": trial_seed(settings.base_seed, key.env, key.human, key.trial),
        "config": settings.config,
        "config_hash": rec.config_hash(settings.config),
        "provenance": provenance(started_at, utc_now(), wall),
        "omega_max_judged": settings.planner_config.omega_max_judged,
    }


def write_outcome(settings: TrialSettings, outcome: TrialOutcome) -> Path:
    """Write a finished trial: trajectory first, record last (both atomic)."""
    key = settings.key
    directory = rec.trial_dir(settings.results_dir, key.env, key.human, key.planner, key.trial)
    if settings.loop.store_trajectory:
        rec.write_trajectory(directory, outcome.trajectory)
    else:  # never leave an earlier run's trajectory beside this record
        (directory / rec.TRAJECTORY_FILE).unlink(missing_ok=True)
    return rec.write_record(directory, outcome.record)


def execute(settings: TrialSettings) -> dict[str, Any]:
    """Run and write one trial; a trial that raises is written as ``failed``, never lost.

    Returns
    -------
    dict
        The record that was written.
    """
    started_at, started = utc_now(), time.perf_counter()
    try:
        outcome = run_trial(settings)
    except Exception as error:  # a failing trial is recorded, the sweep goes on (S9)
        record = failed_record(settings, error, started_at, time.perf_counter() - started)
        key = settings.key
        directory = rec.trial_dir(settings.results_dir, key.env, key.human, key.planner, key.trial)
        (directory / rec.TRAJECTORY_FILE).unlink(missing_ok=True)
        rec.write_record(directory, record)
        return record
    write_outcome(settings, outcome)
    return outcome.record
