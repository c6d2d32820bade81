"""Every default once: the YAML in conf/ and the code's defaults cannot drift apart (issue 18).

A trial runs on the YAML in ``conf/`` (its resolved config is its record's ``config``). The
parameter dataclasses carry the same numbers as their defaults, for code that builds settings
without Hydra (envs2d used alone, the tests). These tests compose ``conf/config.yaml`` with every
group's default option, build the settings, and require every block to equal its dataclass built
from defaults, field by field and of the same type; a difference fails naming the field, the
config's value and the code's. Values written once in code only (fields no config file sets) are
compared too, through the built settings.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any

import analysis.safety
from envs2d.dataset import DatasetParams
from envs2d.files import load_robot_start, load_world_file
from envs2d.render import RenderParams
from envs2d.world import WorldParams
from pipeline.method.codegen import CodegenOptions
from pipeline.method.planner import PlannerSpec, RobotParams
from pipeline.method.safety import SafetyParams
from pipeline.settings.compose import compose_config
from pipeline.settings.config import (
    DEFAULT_EXPERIMENT,
    DEFAULT_N_TRIALS,
    GPParams,
    LoopParams,
    SafetyConfig,
    TrialSettings,
    build_settings,
    default_results_dir,
)
from pipeline.settings.fidelity import BOOLEAN_SWITCHES, CHOICES, FidelityParams
from tests.pipeline.conftest import CONF_DIR, compose_plain

#: Code defaults that differ from the YAML's by design, and why (compared nowhere else).
BY_DESIGN = {
    # A planner built in code (a library call, a test) interprets its NLP, needing no compiler;
    # a run compiles and caches it (conf/codegen: auto, or $CASI_NLP_CODEGEN).
    "codegen.mode",
    # conf/codegen: $CASI_NLP_CACHE if set; None in both otherwise.
    "codegen.cache_dir",
}


def same(a: Any, b: Any) -> bool:
    """Equal and of the same type, containers item by item (``1`` is not ``1.0`` here)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return bool(a == b)


def differences(built: Any, default: Any, path: str) -> list[str]:
    """Fields of two instances of one dataclass that differ, by dotted path, recursively."""
    if dataclasses.is_dataclass(built) and type(built) is type(default):
        return [
            line
            for f in dataclasses.fields(built)
            for line in differences(
                getattr(built, f.name), getattr(default, f.name), path + "." + f.name
            )
        ]
    if same(built, default):
        return []
    return [f"{path}: the config's {built!r}, the code's {default!r}"]


def code_defaults(settings: TrialSettings) -> dict[str, tuple[Any, Any]]:
    """Block -> (the settings built from the config, the same block from code defaults).

    The planner's spec is compared whole (robot, reachability, solver, GP buffer, forms, and the
    impact model of :class:`SafetyParams`); only its safety kind and Omega_max, which the planner
    file chooses, are taken from the settings.
    """
    spec = PlannerSpec(
        safety=settings.planner.safety,
        safety_params=SafetyParams(omega_max=settings.planner.safety_params.omega_max),
    )
    return {
        "world": (settings.world, WorldParams()),
        "dataset": (settings.dataset, DatasetParams()),
        "planner": (settings.planner, spec),
        "gp": (settings.gp, GPParams()),
        "loop": (settings.loop, LoopParams()),
        "safety": (settings.safety, SafetyConfig()),
        "fidelity": (settings.fidelity, FidelityParams()),
        "codegen": (settings.codegen, CodegenOptions()),
    }


def drift(plain: dict[str, Any]) -> list[str]:
    """Every field where the settings built from ``plain`` differ from the code's defaults."""
    settings = build_settings(plain)
    return [
        line
        for block, (built, default) in code_defaults(settings).items()
        for line in differences(built, default, block)
        if line.split(":", 1)[0] not in BY_DESIGN
    ]


def test_the_yaml_defaults_are_the_codes_defaults() -> None:
    assert drift(compose_plain()) == []


def test_a_yaml_default_that_differs_from_the_codes_fails() -> None:
    """The drift test can fail: one number changed in the config is named in every block that
    holds it (the world, the impact model it is interpolated into, the planner's spec)."""
    found = drift(compose_plain(["world.human_mass=0.6"]))
    assert found == [
        "world.human_mass: the config's 0.6, the code's 0.5",
        "planner.safety_params.human_mass: the config's 0.6, the code's 0.5",
        "safety.human_mass: the config's 0.6, the code's 0.5",
    ]
    (line,) = drift(compose_plain(["solver.ipopt.max_iter=3000"]))
    assert line.startswith("planner.solver.ipopt: the config's {") and "'max_iter': 3000" in line
    # A value of another type is a difference too (IPOPT's options are typed).
    assert drift(compose_plain(["solver.ipopt.max_iter=2000.0"]))


def test_an_edited_yaml_file_fails(tmp_path: Path) -> None:
    """An edit of a file in a copy of conf/ (not an override) is caught the same way."""
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    world = conf / "world" / "default.yaml"
    text = world.read_text()
    assert "noise_sigma: 0.05 " in text
    world.write_text(text.replace("noise_sigma: 0.05 ", "noise_sigma: 0.04 "))
    found = drift(compose_config(conf_dir=conf))
    assert found == ["world.noise_sigma: the config's 0.04, the code's 0.05"]
    assert load_world_file(world).noise_sigma == 0.04  # what the render command then draws


def test_the_original_profile_changes_only_its_switches() -> None:
    """conf/fidelity/original.yaml repeats the numbers of the corrected profile; they are the
    code's, and every switch is the original's value."""
    settings = build_settings(compose_plain(["fidelity=original"]))
    switches: dict[str, Any] = {k: pair[1] for k, pair in CHOICES.items()}
    switches.update({k: not value for k, value in BOOLEAN_SWITCHES.items()})
    expected = dataclasses.replace(FidelityParams(), name="original", **switches)
    assert differences(settings.fidelity, expected, "fidelity") == []


def test_the_top_level_defaults_are_the_yamls() -> None:
    plain = compose_plain()
    assert plain["experiment_name"] == DEFAULT_EXPERIMENT
    assert plain["n_trials"] == DEFAULT_N_TRIALS
    assert plain["results_dir"] == default_results_dir(DEFAULT_EXPERIMENT) == "results/single"
    named = compose_plain(["experiment_name=smoke"])
    assert named["results_dir"] == default_results_dir("smoke")
    # A config that leaves them out gets the same (results_dir was "results" in the code).
    del plain["results_dir"], plain["n_trials"], plain["experiment_name"]
    settings = build_settings(plain)
    assert settings.results_dir == Path("results/single")
    assert settings.experiment == "single"


def test_the_analysis_judges_with_the_yamls_safety_numbers() -> None:
    """analysis/ may not import the pipeline, so it keeps its own fallbacks; they are these."""
    safety = compose_plain()["safety"]
    assert analysis.safety.DEFAULTS == {k: safety[k] for k in analysis.safety.DEFAULTS}
    thresholds = tuple(
        compose_plain([f"planner={name}"])["planner"]["omega_max"]
        for name in ("casi_06", "casi_03")
    )
    assert analysis.safety.REFERENCE_THRESHOLDS == thresholds


def test_the_render_command_reads_the_yaml() -> None:
    """envs2d cannot import the pipeline: it reads the same files itself (envs2d.files)."""
    plain = compose_plain()
    assert load_world_file(CONF_DIR / "world" / "default.yaml") == WorldParams()
    start = load_robot_start(CONF_DIR / "robot" / "default.yaml")
    assert start == tuple(plain["robot"]["start"]) == RobotParams().start
    assert RenderParams().robot_position == start
