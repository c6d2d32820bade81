"""Load and validate trial records and the sweep manifest (docs/design.md, "The trial record").

Everything that crosses out of this module is a frozen dataclass or a numpy array with a
documented shape. Parsing (``parse_*``) is pure; loading (``load_*``) does the file I/O and turns
every problem into a :class:`RecordProblem` that names the file, so that a corrupt record is
reported, never silently skipped.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA_VERSION = 1
"""The record and manifest schema version this package reads (docs/design.md)."""

RECORD_FILE = "record.json"
TRAJECTORY_FILE = "trajectory.npz"
MANIFEST_FILE = "manifest.json"

STATUS_OK = "ok"
STATUS_FAILED = "failed"
RECORD_STATUSES = (STATUS_OK, STATUS_FAILED)

HORIZON = 4
"""Planning horizon T (S4): number of plan points and predicted ellipsoids per step."""

TRAJECTORY_ARRAYS = ("human_position", "human_velocity", "robot_position", "robot_velocity")

CONTACT_MARGIN = 0.1
"""Sub-steps closer than this (m) are kept by the compact form (docs/records.md).

Twice the S8 collision distance (0.05 m): the audit can judge every collision from the kept
sub-steps as long as the record's collision distance is below this margin."""


class RecordError(ValueError):
    """A record or manifest that cannot be read; the message names the file and the key."""

    def __init__(self, path: Path, message: str) -> None:
        super().__init__(f"{path}: {message}")
        self.path = path
        self.detail = message


@dataclass(frozen=True, order=True)
class GridKey:
    """Position of one trial in the experiment grid (S1): env x behaviour x planner x trial."""

    env: str
    human: str
    planner: str
    trial: int

    @property
    def pair_key(self) -> tuple[str, str, int]:
        """The planner-independent key that pairs trials for the signed-rank tests (S1.5)."""
        return (self.env, self.human, self.trial)

    @property
    def condition(self) -> tuple[str, str]:
        """The (env, behaviour) condition of this trial."""
        return (self.env, self.human)

    def __str__(self) -> str:
        return f"{self.env}/{self.human}/{self.planner}/trial_{self.trial:02d}"


@dataclass(frozen=True)
class TrialError:
    """Why a trial failed (record ``error``)."""

    type: str
    message: str


@dataclass(frozen=True)
class Provenance:
    """Where and with which code a record was produced (record ``provenance``)."""

    git_commit: str | None
    git_dirty: bool | None
    packages: Mapping[str, str]
    python: str | None
    platform: str | None
    hostname: str | None
    started_at: str | None
    finished_at: str | None
    wall_time_s: float | None


