"""ISO/TS 15066's baselines (docs/method.md S13.5): ``planner=ssm`` (speed and separation
monitoring) and ``planner=pfl`` (power and force limiting)."""

from __future__ import annotations

import dataclasses
import math
from functools import cache

import numpy as np
import pytest

from envs2d.validation import ConfigError
from envs2d.world import WorldState
from pipeline.loop.context import TrialContext
from pipeline.loop.controller import SafeController
from pipeline.loop.trial import run_trial
from pipeline.method.gp import GPPosterior
from pipeline.method.planner import DIM, Planner
from pipeline.method.safety import impact_potential
from pipeline.method.standard import (
    SeparationParams,
    braking_velocities,
    pfl_speed_cap,
    protective_separation_distance,
    protective_stop_control,
    stopping_distance,
    stopping_time,
)
from pipeline.settings.config import TrialSettings, build_settings, group_sources
from tests.pipeline.conftest import compose_plain
from tests.pipeline.test_beyond import HYPERPARAMETERS, ROBOT_START

U_MAX, DT = 0.03, 1.0  # conf/robot/default.yaml: control_bound, dt


@cache
def _settings(*overrides: str) -> TrialSettings:
    return build_settings(compose_plain(list(overrides)))


# ------------------------------------------------------------------ the configs


def test_the_human_speed_bound_is_the_references_fastest_speed() -> None:
    """v_h of both configs is derived from the world (S2.2), not chosen: the diagonal cell
    move, sqrt(2) x grid spacing per ``seconds_per_cell``."""
    world = compose_plain()["world"]
    grid = world["grid"]
    spacing = (grid["last_centre"] - grid["first_centre"]) / (grid["n_cells"] - 1)
    diagonal = math.sqrt(2.0) * spacing / world["reference"]["seconds_per_cell"]
    ssm, pfl = _settings("planner=ssm").planner_config, _settings("planner=pfl").planner_config
    assert ssm.ssm is not None and pfl.pfl is not None
    assert ssm.ssm.human_speed == pytest.approx(diagonal, rel=1e-12)
    assert pfl.pfl.human_speed == pytest.approx(diagonal, rel=1e-12)
    # The other quantities come from the robot and the world by interpolation.
    assert ssm.ssm.reaction_time == _settings("planner=ssm").planner.robot.dt
    assert ssm.ssm.intrusion_distance == _settings("planner=ssm").safety.collision_distance


def test_ssm_plans_with_the_unconstrained_nlp_and_pfl_with_a_speed_cap() -> None:
    ssm, pfl, none = (_settings(f"planner={p}").planner for p in ("ssm", "pfl", "none"))
    assert ssm == none  # the same NLP: the same compiled library
    assert pfl.safety == "pfl" and pfl.speed_cap == pytest.approx(0.45 - 0.1414213562373095)
    assert dataclasses.replace(pfl, safety="none", speed_cap=None) == none
    assert _settings("planner=pfl").judge.omega_max == 0.3


def test_a_speed_cap_of_zero_or_less_is_a_config_error() -> None:
    with pytest.raises(ConfigError) as info:
        build_settings(
            compose_plain(["planner=pfl", "planner.pfl.human_speed=0.45"]),
            group_sources({"planner": "pfl"}),
        )
    message = str(info.value)
    assert "planner.pfl.human_speed" in message and "conf/planner/pfl.yaml" in message
    assert "0.45" in message and "\n" not in message


def test_ssm_under_the_originals_robot_execution_is_a_config_error() -> None:
    """The monitor's S_p assumes the planned execution (vR + u); the original's is another."""
    with pytest.raises(ConfigError) as info:
        build_settings(compose_plain(["planner=ssm", "fidelity.robot_execution=original"]))
    message = str(info.value)
    assert "fidelity.robot_execution" in message and "original" in message
    assert "\n" not in message
    _settings("planner=ssm", "fidelity.robot_execution=planned")  # the default builds


def test_the_blocks_belong_to_their_planners() -> None:
    with pytest.raises(ConfigError, match="planner"):
        build_settings(compose_plain(["planner=ca", "+planner.pfl.human_speed=0.1"]))


# ------------------------------------------------------------------ SSM: the distance


