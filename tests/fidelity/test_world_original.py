"""The world under the original profile against the original's traces (ORIGINAL 2, 7, 8).

* robot execution: the executed control of every step of the 13 recorded trials, applied by our
  world under ``robot_execution: original``, gives the original's next robot state;
* judging: our Hermite/window rule on the recorded states gives the original's collision flag,
  safe-impact flag, minimum distance and largest relative speed of every transition;
* the human: reference, QP controls and the noise-free end of one step equal the original's
  (the noise cannot be replayed: the original drew it from numpy's global generator);
* the initial dataset: the original's stopping rule, with the original's sizes where the world
  allows it (H-To-R never stops early: exactly 63 pairs).
"""

from __future__ import annotations

import dataclasses
import glob
import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs2d.dataset import DatasetParams, initial_dataset
from envs2d.world import StepTrajectory, World, WorldParams
from pipeline.loop.execution import original_robot_step
from pipeline.method.metrics import hermite_path, judge_step_original
from pipeline.method.safety import SafetyParams, impact_potential
from pipeline.settings.config import TrialSettings, build_settings
from tests.fidelity.fixtures import DATA, load
from tests.pipeline.conftest import compose_plain

TRACES = sorted(Path(p).stem for p in glob.glob(str(DATA / "trial_traces_*.json")))
ENVS = {"hmdp1": "env1", "hmdp2": "env2"}
HUMANS = {"pH_indep_pR": "indep", "pH_move_to_pR": "to_robot", "pH_avoid_pR": "away_robot"}


def _settings(env: str, human: str, *overrides: str) -> TrialSettings:
    return build_settings(
        compose_plain([f"env={env}", f"human={human}", "fidelity=original", *overrides])
    )


def _world(settings: TrialSettings, noise: float | None = None) -> World:
    params = settings.world
    if noise is not None:
        params = dataclasses.replace(params, noise_sigma=noise)
    return World(settings.environment, settings.behaviour, np.random.default_rng(0), params)


def _replay(trace: dict[str, Any]) -> Iterator[tuple[dict[str, Any], StepTrajectory]]:
    """Every recorded transition of an original trace, replayed without noise from its recorded
    start state with the original's robot execution (ORIGINAL 2.4): (the step, our trajectory)."""
    settings = _settings(ENVS[trace["env"]], HUMANS[trace["behaviour"]])
    robot = settings.planner.robot
    world = _world(settings, noise=0.0)
    for step in trace["iterations"][:-1]:
        control = np.array(step["us_1_T_opt"][0]) if step["init_safe"] else np.zeros(2)
        acceleration, box = original_robot_step(
            control, robot.position_bounds, robot.velocity_bound, settings.world.clip_margin
        )
        world.reset(step["cur_pH"], step["cur_vH"], step["cur_pR"], step["cur_vR"])
        yield step, world.step(step["cur_vR"], robot_acceleration=acceleration, robot_box=box)


def test_thirteen_traces_are_there() -> None:
    assert len(TRACES) == 13


@pytest.mark.parametrize("name", TRACES)
def test_robot_execution_replays_the_original(name: str) -> None:
    """ORIGINAL 2.4: float32 u as a constant acceleration, then clipping. The original
    integrates the robot with odeint (tolerances 1.5e-8: its end states carry up to 7e-8 of
    integration error, measured); we move it exactly."""
    for step, trajectory in _replay(load(name)):
        np.testing.assert_allclose(trajectory.robot_position[-1], step["next_pR"], atol=2e-7)
        np.testing.assert_allclose(trajectory.robot_velocity[-1], step["next_vR"], atol=2e-7)


