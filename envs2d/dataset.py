"""The initial, non-interactive dataset collected before every trial (S2.5)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from envs2d.behaviour import HumanBehaviour
from envs2d.environment import Environment
from envs2d.grid import FloatArray
from envs2d.mdp import Policy
from envs2d.world import World, WorldParams


@dataclass(frozen=True)
class DatasetParams:
    """How the initial dataset is collected (S2.5)."""

    starts: tuple[tuple[float, float], ...] = ((0.3, 0.0), (0.25, 0.0), (0.35, 0.0))
    """Human start position of each rollout, at zero velocity, in m (S2.5)."""
    steps_per_rollout: int = 15
    """Environment steps per rollout (S2.5: 3 x 15 = 45 pairs)."""
    robot_position: tuple[float, float] = (0.4, 0.0)
    """Where the robot is held still during collection: ``pR0`` (S2.5)."""
    stop_at_goal: bool = False
    """ORIGINAL 2.6: end a rollout after the step whose end position lies in the human's goal
    cell (if the behaviour's ``dataset_goal_stop`` allows it); ``steps_per_rollout`` is then the
    largest number of steps (the original's 21). False (S2.5): every rollout has
    ``steps_per_rollout`` steps."""

    def __post_init__(self) -> None:
        if not self.starts:
            raise ValueError("DatasetParams.starts must hold at least one start")
        if self.steps_per_rollout < 1:
            raise ValueError(f"steps_per_rollout must be >= 1, got {self.steps_per_rollout}")

    @property
    def n_pairs(self) -> int:
        """Largest number of input-output pairs (45 by default; exactly this unless
        ``stop_at_goal``)."""
        return len(self.starts) * self.steps_per_rollout


class InitialDataset(NamedTuple):
    """Input-output pairs of the human's 1-s transitions (S2.5).

    Unpacks as ``Z, Y = initial_dataset(...)``.
    """

    inputs: FloatArray
    """``Z``, shape ``(n_pairs, 4)``: rows ``[pH_t, pR_t]``."""
    outputs: FloatArray
    """``Y``, shape ``(n_pairs, 2)``: rows ``pH_{t+1} - pH_t``."""


def initial_dataset(
    environment: Environment,
    behaviour: HumanBehaviour,
    rng: np.random.Generator,
    params: DatasetParams | None = None,
    world_params: WorldParams | None = None,
    policy: Policy | None = None,
) -> InitialDataset:
    """Collect the initial dataset with the robot held still (S2.5).

    One world is reset for each rollout in turn, and all noise comes from ``rng`` in that order.

    Parameters
    ----------
    environment : Environment
        The trial's environment.
    behaviour : HumanBehaviour
        The trial's own human behaviour.
    rng : numpy.random.Generator
        The generator of the dataset's noise (spawned from the trial's seed, S1.5).
    params : DatasetParams, optional
        Starts, rollout length and robot position; the values of S2.5 if omitted.
    world_params : WorldParams, optional
        The world's numbers; the values of S2.4 if omitted.
    policy : Policy, optional
        The environment's policy, if already solved.

    Returns
    -------
    InitialDataset
        ``(inputs (n_pairs, 4), outputs (n_pairs, 2))``, rollouts in the order of
        ``params.starts``.
    """
    params = params if params is not None else DatasetParams()
    world = World(environment, behaviour, rng, world_params, policy)
    robot_at_rest = np.zeros(2)
    inputs: list[FloatArray] = []
    outputs: list[FloatArray] = []
    stop_at_goal = params.stop_at_goal and behaviour.dataset_goal_stop
    for start in params.starts:
        world.reset(start, (0.0, 0.0), params.robot_position, robot_at_rest)
        for _ in range(params.steps_per_rollout):
            before = world.state
            world.step(robot_at_rest)
            after = world.state
            inputs.append(np.concatenate([before.human_position, before.robot_position]))
            outputs.append(after.human_position - before.human_position)
            if stop_at_goal and world.grid.cell_of(after.human_position) == tuple(
                environment.human_goal_cell
            ):
                break  # ORIGINAL 2.6: the rollout ends in the goal cell
    return InitialDataset(np.array(inputs), np.array(outputs))
