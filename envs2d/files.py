"""Reading environment, behaviour and world YAML files (for the render command and the tests).

The experiment itself never reads these files here: its config layer composes them and hands
plain mappings to :func:`envs2d.environment.load_environment`,
:func:`envs2d.behaviour.load_behaviour` and :func:`envs2d.validation.read_dataclass`. The world's
numbers are read from the same file, ``conf/world/default.yaml``, by both, with the same checks
(:data:`WORLD_RANGES`), so the render command draws the world a trial runs in.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from envs2d.behaviour import BehaviourError, HumanBehaviour, load_behaviour
from envs2d.environment import Environment, load_environment
from envs2d.validation import (
    ANY_FINITE,
    AT_LEAST_ONE,
    AT_LEAST_TWO,
    NON_NEGATIVE,
    POSITIVE,
    Checker,
    ConfigError,
    Range,
    range_checker,
    read_dataclass,
)
from envs2d.world import WorldParams

REPO_ROOT = Path(__file__).resolve().parent.parent
"""The repository holding this package (``conf/`` lives beside it)."""
CONF_DIR = REPO_ROOT / "conf"
"""The default config directory."""

#: The range of every number of the world's file, by its dotted key from the top of the config
#: (``world.noise_sigma``); part of ``pipeline.settings.config.SETTING_RANGES``.
WORLD_RANGES: dict[str, Range] = {
    "world.grid.n_cells": AT_LEAST_TWO,
    "world.grid.first_centre": ANY_FINITE,
    "world.grid.last_centre": ANY_FINITE,
    "world.mdp.step_reward": ANY_FINITE,
    "world.mdp.goal_bonus": ANY_FINITE,
    "world.mdp.obstacle_penalty": ANY_FINITE,
    "world.mdp.tolerance": POSITIVE,
    "world.mdp.max_sweeps": AT_LEAST_ONE,
    "world.reference.seconds_per_cell": POSITIVE,
    "world.reference.min_cells": AT_LEAST_ONE,
    "world.qp.step": POSITIVE,
    "world.qp.min_horizon": AT_LEAST_ONE,
    "world.qp.applied_duration": POSITIVE,
    "world.human_mass": POSITIVE,
    "world.human_radius": POSITIVE,
    "world.contact_distance": POSITIVE,
    "world.noise_sigma": NON_NEGATIVE,
    "world.substep": POSITIVE,
    "world.substeps_per_step": AT_LEAST_ONE,
    "world.wall_thickness": POSITIVE,
    "world.collision_slop": NON_NEGATIVE,
    "world.solver_iterations": AT_LEAST_ONE,
    "world.max_projection_passes": NON_NEGATIVE,
}


class YamlSyntaxError(ValueError):
    """A YAML file does not parse; the message is one line: ``FILE:LINE:COLUMN: problem``."""


def yaml_error_line(error: yaml.YAMLError) -> str:
    """``conf/human/x.yaml:5:5: YAML syntax error: expected ',' or '}', but got '{' (...)``.

    One line instead of PyYAML's multi-line text (and Hydra's traceback around it): the file
    (relative to the working directory when it lies below it), the 1-based line and column of
    the problem, the problem and what the parser was doing.
    """
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    context = getattr(error, "context", None)
    # A tag that would construct an object parses, but is refused: not a syntax error.
    kind = (
        "YAML tag refused"
        if isinstance(error, yaml.constructor.ConstructorError)
        else ("YAML syntax error")
    )
    if mark is None:
        return f"{kind}: {problem}"
    name = Path(mark.name)
    try:
        name = name.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        pass
    where = f"{name}:{mark.line + 1}:{mark.column + 1}"
    return f"{where}: {kind}: {problem}" + (f" ({context})" if context else "")


def read_yaml(path: str | Path) -> Any:
    """Return the parsed content of the YAML file at ``path``.

    Raises
    ------
    YamlSyntaxError
        The file does not parse (one line naming file, line and column).
    """
    with Path(path).open(encoding="utf-8") as stream:
        try:
            return yaml.safe_load(stream)
        except yaml.YAMLError as error:
            raise YamlSyntaxError(yaml_error_line(error)) from None


def load_environment_file(path: str | Path) -> Environment:
    """Read and validate an environment file such as ``conf/env/env1.yaml`` (S1.2)."""
    return load_environment(read_yaml(path), str(path))


def load_behaviour_file(path: str | Path) -> HumanBehaviour:
    """Read and validate a behaviour file such as ``conf/human/indep.yaml`` (S1.3).

    Raises
    ------
    BehaviourError
        Also when the behaviour's ``name`` is not the file's name (the name chooses the records'
        folder, so a copied file must be renamed inside too).
    """
    behaviour = load_behaviour(read_yaml(path), str(path))
    stem = Path(path).stem
    if behaviour.name != stem:
        raise BehaviourError(
            str(path),
            "name",
            behaviour.name,
            f"must equal the file name {stem!r}: the name chooses the records' folder; "
            f"write name: {stem}",
        )
    return behaviour


def load_world_file(path: str | Path) -> WorldParams:
    """Read and validate the world's file ``conf/world/default.yaml`` (S1.1, S2).

    The keys a fidelity switch sets (``solid_obstacles``, ``qp_box_margin``, ``qp_obstacle``,
    ``track_plan_on_contact``) are not in the file; they keep their defaults, those of the
    corrected profile (docs/fidelity.md).

    Raises
    ------
    ConfigError
        A key, type or range error, named as a trial's settings name it (``world.noise_sigma``).
    """
    check = range_checker(WORLD_RANGES)
    return read_dataclass(WorldParams, read_yaml(path), str(path), "world", ConfigError, check)


def load_robot_start(path: str | Path) -> tuple[float, float]:
    """The robot's start position ``pR0`` (S2.5) from its file ``conf/robot/default.yaml``.

    Only ``start`` is read (the world knows no robot beyond where it stands); the other keys are
    the planner's, checked by the trial's settings.
    """
    checker = Checker(str(path), ConfigError)
    robot = checker.mapping(read_yaml(path), "robot")
    if "start" not in robot:
        raise checker.fail("robot.start", None, "missing required key")
    return checker.real_pair(robot["start"], "robot.start")