@pytest.mark.parametrize(
    ("velocity", "n_brakes", "t_s", "s_s"),
    [
        ((0.0, 0.0), 0, 0.0, 0.0),
        ((0.02, -0.03), 1, 0.0, 0.0),  # one control brings it to rest at once
        ((0.06, 0.0), 2, 1.0, 0.03),  # 0.06 -> 0.03 (moves 0.03) -> 0
        ((0.09, -0.045), 3, 2.0, math.hypot(0.06, 0.015) + 0.03),
    ],
)
def test_braking(velocity: tuple[float, float], n_brakes: int, t_s: float, s_s: float) -> None:
    v = np.array(velocity)
    after = braking_velocities(v, U_MAX)
    assert after.shape == (n_brakes, DIM)
    if n_brakes:
        assert np.all(after[-1] == 0.0)
        steps = np.diff(np.vstack([v, after]), axis=0)
        assert np.all(np.abs(steps) <= U_MAX + 1e-15)  # within the control bound
    np.testing.assert_allclose(protective_stop_control(v, U_MAX), -np.clip(v, -U_MAX, U_MAX))
    assert stopping_time(v, U_MAX, DT) == t_s
    assert stopping_distance(v, U_MAX, DT) == pytest.approx(s_s, abs=1e-15)


def test_the_protective_separation_distance_is_the_standards_sum() -> None:
    params = SeparationParams(0.14, 1.0, 0.05, 0.01, 0.02)
    v = np.array([0.06, 0.0])  # T_s = 1 s, S_s = 0.03 m (test_braking)
    expected = 0.14 * (1.0 + 1.0) + 0.06 * 1.0 + 0.03 + 0.05 + 0.01 + 0.02
    assert protective_separation_distance(v, params, U_MAX, DT) == pytest.approx(expected)


def _controller(posterior: GPPosterior) -> tuple[SafeController, Planner]:
    settings = _settings("planner=ssm")
    planner = _ssm_planner()
    return SafeController(settings, posterior, TrialContext(), planner), planner


@cache
def _ssm_planner() -> Planner:
    return Planner(_settings("planner=ssm").planner)


def _posterior() -> GPPosterior:
    rng = np.random.default_rng(0)
    human = np.array([0.3, 0.3]) + rng.uniform(-0.1, 0.1, (45, DIM))
    robot = ROBOT_START + rng.uniform(-0.05, 0.05, (45, DIM))
    outputs = np.array([0.0, 0.05]) + rng.normal(0.0, 0.05, (45, DIM))
    return GPPosterior(np.hstack([human, robot]), outputs, HYPERPARAMETERS)


def _state(separation: float, velocity: np.ndarray) -> WorldState:
    direction = np.array([0.6, -0.8])  # the human off the robot's way to its goal
    return WorldState(
        human_position=ROBOT_START + separation * direction,
        human_velocity=np.zeros(DIM),
        robot_position=ROBOT_START.copy(),
        robot_velocity=velocity,
    )


@pytest.mark.parametrize("velocity", [(0.0, 0.0), (-0.03, 0.06)])
def test_ssm_stops_below_its_protective_distance_and_only_there(
    velocity: tuple[float, float],
) -> None:
    """The monitor stops the robot (the braking control, not the MPC's) exactly when the
    measured separation is below S_p of the velocity the robot would move at."""
    v = np.array(velocity)
    far, _ = _controller(_posterior())
    free = far.select_action(_state(1.0, v))
    assert free.protective_stop is False and free.protective_distance is not None
    distance = free.protective_distance
    params = _settings("planner=ssm").planner_config.ssm
    assert params is not None
    assert distance == pytest.approx(
        protective_separation_distance(v + free.control, params, U_MAX, DT), rel=1e-12
    )
    assert not np.allclose(free.control, protective_stop_control(v, U_MAX))  # it would move
    for factor, stops in ((0.999, True), (1.001, False)):
        controller, _ = _controller(_posterior())
        decision = controller.select_action(_state(factor * distance, v))
        assert decision.protective_distance == pytest.approx(distance, rel=1e-9)
        assert decision.protective_stop is stops
        if stops:
            np.testing.assert_array_equal(decision.control, protective_stop_control(v, U_MAX))
            assert np.all(decision.plan[0] == decision.control)  # the stored plan brakes
        else:
            np.testing.assert_allclose(decision.control, free.control, atol=1e-9)


