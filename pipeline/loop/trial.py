"""One closed-loop trial (S7) and what it computed (docs/design.md, "The trial record").

:func:`run_trial` is the loop, in named pieces: :func:`set_up` (the seed, the initial model, the
world reset, the controller and the robot's execution), then per step plan -> act -> observe ->
record (:class:`~pipeline.loop.controller.SafeController`,
:mod:`~pipeline.loop.execution`, :class:`~pipeline.loop.recording.TrialRecorder`), then the
summary (:meth:`ClosedLoop.outcome`). It is pure computation: settings in, a
:class:`TrialOutcome` (the steps, the summary and the sub-step trajectory, typed by
:mod:`records.schema`) out. :mod:`pipeline.campaign.record` assembles the record and writes it,
and runs a trial safely (a failing trial still leaves a ``failed`` record:
:func:`pipeline.campaign.record.execute`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import records
from envs2d.world import World, WorldState
from pipeline.loop.context import TrialContext
from pipeline.loop.controller import SafeController, initial_posterior
from pipeline.loop.execution import RobotExecution, robot_execution
from pipeline.loop.initial import InitialModel
from pipeline.loop.recording import TrialRecorder, gp_record
from pipeline.loop.seeds import trial_generators, trial_seed
from pipeline.method.planner import Planner
from pipeline.settings.config import TrialSettings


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


@dataclass(frozen=True)
class ClosedLoop:
    """One trial, set up (S7.1): the world at its start, the controller, the execution."""

    settings: TrialSettings
    seed: int
    model: InitialModel
    world: World
    controller: SafeController
    execution: RobotExecution

    def at_goal(self, state: WorldState) -> bool:
        """Whether the robot is within the goal tolerance (S7.2a)."""
        robot = self.settings.planner.robot
        goal = np.asarray(robot.goal, dtype=float)
        return bool(np.linalg.norm(state.robot_position - goal) < robot.goal_tolerance)

    def outcome(
        self, recorder: TrialRecorder, n_itr: int, reached: bool, started_at: str, started: float
    ) -> TrialOutcome:
        """The trial's outcome: its steps, sub-step trajectory and summary (S8)."""
        trajectory = recorder.trajectory()
        n_initial = self.model.data.inputs.shape[0]
        wall = time.perf_counter() - started
        return TrialOutcome(
            seed=self.seed,
            gp=gp_record(self.model),
            steps=tuple(recorder.steps),
            summary=recorder.summary(trajectory, n_itr, reached, n_initial, wall),
            trajectory=trajectory,
            started_at=started_at,
            finished_at=records.utc_now(),
            nlp=self.controller.nlp_evaluation(),
        )


def set_up(
    settings: TrialSettings, context: TrialContext, planner: Planner | None = None
) -> ClosedLoop:
    """Set a trial up (S7.1): its seed (S1.5); the initial dataset, collected with the robot
    parked (S2.5), and the GP fitted on it once (S3), both shared through ``context`` by the
    planners of this (env, behaviour, trial); the world reset to the start; the controller on
    the initial posterior; the robot's execution ``fidelity.robot_execution`` selects."""
    key = settings.key
    seed = trial_seed(settings.base_seed, key.env, key.human, key.trial)
    robot, world_params = settings.planner.robot, settings.world
    model = context.initial_model(settings)
    world = World(
        settings.environment,
        settings.behaviour,
        trial_generators(seed).world,
        world_params,
        context.policy(settings),
    )
    world.reset(settings.environment.human_start, (0.0, 0.0), robot.start, (0.0, 0.0))
    controller = SafeController(settings, initial_posterior(settings, model), context, planner)
    execution = robot_execution(settings.fidelity, robot, world_params.clip_margin)
    return ClosedLoop(settings, seed, model, world, controller, execution)


def run_trial(
    settings: TrialSettings, planner: Planner | None = None, context: TrialContext | None = None
) -> TrialOutcome:
    """Run one trial end to end (S7) and summarise it (S8).

    Parameters
    ----------
    settings : TrialSettings
        Validated settings (:func:`pipeline.settings.config.build_settings`).
    planner : Planner, optional
        A built planner for every step (default: the context's, by GP buffer size).
    context : TrialContext, optional
        The built planners and initial models to use and add to (default: a fresh one).
    """
    started_at, started = records.utc_now(), time.perf_counter()
    loop = set_up(settings, TrialContext() if context is None else context, planner)
    recorder = TrialRecorder(settings)
    reached, n_itr = False, settings.loop.max_steps
    for i in range(settings.loop.max_steps + 1):
        state = loop.world.state
        if loop.at_goal(state):  # S7.2a
            reached, n_itr = True, i
            break
        if i == settings.loop.max_steps:
            break  # S7.3: #Itr = max_steps, flagged by reached_goal = False
        decision = loop.controller.select_action(state)  # S7.2b: plan with the true pH
        trajectory = loop.execution.step(loop.world, state.robot_velocity, decision.control)
        loop.controller.observe(state, trajectory)  # S7.2e: the new pair, posterior only
        recorder.record(i, state, decision, trajectory)  # S7.2d: judge (S8) and record
    return loop.outcome(recorder, n_itr, reached, started_at, started)
