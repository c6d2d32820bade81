"""The robot's side of the closed loop (S7.2b, S7.2e): plan with the current posterior, then
learn from what the world did.

:class:`SafeController` is used as a controller is in a gym-style loop::

    decision = controller.select_action(state)   # plan (S7.2b)
    trajectory = execution.step(world, state.robot_velocity, decision.control)   # act (S7.2c)
    controller.observe(state, trajectory)   # learn the new pair (S7.2e)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

import records
from envs2d.world import StepTrajectory, WorldState
from pipeline.loop.context import TrialContext
from pipeline.loop.initial import InitialModel
from pipeline.method.gp import GPY_INFERENCE_JITTER, GPPosterior, PosteriorJitter
from pipeline.method.planner import Planner, PlanResult, PlanStatus, RecedingHorizon
from pipeline.method.standard import protective_separation_distance, protective_stop_plan
from pipeline.settings.config import TrialSettings


@dataclass(frozen=True)
class Decision:
    """What the controller decided in one step (S7.2b, S6.2)."""

    control: np.ndarray
    """The control to execute, ``(2,)``."""
    plan_status: PlanStatus
    """``feasible``, ``shifted`` or ``stop`` (:meth:`RecedingHorizon.step`)."""
    result: PlanResult
    """The step's solve."""
    plan: np.ndarray
    """The stored plan's controls after the step, ``(T, 2)``."""
    protective_stop: bool | None = None
    """SSM (S13.5): the monitor stopped the robot this step; None for the other planners."""
    protective_distance: float | None = None
    """SSM (S13.5): this step's protective separation distance ``S_p`` in m; None otherwise."""


def initial_posterior(settings: TrialSettings, model: InitialModel) -> GPPosterior:
    """The GP posterior on the initial dataset (S3), with the jitter ``fidelity.gp_jitter``
    selects."""
    jitter = (
        PosteriorJitter(GPY_INFERENCE_JITTER, GPY_INFERENCE_JITTER, settings.gp.noise_jitter)
        if settings.fidelity.is_original("gp_jitter")
        else PosteriorJitter()
    )
    data = model.data
    return GPPosterior(data.inputs, data.outputs, model.hyperparameters, jitter=jitter)


class SafeController:
    """Plans every step with the true human position and the current posterior (S7.2b), keeps
    the receding-horizon plan (S6.2) and adds each step's pair to the posterior (S7.2e).

    Parameters
    ----------
    settings : TrialSettings
        The trial.
    posterior : GPPosterior
        The posterior to start from (:func:`initial_posterior`).
    context : TrialContext
        Where the planners come from (built once per spec).
    planner : Planner, optional
        A built planner for every step. By default the context's planner of
        ``settings.planner`` whose GP buffer is the smallest that holds the current data
        (``gp.buffer_sizes``).
    """

    def __init__(
        self,
        settings: TrialSettings,
        posterior: GPPosterior,
        context: TrialContext,
        planner: Planner | None = None,
    ) -> None:
        self.settings = settings
        self.posterior = posterior
        self._context = context
        self._planner = planner
        self._receding = RecedingHorizon(
            settings.planner.robot.horizon,
            execute_infeasible=settings.fidelity.is_original("infeasible_fallback"),
        )
        self._warm_guess: np.ndarray | None = None  # None: the human-free QP (S6.1)
        self._solves = {True: 0, False: 0}  # compiled -> solves (PlanTime depends on it, S6.1)
        self._interpreted_reason = ""  # why the last interpreted solve was interpreted
        self._last_planner: Planner | None = None

    def planner(self) -> Planner:
        """The planner of the next solve."""
        if self._planner is not None:
            return self._planner
        settings = self.settings
        size = settings.gp.buffer_size(self.posterior.n_points)
        spec = dataclasses.replace(settings.planner, gp_max_points=size)
        return self._context.planner_for(spec, settings.codegen)

    def select_action(self, state: WorldState) -> Decision:
        """Plan from ``state`` (S7.2b) and return the control the receding horizon executes."""
        planner = self.planner()
        result = planner.solve(
            state.robot_position,
            state.robot_velocity,
            state.human_position,
            planner.gp.pack(self.posterior),
            initial_guess=self._warm_guess,
        )
        self._solves[result.compiled] += 1
        self._last_planner = planner
        if not result.compiled:
            self._interpreted_reason = planner.interpreted_reason()
        control, plan_status = self._receding.step(result)
        stop, distance = self._monitor(state, control)
        if stop:
            robot = self.settings.planner.robot
            control = self._receding.replace(
                protective_stop_plan(state.robot_velocity, robot.control_bound, robot.horizon)
            )
        if self.settings.planner.solver.warm_start:  # S6.1 option
            self._warm_guess = self._receding.shifted().ravel()
        return Decision(control, plan_status, result, self._receding.plan, stop, distance)

    def _monitor(self, state: WorldState, control: np.ndarray) -> tuple[bool | None, float | None]:
        """SSM's monitor (S13.5): whether to stop, and the protective separation distance.

        ``S_p`` is that of the velocity the robot would move at this step, ``vR + u`` (S6.2);
        the robot stops when the measured separation ``||pR - pH||`` is below it. (None, None)
        for a planner without the monitor.
        """
        params = self.settings.planner_config.ssm
        if params is None:
            return None, None
        robot = self.settings.planner.robot
        velocity = np.asarray(state.robot_velocity, dtype=float) + control
        distance = protective_separation_distance(velocity, params, robot.control_bound, robot.dt)
        separation = float(np.linalg.norm(state.robot_position - state.human_position))
        return separation < distance, distance

    def observe(self, state: WorldState, trajectory: StepTrajectory) -> None:
        """Add the step's pair to the posterior (S7.2e): input ``[pH_t, pR_t]``, output the
        human's 1-s displacement (the posterior only; the hyper-parameters stay)."""
        p_h = state.human_position
        displacement = trajectory.human_position[-1] - p_h
        self.posterior = self.posterior.with_data(
            np.concatenate([p_h, state.robot_position]), displacement
        )

    def nlp_evaluation(self) -> records.NlpEvaluation:
        """How the NLP was evaluated over the trial (speed only).

        The reason is that of the last interpreted solve: the state the trial ended in (a
        background build still running, or finished during the trial).
        """
        reason, last = self._interpreted_reason, self._last_planner
        if self._solves[False] and last is not None and not last.compiled:
            reason = last.interpreted_reason()
        return records.NlpEvaluation(
            compiled_steps=self._solves[True],
            interpreted_steps=self._solves[False],
            reason=reason,
        )