def test_an_ssm_trial_records_its_stops(settings_for) -> None:  # type: ignore[no-untyped-def]
    settings = settings_for("planner=ssm", "loop.max_steps=4", "codegen.mode=off")
    outcome = run_trial(settings)
    flags = [step.protective_stop for step in outcome.steps]
    assert flags and all(isinstance(f, bool) for f in flags)
    assert outcome.summary.n_protective_stops == sum(flags)
    for step in outcome.steps:
        separation = np.linalg.norm(step.robot_position - step.human_position)
        assert step.protective_distance is not None
        assert step.protective_stop == (separation < step.protective_distance)
        if step.protective_stop:
            np.testing.assert_array_equal(
                step.control, protective_stop_control(step.robot_velocity, U_MAX)
            )
    # The human starts 0.1 m from the robot, inside S_p >= v_h T_r + C = 0.19 m: it stops.
    assert flags[0] is True
    other = run_trial(settings_for("planner=none", "loop.max_steps=1", "codegen.mode=off"))
    assert other.steps[0].protective_stop is None and other.summary.n_protective_stops is None


# ------------------------------------------------------------------ PFL


@pytest.mark.parametrize("seed", range(5))
def test_the_pfl_cap_bounds_every_impact_with_a_human_at_the_bounding_speed(seed: int) -> None:
    """Property: for any robot velocity with ||vR|| <= rho - v_h and any human velocity with
    ||vH|| <= v_h, Omega(vR, vH) <= Omega_max (S5); just above the cap, some impact is not."""
    rng = np.random.default_rng(seed)
    omega_max = rng.uniform(0.1, 1.0)
    e, m_r, m_h = rng.uniform(0.0, 1.0), rng.uniform(0.5, 2.0), rng.uniform(0.2, 1.0)
    rho = omega_max * (1.0 / m_r + 1.0 / m_h) / (e + 1.0)
    v_h = rng.uniform(0.0, rho)
    cap = pfl_speed_cap(omega_max, v_h, e, m_r, m_h)
    assert cap == pytest.approx(rho - v_h)

    def disc(radius: float, n: int) -> np.ndarray:
        angle = rng.uniform(0.0, 2 * np.pi, n)
        r = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
        r[: n // 10] = radius  # the boundary too
        return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=-1)

    robot, human = disc(cap, 4000), disc(v_h, 4000)
    omega = impact_potential(robot, human, e, m_r, m_h)
    assert np.max(omega) <= omega_max * (1 + 1e-12)
    # Tight: a robot 1% over the cap, head-on with a human at v_h, exceeds Omega_max.
    direction = np.array([1.0, 0.0])
    over = impact_potential(1.01 * cap * direction, -v_h * direction, e, m_r, m_h)
    assert over > omega_max


def test_pfl_rejects_plans_over_its_cap() -> None:
    planner = Planner(_settings("planner=pfl").planner)
    names = [n for n in planner.constraint_names if n.startswith("pfl_speed")]
    assert names == [f"pfl_speed[t={t}]" for t in range(1, 5)]


def _max_speed(settings: TrialSettings) -> tuple[float, float | None]:
    """The largest executed robot speed of a short trial, and the planner's cap."""
    outcome = run_trial(settings)
    executed = outcome.trajectory.robot_velocity[:, 1:]
    return float(np.max(np.linalg.norm(executed, axis=-1))), settings.planner.speed_cap


def test_the_executed_robot_speed_never_exceeds_the_pfl_cap(settings_for) -> None:  # type: ignore[no-untyped-def]
    """Closed loop, with a cap that binds (a human speed bound of 0.42 m/s leaves 0.03 m/s of
    the 0.45): the robot, which moves at up to ~0.1 m/s without the cap, never exceeds it."""
    common = ("loop.max_steps=6", "codegen.mode=off")
    capped, cap = _max_speed(settings_for("planner=pfl", "planner.pfl.human_speed=0.42", *common))
    free, _ = _max_speed(settings_for("planner=none", *common))
    assert cap is not None and cap == pytest.approx(0.03)
    assert free > 1.5 * cap  # the cap binds: without it the robot is faster
    # Within the feasibility tolerance of S6.1 (1e-6, here in m/s: the row's form).
    assert capped <= cap + _settings().planner.solver.feasibility_tol


def test_the_nlp_cache_builds_the_baselines_and_ssm_shares_nones_library() -> None:
    from pipeline.tools.nlp_cache import planner_libraries

    overrides = ["codegen.mode=auto", "gp.buffer_sizes=[]"]  # the 100-point buffer only
    paths = {label: lib.path for label, lib in planner_libraries(overrides, ["ssm", "none", "pfl"])}
    assert paths["ssm buffer 100"] == paths["none buffer 100"] != paths["pfl buffer 100"]
    default = [label for label, _ in planner_libraries(overrides)]
    assert default == ["ca buffer 100", "casi_06 buffer 100", "casi_03 buffer 100"]
