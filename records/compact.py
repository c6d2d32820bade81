"""The compact form of a sweep's records (docs/records.md): its names, and the one reader.

A compact directory is the committed form of a finished run (``results/paper/records``)::

    ROOT/compact.json                       marker: format, version, contact margin, files, ...
    ROOT/manifest.json                      the sweep manifest, copied byte for byte
    ROOT/<env>/<human>/<planner>.jsonl.gz   line 1: the condition's header; then one trial a line

What it keeps (which per-step fields, which sub-steps: the contact margin) is chosen by its
writer, :mod:`analysis.compact`; this module holds what both sides share: the file names, the
format's identifier and version, the config digest that ties a trial line to its full config,
and the one reader, used by ``python -m analysis`` (:func:`analysis.compact.load_compact_records`)
and by ``make status`` (:mod:`pipeline.campaign.status`). Every trial is read through the record
schema (:class:`records.TrialRecord`), its config reassembled from the header's shared entries
and its own, and checked against its SHA-256.

A leaf module like the rest of :mod:`records`: numpy and the standard library only.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from records.checks import canonical_json
from records.codec import RecordError
from records.schema import TrialRecord

FORMAT = "casi-compact-records"
"""Value of ``format`` in the marker file and in every condition file's header."""
FORMAT_VERSION = 1
MARKER_FILE = "compact.json"
"""The file whose presence makes a directory a compact one."""
CONDITION_SUFFIX = ".jsonl.gz"
"""Ending of a condition file's name: ``<env>/<human>/<planner>.jsonl.gz``."""
SUBDIR = "records"
"""The folder of a run that holds its compact records (``results/paper/records``)."""
CONTACT_ARRAYS = ("human_position", "human_velocity", "robot_position", "robot_velocity")
"""The (m, 2) state arrays of a trial's ``contacts`` object, one row per kept sub-step."""


@dataclass(frozen=True)
class NearContacts:
    """The sub-steps of a trial where the robot came closer to the human than ``margin`` (S8).

    Everything the safety audit needs, from a full :class:`records.Trajectory` (``margin =
    inf``: every judged sub-step) or from a compact record (``margin =``
    :data:`analysis.records.CONTACT_MARGIN`). Sample arrays have one row per kept sub-step, in
    (step, sub-step) order: ``step`` (m,) int, ``substep`` (m,) int in 1..S, ``human_position``,
    ``human_velocity``, ``robot_position``, ``robot_velocity`` (m, 2). ``step_min_distance``
    (n_steps,) is the exact minimum distance over sub-steps 1..S of each step (kept or not);
    ``time`` (S + 1,) the time within a step.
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
class CompactTrial:
    """One trial line of a condition file, decoded."""

    record: TrialRecord
    """The record, its config reassembled from the header's shared entries and its own."""
    path: Path
    """Where its ``record.json`` lay in the raw directory, re-rooted at the compact directory
    (outputs name it as they named it in the raw directory)."""
    stored_in: Path
    """The condition file that holds it."""
    contacts: NearContacts | None
    """The near contacts (None for a failed trial, or if its trajectory was unreadable)."""
    trajectory_problem: str | None
    """Why the raw ``trajectory.npz`` could not be read, or None."""


@dataclass(frozen=True)
class CompactRecords:
    """Everything :func:`read_compact` read from a compact directory."""

    root: Path
    marker: Mapping[str, Any]
    """The decoded ``compact.json``."""
    trials: tuple[CompactTrial, ...]
    """In the order of the marker's sorted file names, then of the lines."""
    problems: tuple[tuple[Path, str], ...]
    """The raw directory's unreadable record files (kept in the marker), re-rooted, with the
    reason."""


# --------------------------------------------------------------------------------------------
# The config digest


