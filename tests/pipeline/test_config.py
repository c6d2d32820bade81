"""Every shipped config composes; bad values fail before compute, naming file, key and value."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import pytest

from envs2d.grid import Grid
from envs2d.validation import ConfigError
from pipeline.loop.seeds import trial_seed
from pipeline.settings.config import SETTING_RANGES, SettingsError, build_settings, group_sources
from tests.pipeline.conftest import CONF_DIR, compose_plain

ENVS = sorted(p.stem for p in (CONF_DIR / "env").glob("*.yaml"))
HUMANS = sorted(p.stem for p in (CONF_DIR / "human").glob("*.yaml"))
PLANNERS = sorted(p.stem for p in (CONF_DIR / "planner").glob("*.yaml"))
REPO = CONF_DIR.parent


def test_the_paper_grid_is_shipped() -> None:
    assert {"env1", "env2", "env3", "env4", "env5"} <= set(ENVS)
    assert {"indep", "to_robot", "away_robot"} <= set(HUMANS)
    assert {"ca", "casi_06", "casi_03"} <= set(PLANNERS)


#: Every environment with every behaviour, and every planner once with each behaviour: the
#: groups are independent files (a planner file sets only its own block, or ``reachability``),
#: so the full product (each one a Hydra composition, ~0.3 s) would test nothing more.
COMBINATIONS = sorted(
    {(env, human, "casi_06") for env, human in itertools.product(ENVS, HUMANS)}
    | {("env1", human, planner) for human, planner in itertools.product(HUMANS, PLANNERS)}
)


@pytest.mark.parametrize(("env", "human", "planner"), COMBINATIONS)
def test_every_combination_builds(env: str, human: str, planner: str) -> None:
    settings = build_settings(compose_plain([f"env={env}", f"human={human}", f"planner={planner}"]))
    assert (settings.key.env, settings.key.human, settings.key.planner) == (env, human, planner)


def test_spec_numbers_reach_the_settings() -> None:
    s = build_settings(compose_plain(["planner=casi_03"]))
    assert s.planner.safety == "casi"
    assert s.planner.safety_params.rho == pytest.approx(0.45)  # S5
    assert s.planner_config.omega_max_judged == 0.3
    assert s.planner.robot.control_bound == 0.03  # S6.1
    assert s.planner.reachability.beta == 2.0  # S3
    assert s.world.noise_sigma == 0.05  # S2.4
    assert s.safety.collision_distance == s.world.contact_distance == 0.05  # S8
    assert s.dataset.robot_position == s.planner.robot.start == (0.4, 0.0)  # S2.5
    ca = build_settings(compose_plain(["planner=ca"]))
    assert ca.planner.safety == "ca" and ca.judge.omega_max == 0.3  # S8: CA judged at 0.3


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["planner.omega_max=-0.6"], "planner.omega_max"),
        (["planner=ca", "planner.omega_max_judged=0"], "planner.omega_max_judged"),
        (["trial=30"], "trial"),
        (["trial=-1"], "trial"),
        (["world.noise_sigma=-1"], "noise_sigma"),
        (["robot.horizon=abc"], "robot.horizon"),
        (["gp.max_points=40", "gp.buffer_sizes=[]"], "gp.max_points"),
        (["gp.buffer_sizes=[64,48]"], "gp.buffer_sizes"),
        (["env.obstacle.ix=[2,99]"], "obstacle.ix"),
        (["human=away_robot", "human.terms.2.weight=-2.0"], "terms"),
    ],
)
def test_bad_values_are_named(overrides: list[str], needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        build_settings(compose_plain(overrides))
    assert needle in str(info.value)


def test_error_names_the_file() -> None:
    plain = compose_plain(["planner.omega_max=-1"])
    sources = group_sources({"planner": "casi_06"})
    with pytest.raises(SettingsError, match=r"conf/planner/casi_06\.yaml.*planner\.omega_max.*-1"):
        build_settings(plain, sources)


def test_unknown_key_is_rejected() -> None:
    plain = compose_plain()
    plain["robot"] = {**plain["robot"], "contol_bound": 0.1}
    with pytest.raises(SettingsError, match=r"robot\.contol_bound: unknown key"):
        build_settings(plain)


def test_bad_override_fails_in_the_entry_point(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "pipeline.run", "planner.omega_max=-0.5", f"results_dir={tmp_path}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode != 0
    assert "planner.omega_max" in proc.stderr and "-0.5" in proc.stderr
    assert not any(tmp_path.glob("**/record.json"))


def test_seed_is_stable_and_planner_free() -> None:
    # The scheme is SHA-256 of "seed/env/human/trial", first 8 bytes big-endian (S1.5): the
    # value is pinned so that it cannot change silently between versions or machines.
    assert trial_seed(2021, "env1", "indep", 0) == 10276596428430180292
    seeds = {trial_seed(2021, e, h, t) for e in ENVS for h in HUMANS for t in range(30)}
    assert len(seeds) == len(ENVS) * len(HUMANS) * 30


def test_casi_is_judged_at_its_own_threshold() -> None:
    """S8: a CASI planner's collisions are judged at its own Omega_max."""
    with pytest.raises(SettingsError, match=r"planner\.omega_max_judged"):
        build_settings(compose_plain(["planner=casi_06", "planner.omega_max=0.45"]))


def test_robot_step_must_equal_world_step() -> None:
    """S6.2, S2.4: one planning step is one environment step, or the robot drifts from its model."""
    with pytest.raises(SettingsError, match=r"robot\.dt"):
        build_settings(compose_plain(["robot.dt=0.5"]))


