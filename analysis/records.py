"""Load a sweep's records through the record schema (:mod:`records`), with where each was found.

The fields of a record, its trajectory and the manifest are defined once, in
:mod:`records.schema`; this module adds what the analysis needs around them: the file a record
came from (:class:`LoadedRecord`), the sub-steps near a contact that the audit judges
(:class:`NearContacts`), and loading every record under a folder, where each problem becomes a
:class:`RecordProblem` naming the file, never a silent skip.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

import records
from analysis import labels
from records import MANIFEST_FILE, RECORD_FILE, TRAJECTORY_FILE, RecordError, TrialKey
from records.compact import NearContacts

__all__ = [
    "CONTACT_MARGIN",
    "MANIFEST_FILE",
    "RECORD_FILE",
    "TRAJECTORY_FILE",
    "LoadResult",
    "LoadedManifest",
    "LoadedRecord",
    "NearContacts",
    "RecordError",
    "RecordProblem",
    "TrialKey",
    "config_value",
    "find_record_paths",
    "load_contacts",
    "load_manifest",
    "load_record",
    "load_records",
    "near_contacts",
    "relative_path",
]

CONTACT_MARGIN = 0.1
"""Sub-steps closer than this (m) are kept by the compact form (docs/records.md).

Twice the S8 collision distance (0.05 m): the audit can judge every collision from the kept
sub-steps as long as the record's collision distance is below this margin."""


@dataclass(frozen=True, kw_only=True)
class LoadedRecord(records.TrialRecord):
    """A trial record (:class:`records.TrialRecord`) and where it was found.

    A record read from the compact form (docs/records.md) has ``path`` = where its
    ``record.json`` lay in the raw directory, re-rooted at the compact directory (so outputs name
    it the same way), ``stored_in`` = the compact file that holds it, and ``contacts`` (or
    ``trajectory_problem``, the reason the raw ``trajectory.npz`` could not be read) in place of a
    ``trajectory.npz``.
    """

    path: Path
    contacts: NearContacts | None = None
    trajectory_problem: str | None = None
    stored_in: Path | None = None

    @property
    def trajectory_path(self) -> Path:
        """Path of the ``trajectory.npz`` beside this record."""
        return self.path.parent / TRAJECTORY_FILE

    @classmethod
    def of(cls, record: records.TrialRecord, path: Path, **found: Any) -> LoadedRecord:
        """``record`` as found at ``path`` (plus ``contacts``, ``stored_in``, ...)."""
        values = {f.name: getattr(record, f.name) for f in fields(records.TrialRecord)}
        labels.learn(record.config)  # the labels of tables and figures come from the records
        return cls(**values, path=path, **found)


@dataclass(frozen=True, kw_only=True)
class LoadedManifest(records.Manifest):
    """The sweep manifest (:class:`records.Manifest`) and the file it came from."""

    path: Path


@dataclass(frozen=True)
class RecordProblem:
    """A record file that could not be used, with the reason."""

    path: Path
    message: str


@dataclass(frozen=True)
class LoadResult:
    """All records found under a directory, plus the files that could not be read."""

    root: Path
    records: tuple[LoadedRecord, ...]
    problems: tuple[RecordProblem, ...] = field(default=())
    n_other_files: int = 0


def parse_record(data: Any, path: Path) -> LoadedRecord:
    """Check a decoded ``record.json`` against the schema (:class:`records.TrialRecord`).

    Whether its summary agrees with its steps and its trajectory is the audit's to judge
    (:mod:`analysis.audit`), which reports each disagreement by field.

    Parameters
    ----------
    data
        The decoded JSON document.
    path
        The file it came from (named in errors; locates ``trajectory.npz``).

    Returns
    -------
    LoadedRecord

    Raises
    ------
    RecordError
        The document does not follow the schema; the message names the file and the key.
    """
    return LoadedRecord.of(records.TrialRecord.from_json(data, path), path)


def near_contacts(
    trajectory: records.Trajectory, margin: float = math.inf, step_ends: bool = False
) -> NearContacts:
    """The judged sub-steps (1..S, S8) of a trajectory closer than ``margin``.

    Parameters
    ----------
    trajectory
        The full sub-step trajectory.
    margin
        Keep sub-steps with ``||pR - pH|| < margin``; the default ``inf`` keeps them all.
    step_ends
        Also keep every step's last sub-step (index S), whatever its distance: the end state
        that the original's judging rule interpolates to (``fidelity.collision_judging:
        original``, docs/fidelity.md). Kept samples beyond the margin never collide.

    Returns
    -------
    NearContacts
        The kept sub-steps in (step, sub-step) order and each step's minimum distance.
    """
    judged = slice(1, None)
    distance = np.linalg.norm(
        trajectory.robot_position[:, judged] - trajectory.human_position[:, judged], axis=-1
    )
    kept = distance < margin
    if step_ends and kept.shape[1]:
        kept[:, -1] = True
    step, offset = np.nonzero(kept)  # row-major: (step, sub-step) order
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


def load_record(path: Path) -> LoadedRecord:
    """Read and check one ``record.json`` (:func:`parse_record`), and check it against its own
    config (:func:`records.own_config_problems`: ``omega_max_judged``, and ``reached_goal``
    against the final distance in the ``trajectory.npz`` beside it, when that can be read; an
    unreadable trajectory is the audit's to report). Raises :class:`RecordError`.
    """
    record = parse_record(records.read_json(path), path)
    trajectory = None
    if record.ok:
        try:
            trajectory = records.read_trajectory(record.trajectory_path)
        except RecordError:
            pass
    problems = records.own_config_problems(record, trajectory)
    if problems:
        raise RecordError(path, "; ".join(problems))
    return record


def load_contacts(record: LoadedRecord, margin: float = math.inf) -> NearContacts:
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
    trajectory = records.read_trajectory(record.trajectory_path)
    return near_contacts(trajectory, margin, step_ends=judged_as_original(record.config))


#: ``fidelity.collision_judging`` of a record judged the original's way (docs/fidelity.md).
ORIGINAL_JUDGING = "original"


def judged_as_original(config: Mapping[str, Any]) -> bool:
    """Whether a record's collisions were judged by the original's rule (ORIGINAL 8.1)."""
    return config_value(config, "fidelity.collision_judging") == ORIGINAL_JUDGING


def load_manifest(root: Path) -> LoadedManifest | None:
    """Read ``root/manifest.json`` if it exists (None if not); raises :class:`RecordError`."""
    manifest = records.read_manifest(root)
    if manifest is None:
        return None
    values = {f.name: getattr(manifest, f.name) for f in fields(records.Manifest)}
    return LoadedManifest(**values, path=root / MANIFEST_FILE)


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
    loaded = []
    problems = []
    paths = find_record_paths(root, exclude)
    for path in paths:
        try:
            loaded.append(load_record(path))
        except RecordError as exc:
            problems.append(RecordProblem(path, exc.detail))
    n_files = sum(1 for p in root.rglob("*") if p.is_file())
    n_other = n_files - len(paths) - (1 if (root / MANIFEST_FILE).is_file() else 0)
    return LoadResult(root, tuple(loaded), tuple(problems), n_other_files=max(n_other, 0))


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
