"""The human that knows its static world (S2.3, S2.4): its plan keeps to the walls and out of the
obstacle, and a blocked plan never turns into a push back (no rebound)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from envs2d.behaviour import HumanBehaviour, load_behaviour
from envs2d.environment import Environment
from envs2d.grid import Grid
from envs2d.human_qp import HumanQPError, position_bounds
from envs2d.world import StepTrajectory, World, WorldParams
from tests.envs2d.test_world import _obstacle_distance

#: The human of the first corrected profile: no bound, no obstacle, open loop.
UNAWARE = dataclasses.replace(
    WorldParams(), qp_box_margin=None, qp_obstacle=False, track_plan_on_contact=False
)
KNOWS = WorldParams()


def _magnet(weight: float) -> HumanBehaviour:
    """A behaviour drawn hard toward the robot: it pushes the human into whatever lies between."""
    return load_behaviour(
        {
            "name": "magnet",
            "label": "H-Magnet",
            "terms": [
                {"kind": "tracking", "weight": 1.0},
                {"kind": "control_effort", "weight": 1e-4},
                {"kind": "robot_distance", "weight": weight},
            ],
        },
        "inline",
    )


def _run(
    environment: Environment,
    behaviour: HumanBehaviour,
    params: WorldParams,
    start: tuple[float, float],
    robot: tuple[float, float],
    n_steps: int,
    seed: int = 0,
) -> list[StepTrajectory]:
    world = World(environment, behaviour, np.random.default_rng(seed), params)
    world.reset(start, (0.0, 0.0), robot, (0.0, 0.0))
    return [world.step((0.0, 0.0)) for _ in range(n_steps)]


def _largest_retreat(distances: np.ndarray) -> float:
    """How far the human ever got from its attractor again after its closest approach so far."""
    return float(np.max(distances - np.minimum.accumulate(distances)))


def test_position_bounds_keep_each_step_behind_the_best_separating_face() -> None:
    box = (-0.115, 0.615)
    obstacle = (0.0, 0.4, 0.2, 0.3)
    targets = np.array(
        [
            [-0.05, 0.25],  # left of it: x <= 0.0
            [0.5, 0.25],  # right: x >= 0.4
            [0.2, 0.1],  # below: y <= 0.2
            [0.2, 0.45],  # above: y >= 0.3
            [0.45, 0.1],  # below-right, deeper below (0.1) than right (0.05): y <= 0.2
            [0.39, 0.21],  # cuts the corner: least inside the bottom face (0.01)
        ]
    )
    lower, upper = position_bounds(targets, box, obstacle)
    inf = np.inf
    assert upper[0].tolist() == [0.0, 0.615] and lower[0].tolist() == [-0.115, -0.115]
    assert lower[1].tolist() == [0.4, -0.115] and upper[1].tolist() == [0.615, 0.615]
    assert upper[2].tolist() == [0.615, 0.2]
    assert lower[3].tolist() == [-0.115, 0.3]
    assert upper[4].tolist() == [0.615, 0.2]
    assert upper[5].tolist() == [0.615, 0.2]
    # Without walls only the chosen face bounds.
    lower, upper = position_bounds(targets[:1], None, obstacle)
    assert lower.tolist() == [[-inf, -inf]] and upper.tolist() == [[0.0, inf]]


def test_a_face_against_a_wall_is_never_chosen() -> None:
    # env3's obstacle reaches the left wall: keeping left of it would leave no room.
    box = (-0.115, 0.615)
    obstacle = (-0.135, 0.385, 0.165, 0.385)
    # Just inside its left face: left would be the shallowest (0.005), but it has no room, so the
    # next shallowest, the bottom face (0.105), is chosen.
    lower, upper = position_bounds(np.array([[-0.13, 0.27]]), box, obstacle)
    assert lower[0].tolist() == [-0.115, -0.115] and upper[0].tolist() == [0.615, 0.165]
    with pytest.raises(HumanQPError, match="no room"):
        position_bounds(np.zeros((1, 2)), (0.0, 1.0), (-1.0, 2.0, -1.0, 2.0))


@pytest.mark.parametrize("name", ["env1", "env2", "env3", "env4", "env5"])
def test_every_planned_position_keeps_to_the_walls_and_out_of_the_obstacle(
    name: str, environments: dict[str, Environment], grid: Grid
) -> None:
    """From random free positions, pulled toward random robots (inside the obstacle and beyond
    the walls too), every planned position of the human's QP lies where its circle fits."""
    environment = environments[name]
    magnet = _magnet(5.0)
    rng = np.random.default_rng(7)
    low, high = grid.box
    radius = KNOWS.human_radius
    obstacle = environment.obstacle_box(grid)
    checked = 0
    while checked < 40:
        start = rng.uniform(low + radius, high - radius, size=2)
        if obstacle.contains(start, margin=radius):
            continue
        robot = rng.uniform(low - 0.5, high + 0.5, size=2)
        world = World(environment, magnet, np.random.default_rng(0), KNOWS)
        world.reset(start, rng.normal(0.0, 0.1, size=2), robot, (0.0, 0.0))
        plan = world.step((0.0, 0.0)).human_plan
        assert np.all(plan.positions >= low + radius - 1e-9)
        assert np.all(plan.positions <= high - radius + 1e-9)
        assert np.all(_obstacle_distance(plan.positions, environment, grid) >= radius - 1e-9)
        checked += 1