@pytest.mark.parametrize("name", TRACES)
def test_judging_replays_the_original(name: str) -> None:
    """ORIGINAL 8.1: the flags and extremes of every transition, from the recorded states."""
    trace = load(name)
    impact = SafetyParams(omega_max=trace["omega_max_F_HR_max_safe_impact"])
    iterations = trace["iterations"]
    for before, after in itertools.pairwise(iterations):
        ends = {
            key: np.array([before[f"cur_{key}"], after[f"cur_{key}"]])
            for key in ("pH", "vH", "pR", "vR")
        }
        event = judge_step_original(
            ends["pH"], ends["vH"], ends["pR"], ends["vR"], 1.0, 0.05, impact
        )
        assert (event is not None) == after["collision"]
        p_h, v_h = hermite_path(ends["pH"][0], ends["vH"][0], ends["pH"][1], ends["vH"][1], 1.0)
        p_r, v_r = hermite_path(ends["pR"][0], ends["vR"][0], ends["pR"][1], ends["vR"][1], 1.0)
        distance = np.linalg.norm(p_r - p_h, axis=1)
        speed = np.linalg.norm(v_r - v_h, axis=1)
        assert distance.min() == pytest.approx(after["HR_min_dist"], rel=1e-9, abs=1e-12)
        assert speed.max() == pytest.approx(after["HR_max_vel_diff"], rel=1e-9, abs=1e-12)
        window_safe = bool(np.max(impact_potential(v_r, v_h, 1.0, 1.0, 0.5)) <= impact.omega_max)
        assert window_safe == after["safe_impact"]
        if event is not None:
            assert event.safe == after["safe_impact"]


def _human_fixture(behaviour: str) -> dict[str, Any]:
    return load(f"human_step_hmdp1_{behaviour}")


@pytest.mark.parametrize(
    ("fixture_name", "human"),
    [("indep", "indep"), ("move_to", "to_robot"), ("avoid", "away_robot")],
)
@pytest.mark.parametrize("solid", [False, True])
def test_human_step_noise_free(fixture_name: str, human: str, solid: bool) -> None:
    """Reference, QP controls and the noise-free end state of one step (ORIGINAL 2.2-2.4).

    The pymunk world (solid) against the original's exact noise-free ``odeint`` end state:
    pymunk's sub-steps move the position with the velocity before each sub-step's force, which
    lags the exact path by ``dt/2`` times the velocity change (bounded below). The world without
    shapes integrates as the original's SDE does (SRI2 on 51 points, envs2d.original_sde): its
    velocity is the original's SDE velocity, which no noise enters, and its noise-free position
    stays within the SDE's velocity lag (``|v_sde - v_ode|`` over the 1-s step) of the exact one.
    """
    fixture = _human_fixture(fixture_name)
    settings = _settings("env1", human, f"fidelity.solid_obstacles={str(solid).lower()}")
    world = _world(settings, noise=0.0)
    start = fixture["initial_state"]
    world.reset(start["pH"], start["vH"], start["pR"], start["vR"])
    trajectory = world.step(np.zeros(2))
    reference = trajectory.reference
    # The original's grid centres are float32: 1e-8 m at most.
    np.testing.assert_allclose(reference.points, fixture["reference_waypoints"], atol=3e-8)
    times = np.array(fixture["hmpc_tracking_times"])
    np.testing.assert_allclose(reference(times), fixture["hmpc_tracking_targets_r_tk"], atol=5e-8)
    # The original's IPOPT (tol 1e-8) against our exact KKT solve.
    controls = trajectory.human_plan.controls
    np.testing.assert_allclose(controls, fixture["hmpc_uHs_1_T"], atol=2e-5)
    end = fixture["ode_end_state_noise_free"]
    if not solid:
        sde_velocity = np.array(fixture["sde_end_state_seed_dependent"]["vH"])
        np.testing.assert_allclose(trajectory.human_velocity[-1], sde_velocity, atol=1e-6)
        sde_lag = np.abs(sde_velocity - np.array(end["vH"])).max()
        np.testing.assert_allclose(trajectory.human_position[-1], end["pH"], atol=sde_lag)
        return
    velocity_change = np.abs(np.array(end["vH"]) - np.array(start["vH"])).max()
    lag = settings.world.substep / 2 * velocity_change + 1e-6
    np.testing.assert_allclose(trajectory.human_velocity[-1], end["vH"], atol=1e-6)
    np.testing.assert_allclose(trajectory.human_position[-1], end["pH"], atol=lag)


@pytest.mark.parametrize("name", TRACES)
def test_human_velocity_replays_the_original(name: str) -> None:
    """ORIGINAL 2.4: the human's velocity at the end of every recorded transition.

    No noise enters the velocity, so it is deterministic given the state at the start of the
    step: our QP's controls through the original's SRI2 integration and zero-order hold
    (envs2d.original_sde) give the original's SDE velocity to the original's IPOPT tolerance
    (exact integration misses it by up to 0.05 m/s, the end velocity that enters the original's
    Hermite collision judging and the next step's plan). The positions' residuals are the noise:
    their spread is ``noise_sigma`` (checked over all traces together below).
    """
    for step, trajectory in _replay(load(name)):
        np.testing.assert_allclose(trajectory.human_velocity[-1], step["next_vH"], atol=1e-6)


