"""The pymunk world (S2.4): containment, noise, goal reaching, behaviours, determinism,
robot-human contact."""

from __future__ import annotations

import numpy as np
import pytest

from envs2d.behaviour import HumanBehaviour, load_behaviour
from envs2d.environment import Environment
from envs2d.grid import Grid
from envs2d.world import StepTrajectory, World, WorldParams

PARAMS = WorldParams()
PARKED_ROBOT = (0.4, 0.0)  # S2.5
TOLERANCE = 1e-9


def _rollout(
    environment: Environment,
    behaviour: HumanBehaviour,
    seed: int,
    n_steps: int,
    robot_position: tuple[float, float] = PARKED_ROBOT,
    params: WorldParams = PARAMS,
) -> list[StepTrajectory]:
    world = World(environment, behaviour, np.random.default_rng(seed), params)
    world.reset(environment.human_start, (0.0, 0.0), robot_position, (0.0, 0.0))
    return [world.step((0.0, 0.0)) for _ in range(n_steps)]


def _assert_contained(
    positions: np.ndarray, environment: Environment, grid: Grid, radius: float
) -> None:
    """Every sub-step circle lies inside the box and outside the obstacle (S2.4)."""
    low, high = grid.box
    assert np.all(positions >= low + radius - TOLERANCE)
    assert np.all(positions <= high - radius + TOLERANCE)
    assert np.all(_obstacle_distance(positions, environment, grid) >= radius - TOLERANCE)


def _obstacle_distance(positions: np.ndarray, environment: Environment, grid: Grid) -> np.ndarray:
    """Distance of each centre from the obstacle box (0 inside it)."""
    box = environment.obstacle_box(grid)
    zero = np.zeros(len(positions))
    dx = np.maximum.reduce([box.x0 - positions[:, 0], zero, positions[:, 0] - box.x1])
    dy = np.maximum.reduce([box.y0 - positions[:, 1], zero, positions[:, 1] - box.y1])
    return np.hypot(dx, dy)


