"""What makes a record trustworthy: its summary follows from its steps and trajectory, its
config hash, its pairing with the other planners of its trial (S1.5, S8).

Pure functions of the typed records (:mod:`records.schema`), plus :func:`check_trial`, which
reads one trial's files: it is the rule a resumed sweep uses to call a trial done.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from records.codec import RecordError
from records.files import read_record, read_trajectory
from records.layout import RECORD_FILE, TRAJECTORY_FILE
from records.schema import (
    PLAN_FEASIBLE,
    STATUS_FAILED,
    Step,
    Summary,
    Trajectory,
    TrialKey,
    TrialRecord,
)

BOOKKEEPING_KEYS = frozenset(
    {"results_dir", "experiment_name", "hydra", "workers", "progress", "n_trials", "codegen"}
)
"""Top-level config keys that do not change what a trial computes (where it is written, how it
is launched, how many trials the grid has, how the planner's NLP is evaluated): left out of the
config hash."""

RELATIVE_TOLERANCE = 1e-9
"""Summary means recomputed from the steps must agree to this relative tolerance."""


# ---------------------------------------------------------------------------- configs


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def canonical_json(value: Any) -> str:
    """The canonical JSON text of a config or part of one: sorted keys, separators ``,`` and
    ``:``, numpy values as their Python equivalents. What :func:`config_hash` hashes, what
    :func:`common_config` compares and what the compact form writes (:mod:`records.compact`)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=_json_default)


