"""One closed-loop trial (S7) and its record (docs/design.md, "The trial record").

:func:`run_trial` is pure computation: settings and a built planner in, a :class:`TrialOutcome`
(the steps, the summary and the sub-step trajectory, typed by :mod:`records.schema`) out.
:mod:`pipeline.campaign.record` assembles the record and writes it, and runs a trial safely (a
failing trial still leaves a ``failed`` record: :func:`pipeline.campaign.record.execute`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import records
from envs2d.world import StepTrajectory, World
from pipeline.loop.context import TrialContext
from pipeline.loop.execution import original_robot_step
from pipeline.loop.seeds import trial_generators, trial_seed
from pipeline.method.ellipsoids import Ellipsoid, contains
from pipeline.method.gp import GPY_INFERENCE_JITTER, GPPosterior, PosteriorJitter
from pipeline.method.metrics import judge_step, judge_step_original
from pipeline.method.planner import Planner, RecedingHorizon, rollout
from pipeline.settings.config import TrialSettings

#: Trajectory arrays written per trial, each ``(n_steps, S + 1, 2)``.
TRAJECTORY_KEYS = ("human_position", "human_velocity", "robot_position", "robot_velocity")


@dataclass(frozen=True)
class TrialOutcome:
    """What one trial computed (S7, S8); :func:`pipeline.campaign.record.ok_record` makes it a
    record."""

    seed: int
    """The trial's seed (S1.5)."""
    gp: records.GPRecord
    steps: tuple[records.Step, ...]
    summary: records.Summary
    trajectory: records.Trajectory
    started_at: str
    finished_at: str
    nlp: records.NlpEvaluation | None = None
    """How the NLP was evaluated, step by step (speed only)."""


def _array(x: Any) -> np.ndarray:
    return np.array(x, dtype=float)


def _ellipsoids(found: tuple[Ellipsoid, ...]) -> tuple[records.Ellipsoid, ...]:
    return tuple(records.Ellipsoid(centre=_array(e.centre), shape=_array(e.shape)) for e in found)


def _planned_displacement(trajectory: StepTrajectory) -> np.ndarray:
    """The human's planned displacement over the step (S2.3): its QP's position after the
    applied controls, minus the position at the start of the step."""
    plan = trajectory.human_plan
    return _array(plan.positions[plan.n_applied - 1] - trajectory.human_position[0])


def dataset_digest(inputs: np.ndarray, outputs: np.ndarray) -> str:
    """SHA-256 of an initial dataset's float64 bytes (inputs, then outputs): pairs trials."""
    digest = hashlib.sha256()
    for array in (inputs, outputs):
        digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return digest.hexdigest()