@dataclass(frozen=True)
class Ellipsoid:
    """``E(c, Q) = {x : (x - c)^T Q^-1 (x - c) <= 1}`` (S4); centre (2,), shape (2, 2)."""

    centre: np.ndarray
    shape: np.ndarray

    def normalised_distance(self, point: np.ndarray) -> float:
        """``(x - c)^T Q^-1 (x - c)``: below 1 inside, 0 at the centre; inf if Q is singular."""
        offset = np.asarray(point, dtype=float) - self.centre
        try:
            return float(offset @ np.linalg.solve(self.shape, offset))
        except np.linalg.LinAlgError:
            return float("inf")

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` (2,) lies in the closed ellipsoid."""
        return self.normalised_distance(point) <= 1.0


@dataclass(frozen=True)
class Plan:
    """The executed plan of one step (S6): arrays of shape (T, 2) with T = 4.

    ``robot_velocity`` and ``control`` are None in a compact record (docs/records.md), which keeps
    only the plan positions that Fig. 4 draws.
    """

    robot_position: np.ndarray
    robot_velocity: np.ndarray | None
    control: np.ndarray | None


@dataclass(frozen=True)
class RecordedCollision:
    """The collision of one transition as the trial judged it (S8; step ``collision``)."""

    n_substeps: int
    first_time: float
    min_distance: float
    max_impact_potential: float
    safe: bool


@dataclass(frozen=True)
class StepRecord:
    """One planning step (S7) as recorded; positions and velocities at the start of the step."""

    i: int
    robot_position: np.ndarray
    robot_velocity: np.ndarray
    human_position: np.ndarray
    human_velocity: np.ndarray
    plan_status: str
    solver_status: str
    plan_time: float
    iterations: int
    violated: tuple[str, ...]
    control: np.ndarray
    plan: Plan | None
    position_ellipsoids: tuple[Ellipsoid, ...]
    velocity_ellipsoids: tuple[Ellipsoid, ...]
    contained_position: bool
    contained_velocity: bool
    collision: RecordedCollision | None


@dataclass(frozen=True)
class Summary:
    """Per-trial metrics (S8; record ``summary``)."""

    n_itr: int
    reached_goal: bool
    n_collisions: int
    n_safe_collisions: int
    n_unsafe_collisions: int
    plan_time_mean: float
    feasible_share: float
    min_distance: float
    containment_position_rate: float
    containment_velocity_rate: float
    n_initial: int
    wall_time_s: float


@dataclass(frozen=True)
class NearContacts:
    """The sub-steps of a trial where the robot came closer to the human than ``margin`` (S8).

    Everything the safety audit needs, from a full :class:`Trajectory` (``margin = inf``: every
    judged sub-step) or from a compact record (``margin =`` :data:`CONTACT_MARGIN`). Sample
    arrays have one row per kept sub-step, in (step, sub-step) order: ``step`` (m,) int,
    ``substep`` (m,) int in 1..S, ``human_position``, ``human_velocity``, ``robot_position``,
    ``robot_velocity`` (m, 2). ``step_min_distance`` (n_steps,) is the exact minimum distance
    over sub-steps 1..S of each step (kept or not); ``time`` (S + 1,) the time within a step.
    """

    margin: float
    n_steps: int
    time: np.ndarray
    step_min_distance: np.ndarray
    step: np.ndarray
    substep: np.ndarray
    human_position: np.ndarray
    human_velocity: np.ndarray
    robot_position: np.ndarray
    robot_velocity: np.ndarray


@dataclass(frozen=True)
class TrialRecord:
    """One trial record (``record.json``) with its location on disk.

    A record read from the compact form (docs/records.md) has ``path`` = where its
    ``record.json`` lay in the raw directory, re-rooted at the compact directory (so outputs name
    it the same way), ``stored_in`` = the compact file that holds it, and ``contacts`` (or
    ``trajectory_problem``, the reason the raw ``trajectory.npz`` could not be read) in place of a
    ``trajectory.npz``.
    """

    path: Path
    schema_version: int
    status: str
    experiment: str
    key: GridKey
    seed: int
    config: Mapping[str, Any]
    config_hash: str
    provenance: Provenance
    omega_max_judged: float | None
    steps: tuple[StepRecord, ...]
    summary: Summary | None
    error: TrialError | None
    contacts: NearContacts | None = None
    trajectory_problem: str | None = None
    stored_in: Path | None = None

    @property
    def trajectory_path(self) -> Path:
        """Path of the ``trajectory.npz`` beside this record."""
        return self.path.parent / TRAJECTORY_FILE

    @property
    def ok(self) -> bool:
        """Whether the trial finished (status ``ok``) and has a summary."""
        return self.status == STATUS_OK and self.summary is not None


@dataclass(frozen=True)
class Trajectory:
    """Sub-step trajectory of a trial (``trajectory.npz``, S2.4).

    Arrays ``human_position``, ``human_velocity``, ``robot_position``, ``robot_velocity`` have
    shape (n_steps, S + 1, 2); index 0 of a step is its start state, 1..S the sub-steps that
    safety is judged on (S8). ``time`` has shape (S + 1,), the time within the step in s.
    """

    human_position: np.ndarray
    human_velocity: np.ndarray
    robot_position: np.ndarray
    robot_velocity: np.ndarray
    time: np.ndarray

    @property
    def n_steps(self) -> int:
        """Number of recorded 1-s steps."""
        return int(self.human_position.shape[0])


@dataclass(frozen=True)
class Manifest:
    """The sweep manifest (``DIR/manifest.json``): every trial the experiment expects."""

    path: Path
    experiment: str
    created_at: str | None
    git_commit: str | None
    trials: tuple[GridKey, ...]


@dataclass(frozen=True)
class RecordProblem:
    """A record file that could not be used, with the reason."""

    path: Path
    message: str


@dataclass(frozen=True)
class LoadResult:
    """All records found under a directory, plus the files that could not be read."""

    root: Path
    records: tuple[TrialRecord, ...]
    problems: tuple[RecordProblem, ...] = field(default=())
    n_other_files: int = 0


# --------------------------------------------------------------------------------------------
# Validating reader


class _Reader:
    """Typed access to a JSON object; every error names the file and the dotted key."""

    def __init__(self, data: Any, path: Path, prefix: str = "") -> None:
        self.path = path
        self.prefix = prefix
        if not isinstance(data, Mapping):
            raise RecordError(path, f"{self._name('')} must be an object, got {_kind(data)}")
        self.data: Mapping[str, Any] = data

    def _name(self, key: str) -> str:
        joined = f"{self.prefix}.{key}" if self.prefix and key else (self.prefix or key)
        return f"'{joined}'" if joined else "the top level"

    def fail(self, key: str, message: str) -> RecordError:
        return RecordError(self.path, f"key {self._name(key)} {message}")

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise self.fail(key, "is missing")
        return self.data[key]

    def child(self, key: str) -> _Reader:
        name = f"{self.prefix}.{key}" if self.prefix else key
        value = self.raw(key)
        if not isinstance(value, Mapping):
            raise self.fail(key, f"must be an object, got {_kind(value)}")
        return _Reader(value, self.path, name)

    def string(self, key: str) -> str:
        value = self.raw(key)
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {_kind(value)}")
        return value

    def opt_string(self, key: str) -> str | None:
        return None if not self.has(key) else self.string(key)

    def integer(self, key: str) -> int:
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {_kind(value)}")
        return value

    def number(self, key: str) -> float:
        value = self.raw(key)
        if value is None:
            return math.nan  # JSON null stands for "not defined" (e.g. no planning step)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {_kind(value)}")
        return float(value)

    def opt_number(self, key: str) -> float | None:
        return None if not self.has(key) else self.number(key)

    def boolean(self, key: str) -> bool:
        value = self.raw(key)
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {_kind(value)}")
        return value

    def opt_boolean(self, key: str) -> bool | None:
        return None if not self.has(key) else self.boolean(key)

    def array(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        value = self.raw(key)
        try:
            out = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(key, f"must be a numeric array of shape {shape}") from None
        if out.shape != shape:
            raise self.fail(key, f"must have shape {shape}, got {out.shape}")
        return out

    def list(self, key: str) -> Sequence[Any]:
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.fail(key, f"must be a list, got {_kind(value)}")
        return value


def _kind(value: Any) -> str:
    return "null" if value is None else type(value).__name__


# --------------------------------------------------------------------------------------------
# Parsing (pure)


def _parse_key(reader: _Reader) -> tuple[str, GridKey]:
    key = reader.child("key")
    trial = key.integer("trial")
    if trial < 0:
        raise key.fail("trial", f"must be >= 0, got {trial}")
    grid_key = GridKey(key.string("env"), key.string("human"), key.string("planner"), trial)
    return key.string("experiment"), grid_key


def _parse_provenance(reader: _Reader) -> Provenance:
    prov = reader.child("provenance")
    packages_raw = prov.raw("packages") if prov.has("packages") else {}
    if not isinstance(packages_raw, Mapping):
        raise prov.fail("packages", f"must be an object, got {_kind(packages_raw)}")
    packages = {str(name): str(version) for name, version in packages_raw.items()}
    return Provenance(
        git_commit=prov.opt_string("git_commit"),
        git_dirty=prov.opt_boolean("git_dirty"),
        packages=packages,
        python=prov.opt_string("python"),
        platform=prov.opt_string("platform"),
        hostname=prov.opt_string("hostname"),
        started_at=prov.opt_string("started_at"),
        finished_at=prov.opt_string("finished_at"),
        wall_time_s=prov.opt_number("wall_time_s"),
    )


def _parse_ellipsoids(reader: _Reader, key: str) -> tuple[Ellipsoid, ...]:
    items = reader.list(key)
    out = []
    for index, item in enumerate(items):
        sub = _Reader(item, reader.path, f"{reader.prefix}.{key}[{index}]")
        out.append(Ellipsoid(sub.array("centre", (2,)), sub.array("shape", (2, 2))))
    return tuple(out)


def _parse_step(item: Any, path: Path, index: int) -> StepRecord:
    step = _Reader(item, path, f"steps[{index}]")
    plan: Plan | None = None
    if step.has("plan"):
        plan_reader = step.child("plan")
        plan = Plan(
            robot_position=plan_reader.array("robot_position", (HORIZON, 2)),
            robot_velocity=(
                plan_reader.array("robot_velocity", (HORIZON, 2))
                if plan_reader.has("robot_velocity")
                else None
            ),
            control=(
                plan_reader.array("control", (HORIZON, 2)) if plan_reader.has("control") else None
            ),
        )
    position_ellipsoids: tuple[Ellipsoid, ...] = ()
    velocity_ellipsoids: tuple[Ellipsoid, ...] = ()
    if step.has("ellipsoids"):
        ell = step.child("ellipsoids")
        position_ellipsoids = _parse_ellipsoids(ell, "position")
        if ell.has("velocity"):  # a compact record does not keep them (docs/records.md)
            velocity_ellipsoids = _parse_ellipsoids(ell, "velocity")
    collision: RecordedCollision | None = None
    if step.raw("collision") is not None:
        coll = step.child("collision")
        collision = RecordedCollision(
            n_substeps=coll.integer("n_substeps"),
            first_time=coll.number("first_time"),
            min_distance=coll.number("min_distance"),
            max_impact_potential=coll.number("max_impact_potential"),
            safe=coll.boolean("safe"),
        )
    violated = step.list("violated") if step.has("violated") else []
    return StepRecord(
        i=step.integer("i"),
        robot_position=step.array("robot_position", (2,)),
        robot_velocity=step.array("robot_velocity", (2,)),
        human_position=step.array("human_position", (2,)),
        human_velocity=step.array("human_velocity", (2,)),
        plan_status=step.string("plan_status"),
        solver_status=step.opt_string("solver_status") or "",
        plan_time=step.number("plan_time"),
        iterations=step.integer("iterations") if step.has("iterations") else -1,
        violated=tuple(str(name) for name in violated),
        control=step.array("control", (2,)),
        plan=plan,
        position_ellipsoids=position_ellipsoids,
        velocity_ellipsoids=velocity_ellipsoids,
        contained_position=step.boolean("contained_position"),
        contained_velocity=step.boolean("contained_velocity"),
        collision=collision,
    )


def _parse_summary(reader: _Reader) -> Summary:
    summ = reader.child("summary")
    return Summary(
        n_itr=summ.integer("n_itr"),
        reached_goal=summ.boolean("reached_goal"),
        n_collisions=summ.integer("n_collisions"),
        n_safe_collisions=summ.integer("n_safe_collisions"),
        n_unsafe_collisions=summ.integer("n_unsafe_collisions"),
        plan_time_mean=summ.number("plan_time_mean"),
        feasible_share=summ.number("feasible_share"),
        min_distance=summ.number("min_distance"),
        containment_position_rate=summ.number("containment_position_rate"),
        containment_velocity_rate=summ.number("containment_velocity_rate"),
        n_initial=summ.integer("n_initial"),
        wall_time_s=summ.number("wall_time_s"),
    )


def parse_record(data: Any, path: Path) -> TrialRecord:
    """Validate a decoded ``record.json`` and turn it into a :class:`TrialRecord`.

    Parameters
    ----------
    data
        The decoded JSON document.
    path
        The file it came from (used in error messages and to locate ``trajectory.npz``).

    Returns
    -------
    TrialRecord
        The typed record. A ``failed`` record has no steps and no summary.

    Raises
    ------
    RecordError
        On an unsupported schema version, a missing key or a value of the wrong type; the
        message names the file and the dotted key.
    """
    reader = _Reader(data, path)
    version = reader.integer("schema_version")
    if version != SCHEMA_VERSION:
        raise reader.fail("schema_version", f"is {version}; this code reads {SCHEMA_VERSION}")
    status = reader.string("status")
    if status not in RECORD_STATUSES:
        raise reader.fail("status", f"must be one of {RECORD_STATUSES}, got {status!r}")
    experiment, key = _parse_key(reader)
    config = reader.raw("config")
    if not isinstance(config, Mapping):
        raise reader.fail("config", f"must be an object, got {_kind(config)}")
    error: TrialError | None = None
    if reader.has("error"):
        err = reader.child("error")
        error = TrialError(
            type=err.opt_string("type") or "", message=err.opt_string("message") or ""
        )
    common: dict[str, Any] = {
        "path": path,
        "schema_version": version,
        "status": status,
        "experiment": experiment,
        "key": key,
        "seed": reader.integer("seed"),
        "config": config,
        "config_hash": reader.string("config_hash"),
        "provenance": _parse_provenance(reader),
        "error": error,
    }
    if status == STATUS_FAILED:
        if error is None:
            raise reader.fail("error", "is missing (a failed record must say why it failed)")
        omega = reader.opt_number("omega_max_judged")
        return TrialRecord(**common, omega_max_judged=omega, steps=(), summary=None)
    steps = tuple(_parse_step(item, path, index) for index, item in enumerate(reader.list("steps")))
    return TrialRecord(
        **common,
        omega_max_judged=reader.number("omega_max_judged"),
        steps=steps,
        summary=_parse_summary(reader),
    )


def parse_manifest(data: Any, path: Path) -> Manifest:
    """Validate a decoded ``manifest.json`` (docs/design.md, "The sweep manifest").

    Parameters
    ----------
    data
        The decoded JSON document.
    path
        The file it came from.

    Returns
    -------
    Manifest
        The typed manifest.

    Raises
    ------
    RecordError
        On a missing key or a value of the wrong type.
    """
    reader = _Reader(data, path)
    version = reader.integer("schema_version")
    if version != SCHEMA_VERSION:
        raise reader.fail("schema_version", f"is {version}; this code reads {SCHEMA_VERSION}")
    trials = []
    for index, item in enumerate(reader.list("trials")):
        sub = _Reader(item, path, f"trials[{index}]")
        trials.append(
            GridKey(
                sub.string("env"), sub.string("human"), sub.string("planner"), sub.integer("trial")
            )
        )
    return Manifest(
        path=path,
        experiment=reader.string("experiment"),
        created_at=reader.opt_string("created_at"),
        git_commit=reader.opt_string("git_commit"),
        trials=tuple(trials),
    )


def parse_trajectory(arrays: Mapping[str, np.ndarray], path: Path) -> Trajectory:
    """Validate the arrays of a ``trajectory.npz``.

    Parameters
    ----------
    arrays
        Mapping from array name to array, as read from the file.
    path
        The file they came from.

    Returns
    -------
    Trajectory
        The typed trajectory.

    Raises
    ------
    RecordError
        If an array is missing or has the wrong shape.
    """
    missing = [name for name in (*TRAJECTORY_ARRAYS, "time") if name not in arrays]
    if missing:
        raise RecordError(path, f"missing arrays {missing}")
    out = {name: np.asarray(arrays[name], dtype=float) for name in (*TRAJECTORY_ARRAYS, "time")}
    first = out[TRAJECTORY_ARRAYS[0]]
    if first.ndim != 3 or first.shape[2] != 2:
        raise RecordError(
            path, f"'{TRAJECTORY_ARRAYS[0]}' must have shape (n, S+1, 2), got {first.shape}"
        )
    for name in TRAJECTORY_ARRAYS[1:]:
        if out[name].shape != first.shape:
            raise RecordError(path, f"'{name}' has shape {out[name].shape}, expected {first.shape}")
    if out["time"].shape != (first.shape[1],):
        raise RecordError(
            path, f"'time' has shape {out['time'].shape}, expected ({first.shape[1]},)"
        )
    return Trajectory(**out)


def near_contacts(trajectory: Trajectory, margin: float = math.inf) -> NearContacts:
    """The judged sub-steps (1..S, S8) of a trajectory closer than ``margin``.

    Parameters
    ----------
    trajectory
        The full sub-step trajectory.
    margin
        Keep sub-steps with ``||pR - pH|| < margin``; the default ``inf`` keeps them all.

    Returns
    -------
    NearContacts
        The kept sub-steps in (step, sub-step) order and each step's minimum distance.
    """
    judged = slice(1, None)
    distance = np.linalg.norm(
        trajectory.robot_position[:, judged] - trajectory.human_position[:, judged], axis=-1
    )
    step, offset = np.nonzero(distance < margin)  # row-major: (step, sub-step) order
    substep = offset + 1  # index into the (S + 1) sub-step axis
    if distance.shape[1]:
        step_min = distance.min(axis=1)
    else:
        step_min = np.full(distance.shape[0], math.nan)
    return NearContacts(
        margin=float(margin),
        n_steps=trajectory.n_steps,
        time=trajectory.time,
        step_min_distance=step_min,
        step=step.astype(np.int64),
        substep=substep.astype(np.int64),
        human_position=trajectory.human_position[step, substep],
        human_velocity=trajectory.human_velocity[step, substep],
        robot_position=trajectory.robot_position[step, substep],
        robot_velocity=trajectory.robot_velocity[step, substep],
    )


def relative_path(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` in POSIX form, or as it is if it lies outside ``root``.

    Outputs name record files this way, so that they do not depend on where the sweep directory
    lies, and a compact copy (docs/records.md) names them as the raw directory did.

    Parameters
    ----------
    path
        A file path.
    root
        The sweep directory.

    Returns
    -------
    str
        The relative path.
    """
    try:
        return path.relative_to(root).as_posix()
    except ValueError:
        pass
    try:
        return path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return path.as_posix()


# --------------------------------------------------------------------------------------------
# I/O


def _read_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(path, f"cannot be read ({exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise RecordError(path, f"is not valid JSON ({exc})") from None


def load_record(path: Path) -> TrialRecord:
    """Read and validate one ``record.json``.

    Parameters
    ----------
    path
        Path of the file.

    Returns
    -------
    TrialRecord
        The record.

    Raises
    ------
    RecordError
        If the file cannot be read, is not JSON, or does not follow the record format.
    """
    return parse_record(_read_json(path), path)


def load_trajectory(path: Path) -> Trajectory:
    """Read and validate one ``trajectory.npz``.

    Parameters
    ----------
    path
        Path of the file.

    Returns
    -------
    Trajectory
        The trajectory.

    Raises
    ------
    RecordError
        If the file is missing, unreadable or malformed.
    """
    if not path.is_file():
        raise RecordError(path, "is missing")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError) as exc:
        raise RecordError(path, f"cannot be read as .npz ({exc})") from None
    return parse_trajectory(arrays, path)


def load_contacts(record: TrialRecord, margin: float = math.inf) -> NearContacts:
    """The near contacts of an ok record: stored (compact form) or from its ``trajectory.npz``.

    Parameters
    ----------
    record
        An ok record.
    margin
        Margin applied to a full trajectory (a compact record has its own,
        :data:`CONTACT_MARGIN`).

    Returns
    -------
    NearContacts
        The sub-steps the audit judges.

    Raises
    ------
    RecordError
        If the trajectory is missing or malformed (for a compact record: was so in the raw
        directory, with the same message).
    """
    if record.contacts is not None:
        return record.contacts
    if record.stored_in is not None:
        raise RecordError(record.trajectory_path, record.trajectory_problem or "is missing")
    return near_contacts(load_trajectory(record.trajectory_path), margin)


def load_manifest(root: Path) -> Manifest | None:
    """Read ``root/manifest.json`` if it exists.

    Parameters
    ----------
    root
        The sweep directory.

    Returns
    -------
    Manifest or None
        None if there is no manifest.

    Raises
    ------
    RecordError
        If the manifest exists but is malformed.
    """
    path = root / MANIFEST_FILE
    if not path.is_file():
        return None
    return parse_manifest(_read_json(path), path)


def find_record_paths(root: Path, exclude: Sequence[Path] = ()) -> list[Path]:
    """All ``record.json`` files under ``root``, sorted, skipping the ``exclude`` trees.

    Parameters
    ----------
    root
        The sweep directory.
    exclude
        Directories not to search (e.g. the report directory).

    Returns
    -------
    list of Path
        Sorted record paths.
    """
    excluded = [p.resolve() for p in exclude]
    out = []
    for path in sorted(root.rglob(RECORD_FILE)):
        resolved = path.resolve()
        if any(resolved.is_relative_to(ex) for ex in excluded):
            continue
        out.append(path)
    return out


def load_records(root: Path, exclude: Sequence[Path] = ()) -> LoadResult:
    """Read every record under ``root``; unreadable ones become :class:`RecordProblem` s.

    Parameters
    ----------
    root
        The sweep directory.
    exclude
        Directories not to search.

    Returns
    -------
    LoadResult
        The readable records, the problems, and how many other files there are (to tell an
        empty directory from a foreign one).
    """
    records = []
    problems = []
    paths = find_record_paths(root, exclude)
    for path in paths:
        try:
            records.append(load_record(path))
        except RecordError as exc:
            problems.append(RecordProblem(path, exc.detail))
    n_files = sum(1 for p in root.rglob("*") if p.is_file())
    n_other = n_files - len(paths) - (1 if (root / MANIFEST_FILE).is_file() else 0)
    return LoadResult(root, tuple(records), tuple(problems), n_other_files=max(n_other, 0))


def config_value(config: Mapping[str, Any], dotted: str) -> Any | None:
    """Look up ``a.b.c`` in a nested config; None if any part is missing.

    Parameters
    ----------
    config
        The resolved config of a record.
    dotted
        Dotted path.

    Returns
    -------
    Any or None
        The value, or None.
    """
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node