def config_hash(config: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a resolved config, :data:`BOOKKEEPING_KEYS` left out."""
    relevant = {k: v for k, v in config.items() if k not in BOOKKEEPING_KEYS}
    return hashlib.sha256(canonical_json(relevant).encode()).hexdigest()


def flatten(config: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a.b.c": value}`` of a nested mapping (lists are values)."""
    if isinstance(config, Mapping):
        out: dict[str, Any] = {}
        for name, value in config.items():
            out.update(flatten(value, f"{prefix}.{name}" if prefix else str(name)))
        return out
    return {prefix: config}


def common_config(configs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The top-level entries that every config has, with equal values (sorted by key).

    Parameters
    ----------
    configs : sequence of Mapping
        Resolved configs (at least one).

    Returns
    -------
    dict
        Key -> value.
    """
    first = configs[0]
    return {
        key: first[key]
        for key in sorted(first)
        if all(
            key in c and canonical_json(c[key]) == canonical_json(first[key]) for c in configs[1:]
        )
    }


_ABSENT = object()


def config_differences(
    a: Mapping[str, Any], b: Mapping[str, Any], ignore: Iterable[str] = ()
) -> list[tuple[str, Any, Any]]:
    """The dotted keys whose values differ between two configs.

    Parameters
    ----------
    a, b : Mapping
        Two resolved configs.
    ignore : iterable of str
        Key names skipped wherever they are the first or the last part of a dotted key.

    Returns
    -------
    list of (str, Any, Any)
        ``(key, value in a, value in b)`` sorted by key; a key present on one side only has
        :data:`ABSENT` on the other.
    """
    skip = frozenset(ignore)
    flat_a, flat_b = flatten(a), flatten(b)
    out = []
    for key in sorted(set(flat_a) | set(flat_b)):
        parts = key.split(".")
        if parts[0] in skip or parts[-1] in skip:
            continue
        va, vb = flat_a.get(key, _ABSENT), flat_b.get(key, _ABSENT)
        if va != vb:
            out.append((key, va, vb))
    return out


ABSENT = _ABSENT
"""Marks a key present in only one of the configs compared by :func:`config_differences`."""


def describe_differences(differences: Sequence[tuple[str, Any, Any]], limit: int = 8) -> str:
    """``key (old -> new), ...`` of :func:`config_differences`, at most ``limit`` keys."""

    def show(value: Any) -> str:
        return "absent" if value is _ABSENT else json.dumps(value, default=str)

    parts = [f"{key} ({show(old)} -> {show(new)})" for key, old, new in differences[:limit]]
    if len(differences) > limit:
        parts.append(f"... {len(differences) - limit} more")
    return ", ".join(parts)


# ---------------------------------------------------------------------------- summary


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if values else math.nan


def summarise(
    steps: Sequence[Step],
    n_itr: int,
    reached_goal: bool,
    n_initial: int,
    min_distance: float,
    wall_time_s: float,
) -> Summary:
    """The per-trial metrics of S8 from the steps (the definition of every summary field).

    Parameters
    ----------
    steps : sequence of Step
        The trial's steps.
    n_itr : int
        #Itr (S7.3).
    reached_goal : bool
        Whether the robot reached its goal.
    n_initial : int
        Pairs in the initial dataset.
    min_distance : float
        Smallest robot-human distance over every judged sub-step (:func:`min_distance`).
    wall_time_s : float
        Wall time of the trial.
    """
    collisions = [s.collision for s in steps if s.collision is not None]
    n_safe = sum(1 for c in collisions if c.safe)
    monitored = [s.protective_stop for s in steps if s.protective_stop is not None]
    return Summary(
        n_itr=int(n_itr),
        reached_goal=bool(reached_goal),
        n_collisions=len(collisions),
        n_safe_collisions=n_safe,
        n_unsafe_collisions=len(collisions) - n_safe,
        plan_time_mean=_mean([s.plan_time for s in steps]),
        feasible_share=_mean([float(s.plan_status == PLAN_FEASIBLE) for s in steps]),
        min_distance=float(min_distance),
        containment_position_rate=_mean([float(s.contained_position) for s in steps]),
        containment_velocity_rate=_mean([float(s.contained_velocity) for s in steps]),
        n_initial=int(n_initial),
        wall_time_s=float(wall_time_s),
        n_protective_stops=sum(monitored) if monitored else None,
    )


def min_distance(trajectory: Trajectory) -> float:
    """Smallest robot-human distance over every judged sub-step (1..S, S8); NaN without steps."""
    if trajectory.n_steps == 0:
        return math.nan
    offset = trajectory.robot_position[:, 1:] - trajectory.human_position[:, 1:]
    return float(np.linalg.norm(offset, axis=-1).min())


def iterations_mean(steps: Sequence[Step]) -> float | None:
    """Mean IPOPT iterations per solve of a trial's steps (``trials.csv``'s ``iterations_mean``,
    the load-independent twin of PlanTime); None for a trial without a solve."""
    if not steps:
        return None
    return float(np.mean([step.iterations for step in steps]))


def _differ(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) != math.isnan(b)
    return not math.isclose(a, b, rel_tol=RELATIVE_TOLERANCE, abs_tol=0.0)


def _config_int(config: Mapping[str, Any], block: str, key: str) -> int | None:
    value = config.get(block, {}).get(key) if isinstance(config.get(block), Mapping) else None
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _config_number(config: Mapping[str, Any], block: str, key: str) -> float | None:
    node = config.get(block)
    value = node.get(key) if isinstance(node, Mapping) else None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return None
    return float(value)


def _config_point(config: Mapping[str, Any], block: str, key: str) -> np.ndarray | None:
    node = config.get(block)
    value = node.get(key) if isinstance(node, Mapping) else None
    if not (isinstance(value, list | tuple) and len(value) == 2):
        return None
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        return None
    return np.asarray(value, dtype=float)


def own_config_problems(record: TrialRecord, trajectory: Trajectory | None = None) -> list[str]:
    """Where an ok record contradicts its own config: ``omega_max_judged`` is not the config's
    ``planner.omega_max_judged``, a step starts inside the goal tolerance (the trial ends
    there, S7.2a), or ``summary.reached_goal`` disagrees with the robot's final distance to
    ``robot.goal`` against ``robot.goal_tolerance`` (the end of ``trajectory.npz``; checked only
    when the trajectory is given). Empty if consistent.

    Parameters
    ----------
    record : TrialRecord
        An ok record (a failed one has nothing to check).
    trajectory : Trajectory, optional
        Its ``trajectory.npz``.

    Returns
    -------
    list of str
        One line per problem, naming the field and both values.
    """
    summary = record.summary
    if not record.ok or summary is None:
        return []
    out = []
    judged = _config_number(record.config, "planner", "omega_max_judged")
    if judged is not None and not (
        math.isfinite(record.omega_max_judged)
        and math.isclose(record.omega_max_judged, judged, rel_tol=RELATIVE_TOLERANCE)
    ):
        out.append(
            f"omega_max_judged is {record.omega_max_judged} but its config's "
            f"planner.omega_max_judged is {judged}"
        )
    goal = _config_point(record.config, "robot", "goal")
    tolerance = _config_number(record.config, "robot", "goal_tolerance")
    if goal is None or tolerance is None:
        return out
    for step in record.steps:
        distance = float(np.linalg.norm(step.robot_position - goal))
        if distance < tolerance:
            out.append(
                f"steps[{step.i}] starts {distance:.6g} m from robot.goal, inside "
                f"robot.goal_tolerance = {tolerance:g}: the trial ends there (S7.2a)"
            )
            break
    if trajectory is not None and trajectory.n_steps > 0:
        final = float(np.linalg.norm(trajectory.robot_position[-1, -1] - goal))
        if summary.reached_goal != (final < tolerance):
            out.append(
                f"summary.reached_goal is {str(summary.reached_goal).lower()} but the robot ends "
                f"{final:.6g} m from robot.goal ({TRAJECTORY_FILE}), robot.goal_tolerance = "
                f"{tolerance:g}"
            )
    return out


def record_problems(record: TrialRecord, trajectory: Trajectory | None = None) -> list[str]:
    """Why an ok record cannot be trusted: its summary does not follow from its steps (and its
    trajectory, if given), or its steps disagree with its config. Empty if consistent.

    Parameters
    ----------
    record : TrialRecord
        An ok record (a failed one has nothing to check).
    trajectory : Trajectory, optional
        Its ``trajectory.npz``.

    Returns
    -------
    list of str
        One line per problem, naming the field.
    """
    summary, gp = record.summary, record.gp
    if not record.ok or summary is None or gp is None:
        return []
    out = []
    steps = record.steps
    if summary.n_itr != len(steps):
        out.append(f"summary.n_itr is {summary.n_itr} but the record has {len(steps)} steps")
    for index, step in enumerate(steps):
        if step.i != index:
            out.append(f"steps[{index}].i is {step.i}")
            break
    max_steps = _config_int(record.config, "loop", "max_steps")
    if not summary.reached_goal and max_steps is not None and summary.n_itr != max_steps:
        out.append(f"summary.n_itr is {summary.n_itr}, not loop.max_steps = {max_steps}")
    horizon = _config_int(record.config, "robot", "horizon")
    if horizon is not None and record.horizon not in (None, horizon):
        out.append(f"the plans have {record.horizon} points, not robot.horizon = {horizon}")
    for index, step in enumerate(steps):
        c = step.collision
        if c is not None and c.safe != (c.max_impact_potential <= record.omega_max_judged):
            out.append(f"steps[{index}].collision.safe contradicts omega_max_judged")
            break
    if gp.n_initial != summary.n_initial:
        out.append(f"summary.n_initial is {summary.n_initial} but gp.n_initial {gp.n_initial}")
    expected = summarise(
        steps, summary.n_itr, summary.reached_goal, summary.n_initial, summary.min_distance, 0.0
    )
    out.extend(_summary_problems(summary, expected))
    if trajectory is not None:
        out.extend(_trajectory_problems(record, trajectory))
    out.extend(own_config_problems(record, trajectory))
    return out


def _summary_problems(summary: Summary, expected: Summary) -> list[str]:
    """The summary's fields that are functions of the steps, against ``expected``
    (:func:`summarise` of the same steps)."""
    out = []
    for name in (
        "n_collisions",
        "n_safe_collisions",
        "n_unsafe_collisions",
        "plan_time_mean",
        "feasible_share",
        "containment_position_rate",
        "containment_velocity_rate",
    ):
        got, want = getattr(summary, name), getattr(expected, name)
        if _differ(float(got), float(want)):
            out.append(f"summary.{name} is {got} but the steps give {want}")
    if summary.n_protective_stops != expected.n_protective_stops:
        out.append(
            f"summary.n_protective_stops is {summary.n_protective_stops} but the steps give "
            f"{expected.n_protective_stops}"
        )
    return out


def _trajectory_problems(record: TrialRecord, trajectory: Trajectory) -> list[str]:
    steps, summary = record.steps, record.summary
    assert summary is not None
    if trajectory.n_steps != len(steps):
        return [f"{TRAJECTORY_FILE} has {trajectory.n_steps} steps, the record {len(steps)}"]
    substeps = _config_int(record.config, "world", "substeps_per_step")
    n_sub = trajectory.time.shape[0]
    if substeps is not None and n_sub != substeps + 1:
        return [f"{TRAJECTORY_FILE} has {n_sub} points a step, not world.substeps_per_step + 1"]
    for index, step in enumerate(steps):  # index 0 of a step is where the step starts
        for name in ("robot_position", "human_position"):
            if not np.array_equal(getattr(trajectory, name)[index, 0], getattr(step, name)):
                return [f"{TRAJECTORY_FILE} {name}[{index}, 0] is not steps[{index}].{name}"]
    recomputed = min_distance(trajectory)
    if _differ(summary.min_distance, recomputed):
        return [f"summary.min_distance is {summary.min_distance}, {TRAJECTORY_FILE} {recomputed}"]
    return []


# ---------------------------------------------------------------------------- one trial on disk


@dataclass(frozen=True)
class TrialCheck:
    """What a trial folder holds, checked (:func:`check_trial`)."""

    state: Literal["absent", "ok", "failed", "invalid"]
    """``absent``: no record; ``invalid``: a record that cannot be trusted (``reason``)."""
    record: TrialRecord | None = None
    reason: str | None = None


def check_trial(directory: Path, key: TrialKey | None = None) -> TrialCheck:
    """Read and check a trial folder: the record parses under the schema, belongs to ``key``,
    and (if ok) its summary follows from its steps and from ``trajectory.npz``, which must load
    with every array at the record's length (unless the config has ``loop.store_trajectory``
    false).

    Parameters
    ----------
    directory : Path
        The trial folder (:func:`records.layout.trial_dir`).
    key : TrialKey, optional
        The trial the folder belongs to.

    Returns
    -------
    TrialCheck
    """
    path = directory / RECORD_FILE
    if not path.exists() and not path.is_symlink():
        return TrialCheck("absent")
    try:
        record = read_record(path)
    except RecordError as error:
        return TrialCheck("invalid", reason=str(error))
    if key is not None and record.key != key:
        return TrialCheck("invalid", record, f"{path}: holds the record of {record.key}")
    if record.status == STATUS_FAILED:
        return TrialCheck("failed", record)
    trajectory = None
    loop = record.config.get("loop")
    if not (isinstance(loop, Mapping) and loop.get("store_trajectory") is False):
        try:
            trajectory = read_trajectory(directory / TRAJECTORY_FILE)
        except RecordError as error:
            return TrialCheck("invalid", record, str(error))
    problems = record_problems(record, trajectory)
    if problems:
        return TrialCheck("invalid", record, f"{path}: {'; '.join(problems)}")
    return TrialCheck("ok", record)


# ---------------------------------------------------------------------------- pairing


@dataclass(frozen=True)
class PairingProblem:
    """Trials of one (env, behaviour, trial) whose planners did not see the same trial (S1.5)."""

    pair_key: tuple[str, str, int]
    keys: tuple[TrialKey, ...]
    message: str


def _dataset_identity(record: TrialRecord, by_digest: bool) -> Any:
    gp = record.gp
    assert gp is not None
    if by_digest:
        return gp.dataset_sha256
    hp = gp.hyperparameters
    return (gp.n_initial, *(tuple(a.ravel().tolist()) for a in vars(hp).values()))


def pairing_problems(records: Iterable[TrialRecord]) -> list[PairingProblem]:
    """Groups of records of one (env, behaviour, trial) whose planners do not share the trial's
    seed, or (ok records) its initial dataset: the signed-rank tests pair them (S1.5, S10).

    The dataset is compared by ``gp.dataset_sha256``; for records written before it existed,
    by the initial dataset's size and the GP hyper-parameters fitted on it (a function of the
    dataset alone).

    Parameters
    ----------
    records : iterable of TrialRecord
        One record per trial key.

    Returns
    -------
    list of PairingProblem
        In pair-key order; empty if every group is paired.
    """
    groups: dict[tuple[str, str, int], list[TrialRecord]] = defaultdict(list)
    for record in records:
        groups[record.key.pair_key].append(record)
    out = []
    for pair_key, members in sorted(groups.items()):
        members.sort(key=lambda r: r.key)
        label = f"{pair_key[0]}/{pair_key[1]}/trial_{pair_key[2]:02d}"
        keys = tuple(r.key for r in members)
        if len({r.seed for r in members}) > 1:
            seeds = ", ".join(f"{r.key.planner}: {r.seed}" for r in members)
            out.append(
                PairingProblem(pair_key, keys, f"{label}: planners differ in seed ({seeds})")
            )
            continue
        ok = [r for r in members if r.ok and r.gp is not None]
        by_digest = all(r.gp is not None and r.gp.dataset_sha256 for r in ok)
        if len({_dataset_identity(r, by_digest) for r in ok}) > 1:
            what = "gp.dataset_sha256" if by_digest else "initial dataset (GP fit)"
            planners = ", ".join(r.key.planner for r in ok)
            out.append(
                PairingProblem(
                    pair_key, keys, f"{label}: planners {planners} differ in their {what}"
                )
            )
    return out
