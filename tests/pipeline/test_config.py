"""Every shipped config composes; bad values fail before compute, naming file, key and value."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import pytest

from envs2d.validation import ConfigError
from pipeline.config import SettingsError, build_settings, group_sources
from pipeline.seeds import trial_seed
from tests.pipeline.conftest import CONF_DIR, compose_plain

ENVS = sorted(p.stem for p in (CONF_DIR / "env").glob("*.yaml"))
HUMANS = sorted(p.stem for p in (CONF_DIR / "human").glob("*.yaml"))
PLANNERS = sorted(p.stem for p in (CONF_DIR / "planner").glob("*.yaml"))
REPO = CONF_DIR.parent


def test_the_paper_grid_is_shipped() -> None:
    assert {"env1", "env2", "env3", "env4", "env5"} <= set(ENVS)
    assert {"indep", "to_robot", "away_robot"} <= set(HUMANS)
    assert {"ca", "casi_06", "casi_03"} <= set(PLANNERS)


@pytest.mark.parametrize(
    ("env", "human", "planner"), list(itertools.product(ENVS, HUMANS, PLANNERS))
)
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