def test_pushed_into_the_top_wall_the_human_stays_there_instead_of_rebounding(
    environments: dict[str, Environment],
) -> None:
    """A human pulled through the top wall (robot 1 m beyond it), without noise: the unaware
    human is thrown back down, the human that knows the wall walks up to it and stays."""
    environment, magnet = environments["env2"], _magnet(0.5)
    noiseless = {"unaware": UNAWARE, "knows": KNOWS}
    retreat = {}
    for label, params in noiseless.items():
        params = dataclasses.replace(params, noise_sigma=0.0)
        steps = _run(environment, magnet, params, (0.3, 0.45), (0.3, 1.6), n_steps=4)
        y = np.concatenate([s.human_position[:, 1] for s in steps])
        retreat[label] = float(np.max(np.maximum.accumulate(y) - y))
    assert retreat["unaware"] > 0.05
    assert retreat["knows"] < 1e-6


def test_pushed_into_a_corner_of_the_obstacle_the_human_does_not_rebound(
    environments: dict[str, Environment], grid: Grid
) -> None:
    """Pulled diagonally into env2's obstacle corner (robot inside the obstacle), the unaware
    human rebounds; the human that knows the obstacle closes in and stays."""
    environment, magnet = environments["env2"], _magnet(2.0)
    box = environment.obstacle_box(grid)
    corner = np.array([box.x0, box.y1])  # top-left corner
    start = corner + np.array([-0.08, 0.08])
    robot = corner + np.array([0.1, -0.1])  # inside the obstacle, beyond the corner
    retreat = {}
    for label, params in {"unaware": UNAWARE, "knows": KNOWS}.items():
        params = dataclasses.replace(params, noise_sigma=0.0)
        steps = _run(environment, magnet, params, tuple(start), tuple(robot), n_steps=4)
        positions = np.concatenate([s.human_position for s in steps])
        assert np.all(
            _obstacle_distance(positions, environment, grid) >= params.human_radius - 1e-9
        )
        retreat[label] = _largest_retreat(np.linalg.norm(positions - robot, axis=1))
    assert retreat["unaware"] > 0.02
    # Measured 0.2 mm: at the corner the face each planned position keeps behind can switch
    # between steps, and the plan slides along the new face (its own choice, not a rebound).
    assert retreat["knows"] < 1e-3


def test_tracking_alone_prevents_the_rebound_of_a_plan_blocked_by_the_wall(
    environments: dict[str, Environment],
) -> None:
    """The execution half of S2.4 by itself: a plan allowed 5 cm beyond the top wall (as if the
    noise had put the human off its plan) is blocked by it; open loop the rest of the step throws
    the human back (0.33 m measured), tracking the plan's velocity keeps it at the wall (under
    1 mm measured: the next step's plan starts from where the wall stopped it)."""
    environment, magnet = environments["env2"], _magnet(0.5)
    retreat = {}
    for track in (False, True):
        params = dataclasses.replace(
            UNAWARE, noise_sigma=0.0, qp_box_margin=-0.05, track_plan_on_contact=track
        )
        steps = _run(environment, magnet, params, (0.3, 0.45), (0.3, 1.6), n_steps=3)
        y = np.concatenate([s.human_position[:, 1] for s in steps])
        retreat[track] = float(np.max(np.maximum.accumulate(y) - y))
        assert any(s.static_contact.any() for s in steps)
    assert retreat[False] > 0.1
    assert retreat[True] < 2e-3


def test_steps_before_a_static_contact_are_the_open_loop_plan_bit_for_bit(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    """Tracking starts only after a contact: until the first step with one, the sub-steps are
    those of the open-loop controls, bit for bit (env1's route runs along the obstacle, so a
    contact comes in the second step here)."""
    environment = environments["env1"]
    runs = {}
    for track in (False, True):
        params = dataclasses.replace(KNOWS, track_plan_on_contact=track)
        runs[track] = _run(environment, behaviours["indep"], params, (0.3, 0.0), (0.4, 0.0), 3)
    compared = 0
    for open_loop, tracked in zip(runs[False], runs[True], strict=True):
        contacts = np.flatnonzero(tracked.static_contact)
        end = int(contacts[0]) + 1 if contacts.size else None  # up to the first contact
        np.testing.assert_array_equal(open_loop.human_position[:end], tracked.human_position[:end])
        np.testing.assert_array_equal(open_loop.human_velocity[:end], tracked.human_velocity[:end])
        compared += 1
        if end is not None:
            break  # tracking may change the rest of the step, and so every later one
    assert compared >= 2


def test_static_contacts_are_flagged_where_the_human_touches_a_wall(
    environments: dict[str, Environment],
) -> None:
    environment, magnet = environments["env2"], _magnet(0.5)
    steps = _run(environment, magnet, KNOWS, (0.3, 0.55), (0.3, 1.6), n_steps=3, seed=1)
    top = WorldParams().grid.last_centre + 0.025 - KNOWS.human_radius
    for step in steps:
        near = step.human_position[1:, 1] > top - 1e-6
        # Every sub-step that ends against the wall is flagged (not every flagged one ends there:
        # a noise jump projected back out also counts).
        assert np.all(step.static_contact[1:][near])
    assert not steps[0].static_contact[0]