def test_step_trajectory_layout(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    world = World(environments["env1"], behaviours["indep"], np.random.default_rng(0))
    world.reset((0.3, 0.0), (0.0, 0.0), PARKED_ROBOT, (0.0, 0.0))
    trajectory = world.step((0.0, 0.0))
    for array in (
        trajectory.human_position,
        trajectory.human_velocity,
        trajectory.robot_position,
        trajectory.robot_velocity,
    ):
        assert array.shape == (101, 2)
        assert array.dtype == np.float64
    assert trajectory.contact.shape == (101,)
    np.testing.assert_allclose(trajectory.time, np.linspace(0.0, 1.0, 101))
    np.testing.assert_array_equal(trajectory.human_position[0], (0.3, 0.0))
    np.testing.assert_array_equal(world.state.human_position, trajectory.human_position[-1])
    assert trajectory.human_plan.applied_controls.shape == (10, 2)


def test_noise_is_brownian_and_velocities_carry_none(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    """Away from walls, each sub-step moves by v dt plus exactly one N(0, sigma^2 dt) draw, and
    velocities change only by the applied force (S2.4)."""
    seed = 5
    trajectory = _rollout(environments["env2"], behaviours["indep"], seed, 1)[0]
    draws = np.random.default_rng(seed).normal(0.0, 0.05 * np.sqrt(0.01), size=(100, 2))
    increments = np.diff(trajectory.human_position, axis=0)
    np.testing.assert_allclose(
        increments - 0.01 * trajectory.human_velocity[:-1], draws, atol=1e-15
    )
    forces = np.repeat(trajectory.human_plan.applied_controls, 10, axis=0)
    np.testing.assert_allclose(
        np.diff(trajectory.human_velocity, axis=0), forces / 0.5 * 0.01, atol=1e-15
    )


@pytest.mark.parametrize("name", ["env1", "env2", "env3", "env4", "env5"])
def test_human_stays_in_box_and_out_of_obstacle(
    name: str,
    environments: dict[str, Environment],
    behaviours: dict[str, HumanBehaviour],
    grid: Grid,
) -> None:
    environment = environments[name]
    for behaviour in behaviours.values():
        steps = _rollout(environment, behaviour, seed=11, n_steps=15)
        positions = np.concatenate([s.human_position for s in steps])
        _assert_contained(positions, environment, grid, PARAMS.human_radius)


@pytest.mark.parametrize("noise_sigma", [0.0, 0.05, 0.3])
def test_strong_pull_across_the_obstacle_is_blocked(
    noise_sigma: float, environments: dict[str, Environment], grid: Grid
) -> None:
    magnet = load_behaviour(
        {
            "name": "magnet",
            "label": "H-Magnet",
            "terms": [
                {"kind": "tracking", "weight": 1.0},
                {"kind": "control_effort", "weight": 1e-4},
                {"kind": "robot_distance", "weight": 20.0},
            ],
        },
        "inline",
    )
    params = WorldParams(noise_sigma=noise_sigma)
    for env_name, robot in [("env1", (0.2, 0.55)), ("env3", (0.0, 0.55)), ("env2", (0.55, 0.1))]:
        environment = environments[env_name]
        steps = _rollout(
            environment, magnet, seed=2, n_steps=8, robot_position=robot, params=params
        )
        positions = np.concatenate([s.human_position for s in steps])
        _assert_contained(positions, environment, grid, params.human_radius)
        # The pull really drove the human onto the obstacle: its circle touched it.
        assert _obstacle_distance(positions, environment, grid).min() < params.human_radius + 1e-6


@pytest.mark.parametrize("name", ["env1", "env2", "env3", "env4", "env5"])
def test_indep_reaches_its_goal(
    name: str,
    environments: dict[str, Environment],
    behaviours: dict[str, HumanBehaviour],
    grid: Grid,
) -> None:
    goal = grid.centre_of(environments[name].human_goal_cell)
    for seed in range(3):
        steps = _rollout(environments[name], behaviours["indep"], seed, n_steps=25)
        ends = np.array([s.human_position[-1] for s in steps])
        distance = np.linalg.norm(ends - goal, axis=1)
        assert distance.min() < grid.spacing, f"seed {seed}: closest {distance.min():.3f} m"
    # Without noise it arrives and settles on the goal.
    quiet = _rollout(
        environments[name], behaviours["indep"], 0, 25, params=WorldParams(noise_sigma=0)
    )
    np.testing.assert_allclose(quiet[-1].human_position[-1], goal, atol=1e-3)


def test_to_robot_closer_and_away_robot_farther(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    """Mean distance to the parked robot over the last 5 of 15 steps, paired seeds (S1.3)."""

    def mean_distance(name: str) -> float:
        distances = []
        for seed in range(8):
            steps = _rollout(environments["env1"], behaviours[name], seed, n_steps=15)
            for step in steps[10:]:
                distances.append(np.linalg.norm(step.human_position[1:] - PARKED_ROBOT, axis=1))
        return float(np.mean(distances))

    indep, to_robot, away_robot = (mean_distance(n) for n in ("indep", "to_robot", "away_robot"))
    assert to_robot < indep - 0.1
    assert away_robot > indep + 0.01


def test_same_seed_bit_identical_different_seed_differs(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    def run(seed: int) -> list[StepTrajectory]:
        world = World(environments["env4"], behaviours["to_robot"], np.random.default_rng(seed))
        world.reset((0.3, 0.0), (0.0, 0.0), (0.4, 0.0), (0.0, 0.0))
        return [world.step((-0.02 * k, 0.03)) for k in range(5)]

    first, again, other = run(7), run(7), run(8)
    for a, b in zip(first, again, strict=True):
        for field in ("human_position", "human_velocity", "robot_position", "robot_velocity"):
            assert np.array_equal(getattr(a, field), getattr(b, field))
        assert np.array_equal(a.contact, b.contact)
    assert not np.array_equal(first[-1].human_position, other[-1].human_position)


def test_contact_detected_but_never_pushes(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    environment, behaviour = environments["env1"], behaviours["indep"]
    robot_velocity = np.array([0.6, 0.05])

    def run(robot_start: tuple[float, float]) -> StepTrajectory:
        world = World(environment, behaviour, np.random.default_rng(4))
        world.reset((0.3, 0.0), (0.0, 0.0), robot_start, (0.0, 0.0))
        return world.step(robot_velocity)

    through, far = run((0.0, 0.0)), run((-0.1, 0.6))
    # The robot sweeps through the human; the human is not affected at all.
    assert through.contact.any()
    assert not far.contact.any()
    np.testing.assert_array_equal(through.human_position, far.human_position)
    np.testing.assert_array_equal(through.human_velocity, far.human_velocity)
    # The robot moves exactly as the planner's model predicts (S2.4, S6.2).
    expected = np.array([0.0, 0.0]) + np.outer(through.time, robot_velocity)
    np.testing.assert_allclose(through.robot_position, expected, atol=1e-12)
    assert np.all(through.robot_velocity == robot_velocity)
    # Contact flags agree with S8's distance rule away from the threshold.
    distance = np.linalg.norm(through.robot_position - through.human_position, axis=1)[1:]
    flags = through.contact[1:]
    assert np.all(flags[distance < PARAMS.contact_distance - 1e-6])
    assert not np.any(flags[distance > PARAMS.contact_distance + 1e-6])
    assert not through.contact[0]


def test_reset_rejects_a_human_inside_the_obstacle(
    environments: dict[str, Environment], behaviours: dict[str, HumanBehaviour]
) -> None:
    world = World(environments["env1"], behaviours["indep"], np.random.default_rng(0))
    with pytest.raises(ValueError, match="overlaps"):
        world.reset((0.3, 0.25), (0.0, 0.0), (0.4, 0.0), (0.0, 0.0))
    with pytest.raises(RuntimeError, match="reset"):
        World(environments["env1"], behaviours["indep"], np.random.default_rng(0)).step((0, 0))


def test_params_validation() -> None:
    with pytest.raises(ValueError, match="applied duration"):
        WorldParams(substeps_per_step=50)
    with pytest.raises(ValueError, match="human_radius"):
        WorldParams(human_radius=0.06)


def test_unbounded_plan_rebounds_off_the_top_wall() -> None:
    """The bug behind H-Away-R's slow trials (docs/fidelity.md): a human near the top wall whose
    QP plans through it (no box, S2.3 as written) is stopped by the solid wall and then thrown
    back down by the rest of its open-loop controls; with the box it stays near its goal."""
    import dataclasses

    from envs2d.behaviour import load_behaviour
    from envs2d.environment import load_environment
    from envs2d.grid import Grid
    from envs2d.world import World, WorldParams

    grid = Grid(WorldParams().grid)
    env = load_environment(
        {
            "name": "e",
            "obstacle": {"ix": [6, 13], "iy": [3, 7]},
            "human_start": [0.3, 0.0],
            "human_goal_cell": [8, 12],
        },
        "test",
        grid,
    )
    away = load_behaviour(
        {
            "name": "away",
            "label": "A",
            "terms": [
                {"kind": "tracking", "weight": 1.0},
                {"kind": "control_effort", "weight": 1e-4},
                {"kind": "robot_distance", "weight": -0.1},
            ],
        },
        "test",
    )
    drops = {}
    for margin in (None, 0.01):
        params = dataclasses.replace(
            WorldParams(),
            noise_sigma=0.0,
            qp_box_margin=margin,
            qp_obstacle=False,
            track_plan_on_contact=False,
        )
        world = World(env, away, np.random.default_rng(0), params)
        world.reset((0.299, 0.606), (0.022, 0.014), (0.4, 0.0), (0.0, 0.0))
        trajectory = world.step(np.zeros(2))
        drops[margin] = 0.606 - trajectory.human_position[-1, 1]
    assert drops[None] > 0.15  # thrown 15+ cm down, away from its goal (y = 0.5), in 1 s
    assert drops[0.01] < 0.1  # settles toward its goal region only


@pytest.mark.parametrize(
    ("env_name", "behaviour_name", "robot", "noise_sigma"),
    [
        ("env1", "away_robot", PARKED_ROBOT, 0.05),  # walks the top wall (H-Away-R)
        ("env2", "to_robot", (0.55, 0.1), 0.3),  # large noise jumps into walls and obstacle
        ("env3", "indep", PARKED_ROBOT, 0.05),
    ],
)
def test_broad_phase_changes_nothing(
    env_name: str,
    behaviour_name: str,
    robot: tuple[float, float],
    noise_sigma: float,
    environments: dict[str, Environment],
    behaviours: dict[str, HumanBehaviour],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The broad phase (World.broad_phase) only skips pymunk queries that cannot find anything:
    with and without it the sub-step trajectories are bit-identical, and the queries it kept
    did run (the human came close to a static shape), while most were skipped."""
    import pymunk

    calls = {"shape": 0, "segment": 0}
    shape_query, segment_query = pymunk.Space.shape_query, pymunk.Space.segment_query_first

    def counted_shape(self: pymunk.Space, *args: object) -> object:
        calls["shape"] += 1
        return shape_query(self, *args)  # type: ignore[arg-type]

    def counted_segment(self: pymunk.Space, *args: object) -> object:
        calls["segment"] += 1
        return segment_query(self, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(pymunk.Space, "shape_query", counted_shape)
    monkeypatch.setattr(pymunk.Space, "segment_query_first", counted_segment)
    params = WorldParams(noise_sigma=noise_sigma)
    runs, counts = {}, {}
    for broad in (False, True):
        monkeypatch.setattr(World, "broad_phase", broad)
        calls.update(shape=0, segment=0)
        runs[broad] = _rollout(
            environments[env_name], behaviours[behaviour_name], 3, 12, robot, params
        )
        counts[broad] = dict(calls)
    for full, broad in zip(runs[False], runs[True], strict=True):
        for key in ("human_position", "human_velocity", "robot_position", "robot_velocity"):
            np.testing.assert_array_equal(getattr(full, key), getattr(broad, key))
        np.testing.assert_array_equal(full.contact, broad.contact)
    assert 0 < counts[True]["shape"] < counts[False]["shape"]
    assert counts[True]["segment"] < counts[False]["segment"]