def test_human_position_residuals_are_the_noise() -> None:
    """ORIGINAL 2.4: the original's recorded end positions minus our noise-free ones, over every
    transition of the traces (the CA and CASI traces of a seed share their first draws, so only
    distinct residuals count): mean near 0 and spread ``noise_sigma`` per axis, as a Brownian
    increment over 1 s is, i.e. the same noise magnitude as our sub-step draws."""
    residuals: dict[tuple[float, float], np.ndarray] = {}
    for name in TRACES:
        for step, end in _replay(load(name)):
            residual = np.array(step["next_pH"]) - end.human_position[-1]
            residuals[tuple(np.round(residual, 9))] = residual
    values = np.array(list(residuals.values()))
    sigma = _settings("env1", "indep").world.noise_sigma
    assert len(values) > 60
    assert np.all(np.abs(values.mean(axis=0)) < 3 * sigma / np.sqrt(len(values)))
    assert np.all(np.abs(values.std(axis=0) / sigma - 1.0) < 0.2)


@pytest.mark.parametrize("seed", range(3))
def test_original_dataset_rule_to_robot_never_stops_early(seed: int) -> None:
    """ORIGINAL 2.6: H-To-R never tests for the goal: 3 x 21 = 63 pairs, as recorded."""
    settings = _settings("env1", "to_robot")
    data = initial_dataset(
        settings.environment,
        settings.behaviour,
        np.random.default_rng(seed),
        settings.dataset,
        settings.world,
    )
    assert data.inputs.shape == (63, 4) == (load("initial_dataset_hmdp1_move_to_seed60")["n"], 4)


def test_original_dataset_rule_stops_in_the_goal_cell() -> None:
    """ORIGINAL 2.6: H-Indep-R and H-Away-R rollouts end in the goal cell, or after 21 steps;
    the sizes over seeds span the original's observed range (20..50 pairs)."""
    sizes = []
    for seed in range(8):
        for human in ("indep", "away_robot"):
            settings = _settings("env1", human)
            world = _world(settings)
            data = initial_dataset(
                settings.environment,
                settings.behaviour,
                np.random.default_rng(seed),
                settings.dataset,
                settings.world,
            )
            # Rollout boundaries: the input position jumps back to a start.
            starts = [i for i, z in enumerate(data.inputs) if tuple(z[:2]) in _STARTS]
            ends = [*starts[1:], len(data.inputs)]
            for first, last in zip(starts, ends, strict=True):
                length = last - first
                assert 1 <= length <= 21
                end_position = data.inputs[last - 1, :2] + data.outputs[last - 1]
                if length < 21:
                    assert world.grid.cell_of(end_position) == (8, 12)
            sizes.append(len(data.inputs))
    assert min(sizes) >= 20 and max(sizes) <= 63
    assert len(set(sizes)) > 3  # the size depends on the noise, as in the original


_STARTS = {(0.3, 0.0), (0.25, 0.0), (0.35, 0.0)}


def test_corrected_dataset_is_fixed() -> None:
    """S11.2: the corrected profile collects 3 x 15 = 45 pairs whatever the behaviour, from the
    three starts of S2.5 with the robot held at ``pR0``."""
    for human in ("indep", "to_robot", "away_robot"):
        settings = build_settings(compose_plain([f"human={human}"]))
        assert settings.dataset == DatasetParams(
            starts=((0.3, 0.0), (0.25, 0.0), (0.35, 0.0)),
            steps_per_rollout=15,
            robot_position=(0.4, 0.0),
            stop_at_goal=False,
        )
        assert isinstance(settings.world, WorldParams) and settings.world.solid_obstacles
        data = initial_dataset(
            settings.environment,
            settings.behaviour,
            np.random.default_rng(0),
            settings.dataset,
            settings.world,
        )
        assert data.inputs.shape == (45, 4) and data.outputs.shape == (45, 2)
        rollout_starts = data.inputs[::15, :2]
        np.testing.assert_array_equal(rollout_starts, [[0.3, 0.0], [0.25, 0.0], [0.35, 0.0]])