# ---------------------------------------------------------------------------- issue 13: ranges


@pytest.mark.parametrize(
    ("overrides", "key", "value"),
    [
        (["loop.max_steps=-5"], "loop.max_steps", "-5"),
        (["loop.max_steps=0"], "loop.max_steps", "0"),
        (["loop.dataset_steps=0"], "loop.dataset_steps", "0"),
        (["robot.goal_tolerance=0"], "robot.goal_tolerance", "0.0"),
        (["robot.control_bound=-0.03"], "robot.control_bound", "-0.03"),
        (["robot.horizon=0"], "robot.horizon", "0"),
        (["world.qp.step=0"], "world.qp.step", "0.0"),
        (["world.substeps_per_step=0"], "world.substeps_per_step", "0"),
        (["safety.restitution=1.5"], "safety.restitution", "1.5"),
        (["gp.initial_lengthscale=0"], "gp.initial_lengthscale", "0.0"),
        (["solver.feasibility_tol=0"], "solver.feasibility_tol", "0.0"),
        (["solver.ipopt.max_iter=-1"], "solver.ipopt.max_iter", "-1"),
        (["reachability.l_mu=[0.05,-1]"], "reachability.l_mu[1]", "-1.0"),
        (["results_dir="], "results_dir", "''"),
        (["planner.name=/some/absolute/path"], "planner.name", "'/some/absolute/path'"),
        (["human.name=../../../escaped"], "human.name", "'../../../escaped'"),
        (["env.name=env/1"], "env.name", "'env/1'"),
        (["experiment_name=.."], "experiment_name", "'..'"),
        (["loop.dataset_starts=[[0.3,0.3]]"], "loop.dataset_starts[0]", "[0.3, 0.3]"),
        (["loop.dataset_starts=[[0.3,0.9]]"], "loop.dataset_starts[0]", "[0.3, 0.9]"),
        (["robot.start=[0.9,0.0]"], "robot.start", "[0.9, 0.0]"),
        (["robot.goal=[0.2,-0.5]"], "robot.goal", "[0.2, -0.5]"),
        (["robot.position_bounds=[0.6,-0.1]"], "robot.position_bounds", "[0.6, -0.1]"),
    ],
)
def test_out_of_range_values_are_refused_with_file_key_and_value(
    overrides: list[str], key: str, value: str
) -> None:
    sources = group_sources({g: "x" for g in ("env", "human", "planner", "loop", "robot")})
    with pytest.raises(SettingsError) as info:
        build_settings(compose_plain(overrides), sources)
    message = str(info.value)
    assert "\n" not in message
    assert f": {key}: " in message and f"(got {value})" in message, message
    group = key.split(".")[0]
    if group in ("env", "human", "planner", "loop", "robot"):
        assert message.startswith(f"conf/{group}/x.yaml"), message


def test_robot_may_start_and_aim_inside_the_obstacle() -> None:
    """The robot ignores obstacles (S2.4 kinematic body, no obstacle constraint in S6.1)."""
    settings = build_settings(compose_plain(["robot.start=[0.2,0.3]", "robot.goal=[0.3,0.25]"]))
    box = settings.environment.obstacle_box(Grid(settings.world.grid))
    assert box.contains(settings.planner.robot.start) and box.contains(settings.planner.robot.goal)


def _numeric_leaves(node: object, prefix: str = "") -> list[str]:
    if isinstance(node, dict):
        return [k for name, v in node.items() for k in _numeric_leaves(v, f"{prefix}.{name}")]
    if isinstance(node, list):
        return [k for v in node for k in _numeric_leaves(v, prefix)]
    if isinstance(node, int | float) and not isinstance(node, bool):
        return [prefix.lstrip(".")]
    return []


def test_every_numeric_setting_has_a_range() -> None:
    """A numeric setting added without a range fails here
    (pipeline.settings.config.SETTING_RANGES)."""
    plain = compose_plain()
    checked_elsewhere = {"seed", "trial", "n_trials"}  # build_settings checks them itself
    groups = [g for g in plain if isinstance(plain[g], dict) and g not in ("env", "human")]
    leaves = {k for g in groups for k in _numeric_leaves(plain[g], g)}
    missing = sorted(leaves - set(SETTING_RANGES) - checked_elsewhere)
    assert missing == []


# ------------------------------------------------------ issue 17: guard rails for extending


def test_a_config_files_name_must_be_its_file_name() -> None:
    """``conf/human/calm.yaml`` copied from to_robot.yaml with ``name: to_robot`` is refused."""
    plain = compose_plain(["human=to_robot"])
    sources = group_sources({"human": "calm"})
    with pytest.raises(SettingsError) as info:
        build_settings(plain, sources)
    message = str(info.value)
    assert message.startswith("conf/human/calm.yaml (or a command-line override): human.name: ")
    assert "must equal the file name 'calm'" in message and "(got 'to_robot')" in message
    # The shipped files all agree with their names.
    build_settings(compose_plain(["human=to_robot"]), group_sources({"human": "to_robot"}))


def test_an_unknown_key_of_a_block_suggests_the_closest_key() -> None:
    plain = compose_plain()
    plain["loop"] = {**plain["loop"], "max_step": 5}
    with pytest.raises(
        SettingsError, match=r"loop\.max_step: unknown key \(did you mean 'max_steps'\?"
    ):
        build_settings(plain)


def test_a_trial_out_of_range_names_n_trials() -> None:
    with pytest.raises(
        SettingsError, match=r"trial: expected an integer in 0\.\.29, .*n_trials = 30"
    ):
        build_settings(compose_plain(["trial=30"]))
