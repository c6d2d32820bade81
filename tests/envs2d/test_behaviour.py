"""Behaviours as weighted cost terms and their validation (S1.3, S9)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from envs2d.behaviour import BehaviourError, HumanBehaviour, TermKind, load_behaviour
from envs2d.environment import Environment
from envs2d.files import load_behaviour_file
from envs2d.human_qp import dynamics_matrices
from envs2d.world import World, WorldParams

SOURCE = "conf/human/bad.yaml"
VALID: dict[str, Any] = {
    "name": "to_robot",
    "label": "H-To-R",
    "terms": [
        {"kind": "tracking", "weight": 1.0},
        {"kind": "control_effort", "weight": 1.0e-4},
        {"kind": "robot_distance", "weight": 0.3},
    ],
}


def test_configs_of_s1_3(behaviours: dict[str, HumanBehaviour]) -> None:
    expected = {
        "indep": ("H-Indep-R", 1.0, 1e-4, 0.0),
        "to_robot": ("H-To-R", 1.0, 1e-4, 0.3),
        "away_robot": ("H-Away-R", 1.0, 1e-4, -0.1),
    }
    for name, (label, tracking, control, robot) in expected.items():
        behaviour = behaviours[name]
        weights = behaviour.weights()
        assert behaviour.name == name
        assert behaviour.label == label
        assert (weights.tracking, weights.control_effort, weights.robot_distance) == (
            tracking,
            control,
            robot,
        )
        assert weights.velocity_damping == 0.0


def _load_with(edit: Any) -> BehaviourError:
    mapping = copy.deepcopy(VALID)
    edit(mapping)
    with pytest.raises(BehaviourError) as info:
        load_behaviour(mapping, SOURCE)
    assert isinstance(info.value, ValueError)
    assert str(info.value).startswith(f"{SOURCE}: ")
    return info.value


def _set(path: str, value: Any) -> Any:
    def edit(mapping: dict[str, Any]) -> None:
        *head, last = path.split("/")
        target: Any = mapping
        for key in head:
            target = target[int(key)] if key.isdigit() else target[key]
        if value is KeyError:
            del target[last]
        else:
            target[last] = value

    return edit


@pytest.mark.parametrize(
    ("path", "value", "key", "reason"),
    [
        ("terms/2/kind", "keep_clear", "terms[2].kind", "unknown term kind"),
        ("terms/2/weight", KeyError, "terms[2].weight", "missing"),
        ("terms/2/weight", "0.3", "terms[2].weight", "expected a number"),
        ("terms/2/weight", True, "terms[2].weight", "expected a number"),
        ("terms/2/weight", float("nan"), "terms[2].weight", "finite"),
        ("terms/2/weight", float("inf"), "terms[2].weight", "finite"),
        ("terms/2/scale", 2.0, "terms[2].scale", "unknown key"),
        ("terms/1/weight", -1e-4, "terms[1].weight", ">= 0"),
        ("speed", 2.0, "speed", "unknown key"),
        ("label", KeyError, "label", "missing"),
        ("terms", [], "terms", "non-empty list"),
    ],
)
def test_each_error_names_file_key_value(path: str, value: Any, key: str, reason: str) -> None:
    error = _load_with(_set(path, value))
    assert error.key == key
    assert f": {key}: " in str(error)
    assert reason in str(error)
    if value is not KeyError:
        assert repr(value) in str(error)


def test_repulsion_at_or_above_tracking_is_not_strictly_convex() -> None:
    error = _load_with(_set("terms/2/weight", -1.0))
    assert error.key == "terms"
    assert "strictly convex" in str(error)
    # The offending terms are named with their key paths and values.
    assert "'terms[0].weight': 1.0" in str(error)
    assert "'terms[2].weight': -1.0" in str(error)
    _load_with(_set("terms/2/weight", -1.5))


def test_missing_control_effort_is_rejected() -> None:
    def drop_control(mapping: dict[str, Any]) -> None:
        del mapping["terms"][1]

    error = _load_with(drop_control)
    assert "control_effort" in str(error)


def _reduced_hessian(weights: tuple[float, float, float], horizon: int) -> np.ndarray:
    position, velocity, control = weights
    g, h = dynamics_matrices(horizon, 0.1, 0.5)
    return position * g.T @ g + velocity * h.T @ h + control * np.eye(horizon)


@pytest.mark.parametrize(
    "weights", [(1.0, 0.0, 1e-4), (0.9, 0.0, 1e-4), (1e-3, 0.0, 1e-6), (0.5, 2.0, 1e-4)]
)
def test_accepted_weights_give_positive_definite_hessian(weights: tuple) -> None:
    for horizon in (15, 40, 120):
        assert np.linalg.eigvalsh(_reduced_hessian(weights, horizon)).min() > 0.0


def test_net_repulsion_is_indefinite_on_long_horizons() -> None:
    # Why the loader needs tracking + robot_distance > 0 for every horizon (module docstring).
    eigenvalues = np.linalg.eigvalsh(_reduced_hessian((-1e-3, 0.0, 1e-4), 60))
    assert eigenvalues.min() < 0.0


def test_new_behaviour_file_runs_without_code_change(
    tmp_path: Path, environments: dict[str, Environment]
) -> None:
    spec = {
        "name": "lazy_follower",
        "label": "H-Lazy",
        "description": "Tracks loosely, moves slowly, mildly drawn to the robot.",
        "terms": [
            {"kind": "tracking", "weight": 0.5},
            {"kind": "control_effort", "weight": 1e-3},
            {"kind": "robot_distance", "weight": 0.05},
            {"kind": "velocity_damping", "weight": 0.2},
        ],
    }
    path = tmp_path / "lazy_follower.yaml"
    path.write_text(yaml.safe_dump(spec))
    behaviour = load_behaviour_file(path)
    assert [term.kind for term in behaviour.terms] == [
        TermKind.TRACKING,
        TermKind.CONTROL_EFFORT,
        TermKind.ROBOT_DISTANCE,
        TermKind.VELOCITY_DAMPING,
    ]
    world = World(environments["env1"], behaviour, np.random.default_rng(3), WorldParams())
    world.reset((0.3, 0.0), (0.0, 0.0), (0.4, 0.0), (0.0, 0.0))
    trajectory = world.step((0.0, 0.0))
    assert np.all(np.isfinite(trajectory.human_position))
    assert np.linalg.norm(trajectory.human_position[-1] - trajectory.human_position[0]) > 0.0


def test_bad_file_error_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "typo.yaml"
    path.write_text("name: typo\nlabel: T\nterms:\n  - {kind: trackng, weight: 1.0}\n")
    with pytest.raises(BehaviourError, match=r"typo\.yaml: terms\[0\]\.kind: unknown term kind"):
        load_behaviour_file(path)


def test_a_typo_inside_a_term_is_named_as_an_unknown_key(tmp_path: Path) -> None:
    """Issue 17: ``weigth:`` is an unknown key (with the closest key), not a missing ``weight``."""
    path = tmp_path / "typo.yaml"
    path.write_text("name: typo\nlabel: T\nterms:\n  - {kind: tracking, weigth: 1.0}\n")
    with pytest.raises(BehaviourError) as info:
        load_behaviour_file(path)
    message = str(info.value)
    assert message.startswith(f"{path}: terms[0].weigth: unknown key (did you mean 'weight'?")
    assert "missing" not in message and "(got 1.0)" in message


def test_a_name_that_is_not_the_file_name_is_refused(tmp_path: Path) -> None:
    """A copied file that kept the old ``name:`` would write into the old behaviour's folder."""
    path = tmp_path / "calm.yaml"
    path.write_text(yaml.safe_dump({**VALID, "name": "to_robot"}))
    with pytest.raises(BehaviourError) as info:
        load_behaviour_file(path)
    assert str(info.value) == (
        f"{path}: name: must equal the file name 'calm': the name chooses the records' folder; "
        "write name: calm (got 'to_robot')"
    )