def run_trial(
    settings: TrialSettings, planner: Planner | None = None, context: TrialContext | None = None
) -> TrialOutcome:
    """Run one trial end to end (S7) and summarise it (S8).

    Parameters
    ----------
    settings : TrialSettings
        Validated settings (:func:`pipeline.settings.config.build_settings`).
    planner : Planner, optional
        A built planner to use for every step. By default the context's planner of
        ``settings.planner`` whose GP buffer is the smallest that holds the current data
        (``gp.buffer_sizes``).
    context : TrialContext, optional
        The built planners and initial models to use and add to (default: a fresh one).

    Returns
    -------
    TrialOutcome
    """
    started_at, started = records.utc_now(), time.perf_counter()
    key = settings.key
    seed = trial_seed(settings.base_seed, key.env, key.human, key.trial)
    generators = trial_generators(seed)
    world_params = settings.world
    context = TrialContext() if context is None else context
    policy = context.policy(settings)

    # S7.1: initial dataset with the robot parked (S2.5), GP fitted once (S3); shared by the
    # planners of this (env, behaviour, trial) when they run with the same context.
    data, hyperparameters = context.initial_model(settings)
    gp_settings = settings.gp
    fidelity = settings.fidelity
    jitter = (
        PosteriorJitter(GPY_INFERENCE_JITTER, GPY_INFERENCE_JITTER, gp_settings.noise_jitter)
        if fidelity.is_original("gp_jitter")
        else PosteriorJitter()
    )
    posterior = GPPosterior(data.inputs, data.outputs, hyperparameters, jitter=jitter)

    robot = settings.planner.robot
    goal = np.asarray(robot.goal, dtype=float)
    world = World(settings.environment, settings.behaviour, generators.world, world_params, policy)
    world.reset(settings.environment.human_start, (0.0, 0.0), robot.start, (0.0, 0.0))
    receding = RecedingHorizon(
        robot.horizon, execute_infeasible=fidelity.is_original("infeasible_fallback")
    )
    judge = settings.judge
    dt = robot.dt
    warm_guess: np.ndarray | None = None  # None: the human-free QP (S6.1)

    steps: list[records.Step] = []
    solves = {True: 0, False: 0}  # compiled -> solves (PlanTime depends on it, S6.1)
    reasons: list[str] = []
    last_planner: Planner | None = None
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
            else context.planner_for(
                dataclasses.replace(
                    settings.planner, gp_max_points=gp_settings.buffer_size(posterior.n_points)
                ),
                settings.codegen,
            )
        )
        result = step_planner.solve(
            p_r, v_r, p_h, step_planner.gp.pack(posterior), initial_guess=warm_guess
        )
        solves[result.compiled] += 1
        last_planner = step_planner
        if not result.compiled:
            reasons.append(step_planner.interpreted_reason())
        control, plan_status = receding.step(result)
        if settings.planner.solver.warm_start:  # S6.1 option
            warm_guess = receding.shifted().ravel()
        stored = receding.plan
        plan_positions, plan_velocities = rollout(p_r, v_r, list(stored), dt)

        # S7.2c: the robot moves exactly as the planner's model predicts (S2.4, S6.2), or, under
        # fidelity.robot_execution=original, as the original's simulator moves it (ORIGINAL 2.4).
        if fidelity.is_original("robot_execution"):
            acceleration, robot_box = original_robot_step(
                control, robot.position_bounds, robot.velocity_bound, world_params.clip_margin
            )
            trajectory = world.step(v_r, robot_acceleration=acceleration, robot_box=robot_box)
        else:
            trajectory = world.step(v_r + control)
        for k in TRAJECTORY_KEYS:
            arrays[k].append(getattr(trajectory, k))
        time_axis = trajectory.time

        # S7.2d: judge the transition (S8) and check the one-step prediction.
        event: records.Collision | None
        if fidelity.is_original("collision_judging"):
            # The original interpolates between the states at the start and at the end of the
            # step; the robot's start velocity is the one before the step's control.
            event = judge_step_original(
                trajectory.human_position,
                trajectory.human_velocity,
                trajectory.robot_position,
                np.stack([v_r, trajectory.robot_velocity[-1]]),
                float(trajectory.time[-1]),
                settings.safety.collision_distance,
                judge,
            )
        else:
            event = judge_step(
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
            records.Step(
                i=i,
                robot_position=_array(p_r),
                robot_velocity=_array(v_r),
                human_position=_array(p_h),
                human_velocity=_array(v_h),
                plan_status=plan_status,
                solver_status=result.solver_status,
                plan_time=float(result.plan_time),
                iterations=int(result.iterations),
                violated=tuple(result.violated),
                max_violation=float(result.max_violation),
                control=_array(control),
                plan=records.Plan(
                    robot_position=_array(plan_positions),
                    robot_velocity=_array(plan_velocities),
                    control=_array(stored),
                ),
                solver_plan=records.SolverPlan(
                    robot_position=_array(result.robot_position), control=_array(result.control)
                ),
                ellipsoids=records.Ellipsoids(
                    position=_ellipsoids(result.position_ellipsoids),
                    velocity=_ellipsoids(result.velocity_ellipsoids),
                ),
                contained_position=contains(result.position_ellipsoids[0], p_h_next),
                contained_velocity=contains(result.velocity_ellipsoids[0], displacement / dt),
                collision=event,
                human_plan_displacement=_planned_displacement(trajectory),
                static_substeps=int(np.count_nonzero(trajectory.static_contact[1:])),
            )
        )
        # S7.2e: new pair (input [pH_t, pR_t], output the 1-s displacement), posterior only.
        posterior = posterior.with_data(np.concatenate([p_h, p_r]), displacement)

    n_sub = world_params.substeps_per_step + 1
    stacked = {k: (np.stack(v) if v else np.zeros((0, n_sub, 2))) for k, v in arrays.items()}
    sub_steps = records.Trajectory(
        **stacked, time=time_axis if time_axis is not None else np.zeros(n_sub)
    )
    summary = records.summarise(
        steps,
        n_itr,
        reached,
        data.inputs.shape[0],
        records.min_distance(sub_steps),
        time.perf_counter() - started,
    )
    gp_record = records.GPRecord(
        n_initial=int(data.inputs.shape[0]),
        hyperparameters=records.GPHyperparameters(
            signal_variance=_array(hyperparameters.signal_variance),
            lengthscales=_array(hyperparameters.lengthscales),
            noise_variance=_array(hyperparameters.noise_variance),
        ),
        dataset_sha256=dataset_digest(data.inputs, data.outputs),
        initial_inputs=_array(data.inputs),
        initial_outputs=_array(data.outputs),
    )
    # The reason of the last interpreted solve: the state the trial ended in (a background
    # build still running, or finished during the trial).
    reason = reasons[-1] if reasons else ""
    if reasons and last_planner is not None and not last_planner.compiled:
        reason = last_planner.interpreted_reason()
    return TrialOutcome(
        seed=seed,
        gp=gp_record,
        steps=tuple(steps),
        summary=summary,
        trajectory=sub_steps,
        started_at=started_at,
        finished_at=records.utc_now(),
        nlp=records.NlpEvaluation(
            compiled_steps=solves[True], interpreted_steps=solves[False], reason=reason
        ),
    )