def config_digest(config: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON (sorted keys, no spaces) of a whole config.

    Parameters
    ----------
    config
        A record's resolved config.

    Returns
    -------
    str
        Hex digest. Unlike the record's ``config_hash`` (the pipeline's, without bookkeeping
        keys) it covers every key, so that a reassembled config is checked to be the original.
    """
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()


# --------------------------------------------------------------------------------------------
# Decoding (pure)


def _array(value: Any, shape: tuple[int, ...], dtype: type, where: str, path: Path) -> np.ndarray:
    try:
        out: np.ndarray = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise RecordError(path, f"{where} must be a numeric array") from None
    if len(shape) == 2 and out.size == 0:
        out = out.reshape(0, shape[1])
    if out.shape != shape:
        raise RecordError(path, f"{where} must have shape {shape}, got {out.shape}")
    return out


def decode_contacts(
    data: Any, shared_time: np.ndarray | None, path: Path, where: str
) -> NearContacts:
    """Parse a trial line's ``contacts`` object.

    Parameters
    ----------
    data
        The decoded JSON object.
    shared_time
        The condition header's ``time`` (used when the object has none).
    path, where
        The compact file and a description of the line, for error messages.

    Returns
    -------
    NearContacts
        The near contacts' fields.

    Raises
    ------
    RecordError
        If a field is missing or has the wrong shape.
    """
    if not isinstance(data, Mapping):
        raise RecordError(path, f"{where}: 'contacts' must be an object")
    try:
        n_steps = int(data["n_steps"])
        margin = float(data["margin"])
        step = _array(data["step"], (len(data["step"]),), int, f"{where}: contacts.step", path)
        m = step.shape[0]
        substep = _array(data["substep"], (m,), int, f"{where}: contacts.substep", path)
        step_min = _array(
            data["step_min_distance"], (n_steps,), float, f"{where}: contacts.min", path
        )
        arrays = {
            name: _array(data[name], (m, 2), float, f"{where}: contacts.{name}", path)
            for name in CONTACT_ARRAYS
        }
        raw_time = data.get("time")
    except (KeyError, TypeError) as exc:
        raise RecordError(path, f"{where}: 'contacts' lacks or mistypes {exc}") from None
    if raw_time is not None:
        times = np.asarray(raw_time, dtype=float)
    elif shared_time is not None:
        times = shared_time
    else:
        raise RecordError(path, f"{where}: no 'time' in the contacts nor in the header")
    return NearContacts(
        margin=margin,
        n_steps=n_steps,
        time=times,
        step_min_distance=step_min,
        step=step,
        substep=substep,
        human_position=arrays["human_position"],
        human_velocity=arrays["human_velocity"],
        robot_position=arrays["robot_position"],
        robot_velocity=arrays["robot_velocity"],
    )


def decode_trial(
    line: Mapping[str, Any], header: Mapping[str, Any], root: Path, path: Path, number: int
) -> CompactTrial:
    """One trial line of a condition file, read through the record schema.

    Parameters
    ----------
    line
        The decoded trial line.
    header
        The decoded header line of its file.
    root
        The compact directory (the record's path is ``root / source_path``).
    path
        The condition file.
    number
        The line number (1-based), for error messages.

    Returns
    -------
    CompactTrial
        The record, its contacts (or trajectory problem) and where it was stored.

    Raises
    ------
    RecordError
        If the line is malformed or its reassembled config does not match ``config_sha256``.
    """
    where = f"line {number}"
    try:
        source = str(line["source_path"])
        data = dict(line["record"])
        own = dict(line["config_own"])
        digest = str(line["config_sha256"])
    except (KeyError, TypeError, ValueError) as exc:
        raise RecordError(path, f"{where}: malformed trial line ({exc})") from None
    where = f"line {number} ({source})"
    config = {**header["config_common"], **own}
    data["config"] = {key: config[key] for key in sorted(config)}
    if config_digest(data["config"]) != digest:
        raise RecordError(path, f"{where}: the reassembled config does not match config_sha256")
    try:
        record = TrialRecord.from_json(data, root / source)
    except RecordError as exc:
        raise RecordError(path, f"{where}: {exc.detail}") from None
    shared = header.get("time")
    shared_time = None if shared is None else np.asarray(shared, dtype=float)
    contacts = None
    if line.get("contacts") is not None:
        contacts = decode_contacts(line["contacts"], shared_time, path, where)
    problem = line.get("trajectory_problem")
    return CompactTrial(
        record=record,
        path=root / source,
        stored_in=path,
        contacts=contacts,
        trajectory_problem=None if problem is None else str(problem),
    )


# --------------------------------------------------------------------------------------------
# Reading (I/O)


def is_compact(root: Path) -> bool:
    """Whether ``root`` is a compact directory (holds :data:`MARKER_FILE`).

    Parameters
    ----------
    root
        A directory.

    Returns
    -------
    bool
        True for a directory written by :func:`analysis.compact.compact_directory`.
    """
    return (root / MARKER_FILE).is_file()


def locate(results_dir: Path) -> Path | None:
    """The compact directory at ``results_dir`` or its :data:`SUBDIR` folder; None if neither.

    Parameters
    ----------
    results_dir
        A run's folder (``results/paper``) or its compact directory itself.

    Returns
    -------
    Path or None
        The first of the two that :func:`is_compact`.
    """
    for candidate in (results_dir, results_dir / SUBDIR):
        if is_compact(candidate):
            return candidate
    return None


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecordError(path, f"cannot be read as JSON ({exc})") from None


def read_marker(root: Path) -> dict[str, Any]:
    """Read and check ``root/compact.json``.

    Parameters
    ----------
    root
        The compact directory.

    Returns
    -------
    dict
        The marker document.

    Raises
    ------
    RecordError
        If it is unreadable, of another format or version, or lacks ``files``.
    """
    path = root / MARKER_FILE
    marker = _read_json(path)
    if not isinstance(marker, dict) or marker.get("format") != FORMAT:
        raise RecordError(path, f"is not a {FORMAT!r} marker")
    if marker.get("format_version") != FORMAT_VERSION:
        raise RecordError(
            path, f"format_version {marker.get('format_version')}; this code reads {FORMAT_VERSION}"
        )
    if not isinstance(marker.get("files"), dict):
        raise RecordError(path, "key 'files' must be an object {path: number of records}")
    return marker


def read_condition_file(path: Path, root: Path) -> list[CompactTrial]:
    """Every trial of one ``<planner>.jsonl.gz``.

    Parameters
    ----------
    path
        The condition file.
    root
        The compact directory.

    Returns
    -------
    list of CompactTrial
        In file order.

    Raises
    ------
    RecordError
        If the file is unreadable or malformed.
    """
    try:
        with gzip.open(path, "rt", encoding="utf-8") as handle:
            lines = handle.read().splitlines()
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise RecordError(path, f"cannot be read as gzip text ({exc})") from None
    if not lines:
        raise RecordError(path, "is empty (no header line)")
    try:
        decoded = [json.loads(text) for text in lines]
    except json.JSONDecodeError as exc:
        raise RecordError(path, f"line {exc.lineno}: not valid JSON ({exc.msg})") from None
    header = decoded[0]
    if (
        not isinstance(header, dict)
        or header.get("format") != FORMAT
        or not isinstance(header.get("config_common"), dict)
    ):
        raise RecordError(path, f"line 1 is not a {FORMAT!r} condition header")
    trials = []
    for number, line in enumerate(decoded[1:], start=2):
        if not isinstance(line, dict):
            raise RecordError(path, f"line {number} must be a JSON object")
        trials.append(decode_trial(line, header, root, path, number))
    if header.get("n_records") != len(trials):
        raise RecordError(
            path, f"header says {header.get('n_records')} records, the file holds {len(trials)}"
        )
    return trials


def read_compact(root: Path) -> CompactRecords:
    """Read every trial of a compact directory (module docstring).

    Parameters
    ----------
    root
        The compact directory.

    Returns
    -------
    CompactRecords
        The marker, every trial (in the order of the marker's sorted file names, then of the
        lines) and the raw directory's unreadable record files that the marker lists.

    Raises
    ------
    RecordError
        If the marker or a condition file is malformed, a listed file is missing, or a condition
        file is not listed.
    """
    marker = read_marker(root)
    listed = {str(name): n for name, n in marker["files"].items()}
    present = {p.relative_to(root).as_posix() for p in root.glob(f"*/*/*{CONDITION_SUFFIX}")}
    unlisted = sorted(present - set(listed))
    if unlisted:
        raise RecordError(root / MARKER_FILE, f"does not list the condition files {unlisted}")
    trials: list[CompactTrial] = []
    for name in sorted(listed):
        path = root / name
        if not path.is_file():
            raise RecordError(root / MARKER_FILE, f"lists {name}, which is missing")
        trials.extend(read_condition_file(path, root))
    problems = tuple((root / str(p["path"]), str(p["message"])) for p in marker.get("problems", []))
    return CompactRecords(root=root, marker=marker, trials=tuple(trials), problems=problems)
