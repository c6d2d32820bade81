"""What a trial records of each step and of itself (S7.2d, S8), as :mod:`records` types.

:class:`TrialRecorder` is the loop's recording, kept apart from the loop: it is handed each
step's start state, the controller's decision and the world's sub-step trajectory, judges the
step's collision (S8, the judging ``fidelity.collision_judging`` selects) and keeps the step
record and the trajectory arrays; at the end it gives the sub-step trajectory and the summary.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from typing import Any

import numpy as np

import records
from envs2d.world import StepTrajectory, WorldState
from pipeline.loop.controller import Decision
from pipeline.loop.initial import InitialModel
from pipeline.method.ellipsoids import Ellipsoid, contains
from pipeline.method.metrics import judge_step, judge_step_original
from pipeline.method.planner import rollout
from pipeline.settings.config import TrialSettings

#: Trajectory arrays written per trial, each ``(n_steps, S + 1, 2)``.
TRAJECTORY_KEYS = ("human_position", "human_velocity", "robot_position", "robot_velocity")

#: Judges one step: (its sub-step trajectory, the robot's velocity at its start) -> collision.
CollisionJudge = Callable[[StepTrajectory, np.ndarray], records.Collision | None]


def _array(x: Any) -> np.ndarray:
    return np.array(x, dtype=float)


def _ellipsoids(found: tuple[Ellipsoid, ...]) -> tuple[records.Ellipsoid, ...]:
    return tuple(records.Ellipsoid(centre=_array(e.centre), shape=_array(e.shape)) for e in found)


def collision_judge(settings: TrialSettings) -> CollisionJudge:
    """The judging of a step's collision (S8) that ``fidelity.collision_judging`` selects."""
    distance, judge = settings.safety.collision_distance, settings.judge

    def substeps(
        trajectory: StepTrajectory, start_velocity: np.ndarray
    ) -> records.Collision | None:
        return judge_step(
            trajectory.time,
            trajectory.human_position,
            trajectory.human_velocity,
            trajectory.robot_position,
            trajectory.robot_velocity,
            distance,
            judge,
        )

    def original(
        trajectory: StepTrajectory, start_velocity: np.ndarray
    ) -> records.Collision | None:
        # The original interpolates between the states at the start and at the end of the
        # step; the robot's start velocity is the one before the step's control.
        return judge_step_original(
            trajectory.human_position,
            trajectory.human_velocity,
            trajectory.robot_position,
            np.stack([start_velocity, trajectory.robot_velocity[-1]]),
            float(trajectory.time[-1]),
            distance,
            judge,
        )

    return original if settings.fidelity.is_original("collision_judging") else substeps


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


def gp_record(model: InitialModel) -> records.GPRecord:
    """The record of the trial's initial dataset and GP fit (S3)."""
    data, hyperparameters = model
    return records.GPRecord(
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


class TrialRecorder:
    """The step records and the sub-step trajectory of one trial (S7.2d)."""

    def __init__(self, settings: TrialSettings) -> None:
        self._dt = settings.planner.robot.dt
        self._judge = collision_judge(settings)
        self._n_sub = settings.world.substeps_per_step + 1
        self.steps: list[records.Step] = []
        self._arrays: dict[str, list[np.ndarray]] = {k: [] for k in TRAJECTORY_KEYS}
        self._time: np.ndarray | None = None

    def record(
        self, i: int, state: WorldState, decision: Decision, trajectory: StepTrajectory
    ) -> None:
        """Record step ``i``: it started in ``state``, executed ``decision``, and the world
        moved along ``trajectory``."""
        for k in TRAJECTORY_KEYS:
            self._arrays[k].append(getattr(trajectory, k))
        self._time = trajectory.time
        self.steps.append(self._step(i, state, decision, trajectory))

    def _step(
        self, i: int, state: WorldState, decision: Decision, trajectory: StepTrajectory
    ) -> records.Step:
        p_r, v_r = state.robot_position, state.robot_velocity
        result, stored = decision.result, decision.plan
        plan_positions, plan_velocities = rollout(p_r, v_r, list(stored), self._dt)
        p_h_next = trajectory.human_position[-1]
        displacement = p_h_next - state.human_position
        return records.Step(
            i=i,
            robot_position=_array(p_r),
            robot_velocity=_array(v_r),
            human_position=_array(state.human_position),
            human_velocity=_array(state.human_velocity),
            plan_status=decision.plan_status,
            solver_status=result.solver_status,
            plan_time=float(result.plan_time),
            iterations=int(result.iterations),
            violated=tuple(result.violated),
            max_violation=float(result.max_violation),
            control=_array(decision.control),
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
            contained_velocity=contains(result.velocity_ellipsoids[0], displacement / self._dt),
            collision=self._judge(trajectory, v_r),
            human_plan_displacement=_planned_displacement(trajectory),
            static_substeps=int(np.count_nonzero(trajectory.static_contact[1:])),
            protective_stop=decision.protective_stop,
            protective_distance=decision.protective_distance,
        )

    def trajectory(self) -> records.Trajectory:
        """The sub-step trajectory of every step recorded (empty if none)."""
        n_sub = self._n_sub
        stacked = {
            k: (np.stack(v) if v else np.zeros((0, n_sub, 2))) for k, v in self._arrays.items()
        }
        time_axis = self._time if self._time is not None else np.zeros(n_sub)
        return records.Trajectory(**stacked, time=time_axis)

    def summary(
        self, trajectory: records.Trajectory, n_itr: int, reached: bool, n_initial: int, wall: float
    ) -> records.Summary:
        """The trial's summary (S8) from the steps recorded and their ``trajectory``."""
        return records.summarise(
            self.steps, n_itr, reached, n_initial, records.min_distance(trajectory), wall
        )
