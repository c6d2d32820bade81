"""The compact form of a sweep directory: every record, the near-contact sub-steps, a few MB.

A raw sweep directory (docs/design.md) holds per trial a ``record.json`` and a
``trajectory.npz``; 1350 trials are over 100 MB. The compact copy keeps what the analysis and the
audit read, exactly (floats as JSON, which round-trips float64), so that ``python -m analysis``
and ``python -m analysis.audit`` give the same outputs on it as on the raw directory. Layout::

    OUT/compact.json                       marker: format, version, contact margin, files, ...
    OUT/manifest.json                      the sweep manifest, copied byte for byte
    OUT/<env>/<human>/<planner>.jsonl.gz   line 1: the condition's header; then one trial a line

Per trial it keeps the record as written (key, seed, status, error, config_hash, provenance, gp,
omega_max_judged, summary, steps) except the per-step fields the analysis never reads
(:data:`DROPPED_STEP_FIELDS`); the config is stored once per condition file (the top-level keys
all its trials share) plus each trial's own keys, and verified on reading against a SHA-256 of
the trial's full config. In place of ``trajectory.npz`` it keeps the judged sub-steps (1..S, S8)
closer than :data:`analysis.records.CONTACT_MARGIN` (indices, positions and velocities in
float64) and each step's exact minimum distance over its sub-steps 1..S: enough to recompute
every collision, its impact potential (S5) and ``summary.min_distance`` exactly. The full format:
docs/records.md. This module chooses what is kept and writes it; the format's names and its one
reader are :mod:`records.compact` (also read by ``make status``), which
:func:`load_compact_records` wraps into the analysis's :class:`~analysis.records.LoadedRecord`.

Usage::

    python -m analysis.compact DIR OUT [--skip-unreadable] [--force] [--margin M]

Exit status: 0 written; 2 unusable input (no records, unreadable records without
``--skip-unreadable``, a collision distance not below the contact margin, OUT not empty).
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import io
import json
import shutil
import sys
import time
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import records
from analysis.records import (
    CONTACT_MARGIN,
    MANIFEST_FILE,
    LoadedRecord,
    LoadResult,
    NearContacts,
    RecordError,
    RecordProblem,
    find_record_paths,
    judged_as_original,
    load_record,
    near_contacts,
    relative_path,
)
from analysis.safety import positive_number, safety_parameters
from records.checks import canonical_json as _canonical
from records.compact import (
    CONDITION_SUFFIX,
    CONTACT_ARRAYS,
    FORMAT,
    FORMAT_VERSION,
    MARKER_FILE,
    CompactTrial,
    config_digest,
    decode_trial,
    is_compact,
    read_compact,
)
from records.compact import read_condition_file as read_trials

DROPPED_STEP_FIELDS: tuple[tuple[str, ...], ...] = (
    ("solver_plan",),
    ("max_violation",),
    ("ellipsoids", "velocity"),
    ("plan", "robot_velocity"),
    ("plan", "control"),
)
"""Per-step record fields the compact form leaves out: nothing in ``analysis`` reads them (the
velocity ellipsoids, the plan's velocities and controls, the solver's raw answer); Fig. 4 draws
the position ellipsoids and plan positions, which are kept."""

GZIP_LEVEL = 9
EXIT_OK = 0
EXIT_INPUT = 2


class CompactError(Exception):
    """The directory cannot be compacted; the message names the directory or the record."""


# --------------------------------------------------------------------------------------------
# Encoding (pure)


def _drop(node: Any, path: tuple[str, ...]) -> Any:
    """``node`` with the field at ``path`` set to its default (optional fields, left out)."""
    head, rest = path[0], path[1:]
    if rest:
        child = getattr(node, head)
        return node if child is None else replace(node, **{head: _drop(child, rest)})
    (spec,) = [f for f in dataclasses.fields(node) if f.name == head]
    return replace(node, **{head: spec.default})


def trim_record(record: records.TrialRecord) -> dict[str, Any]:
    """The JSON of a record without ``config`` and without :data:`DROPPED_STEP_FIELDS`.

    Parameters
    ----------
    record
        The record.

    Returns
    -------
    dict
        What a trial line keeps (:mod:`records.codec` leaves the dropped, optional fields out).
    """
    steps = []
    for step in record.steps:
        for path in DROPPED_STEP_FIELDS:
            step = _drop(step, path)
        steps.append(step)
    out = records.TrialRecord.to_json(replace(record, steps=tuple(steps)))
    del out["config"]
    return out


def encode_contacts(contacts: NearContacts, shared_time: np.ndarray | None) -> dict[str, Any]:
    """The JSON object of a trial's near contacts (docs/records.md, ``contacts``).

    Parameters
    ----------
    contacts
        From :func:`analysis.records.near_contacts` with the margin :data:`CONTACT_MARGIN`.
    shared_time
        The condition header's ``time``; ``time`` is written only if it differs.

    Returns
    -------
    dict
        Plain JSON values (float64 as JSON numbers, exact).
    """
    out: dict[str, Any] = {
        "margin": contacts.margin,
        "n_steps": contacts.n_steps,
        "step_min_distance": contacts.step_min_distance.tolist(),
        "step": contacts.step.tolist(),
        "substep": contacts.substep.tolist(),
    }
    for name in CONTACT_ARRAYS:
        out[name] = np.asarray(getattr(contacts, name)).tolist()
    if shared_time is None or not np.array_equal(shared_time, contacts.time):
        out["time"] = contacts.time.tolist()
    return out


# --------------------------------------------------------------------------------------------
# Reading: records.compact, as the analysis's LoadedRecord


def loaded_record(trial: CompactTrial) -> LoadedRecord:
    """A trial read by :mod:`records.compact` as the analysis holds it.

    Parameters
    ----------
    trial
        A decoded trial line.

    Returns
    -------
    LoadedRecord
        The record at its re-rooted path, with ``contacts`` (or ``trajectory_problem``) and
        ``stored_in`` set.
    """
    contacts = trial.contacts
    return LoadedRecord.of(
        trial.record,
        trial.path,
        contacts=contacts,
        trajectory_problem=trial.trajectory_problem,
        stored_in=trial.stored_in,
    )


def read_condition_file(path: Path, root: Path) -> list[LoadedRecord]:
    """Every trial record of one ``<planner>.jsonl.gz``, read by :mod:`records.compact`.

    Parameters
    ----------
    path
        The condition file.
    root
        The compact directory.

    Returns
    -------
    list of LoadedRecord
        In file order.

    Raises
    ------
    RecordError
        If the file is unreadable or malformed.
    """
    return [loaded_record(trial) for trial in read_trials(path, root)]


def load_compact_records(root: Path) -> LoadResult:
    """Read every record of a compact directory, as :func:`analysis.records.load_records` does.

    Parameters
    ----------
    root
        The compact directory.

    Returns
    -------
    LoadResult
        The records sorted by (re-rooted) path, as a raw directory lists them, and the unreadable
        records of the raw directory (kept in the marker) as problems.

    Raises
    ------
    RecordError
        If the marker or a condition file is malformed, a listed file is missing, or a condition
        file is not listed (:func:`records.compact.read_compact`).
    """
    found = read_compact(root)
    loaded = sorted((loaded_record(trial) for trial in found.trials), key=lambda r: r.path)
    problems = tuple(RecordProblem(path, message) for path, message in found.problems)
    return LoadResult(root, tuple(loaded), problems, n_other_files=0)


# --------------------------------------------------------------------------------------------
# Writing (I/O)


@dataclass(frozen=True)
class CompactionResult:
    """What :func:`compact_directory` wrote."""

    out: Path
    n_records: int
    n_problems: int
    files: Mapping[str, int]
    """Condition file (relative to ``out``) -> number of records."""
    n_bytes: int
    """Total size of everything written."""
    seconds: float


@dataclass(frozen=True)
class _Source:
    record: LoadedRecord
    relative: str
    contacts: NearContacts | None
    problem: str | None


def _read_source(root: Path, path: Path, margin: float) -> _Source:
    record = load_record(path)
    contacts: NearContacts | None = None
    problem: str | None = None
    if record.ok:
        distance = safety_parameters(record.config).collision_distance
        if not distance < margin:
            raise CompactError(
                f"{path}: collision distance {distance:g} m is not below the contact margin "
                f"{margin:g} m; the compact form could not show its collisions"
            )
        try:
            contacts = near_contacts(
                records.read_trajectory(record.trajectory_path),
                margin,
                step_ends=judged_as_original(record.config),
            )
        except RecordError as exc:
            problem = exc.detail
    return _Source(record, relative_path(path, root), contacts, problem)


def _gzip(text: str) -> bytes:
    """Deterministic gzip (no file name, mtime 0): the same records give the same bytes."""
    buffer = io.BytesIO()
    with gzip.GzipFile(
        filename="", mode="wb", fileobj=buffer, mtime=0, compresslevel=GZIP_LEVEL
    ) as handle:
        handle.write(text.encode("utf-8"))
    return buffer.getvalue()


def _condition_text(sources: Sequence[_Source], out: Path, name: str) -> str:
    key = sources[0].record.key
    common = records.common_config([s.record.config for s in sources])
    first_time = next((s.contacts.time for s in sources if s.contacts is not None), None)
    header = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "env": key.env,
        "human": key.human,
        "planner": key.planner,
        "n_records": len(sources),
        "config_common": common,
        "time": None if first_time is None else first_time.tolist(),
    }
    lines = [_canonical(header)]
    for source in sources:
        config = source.record.config
        line = {
            "source_path": source.relative,
            "config_sha256": config_digest(config),
            "config_own": {k: config[k] for k in sorted(config) if k not in common},
            "record": trim_record(source.record),
            "contacts": (
                None if source.contacts is None else encode_contacts(source.contacts, first_time)
            ),
            "trajectory_problem": source.problem,
        }
        text = _canonical(line)
        _verify(text, header, source, out / name, len(lines) + 1)
        lines.append(text)
    return "\n".join(lines) + "\n"


def _verify(text: str, header: Mapping[str, Any], source: _Source, path: Path, n: int) -> None:
    """Decode a freshly encoded line and check it gives back the kept record and contacts."""
    decoded = loaded_record(
        decode_trial(json.loads(text), json.loads(_canonical(header)), path.parent, path, n)
    )
    expected = trim_record(source.record) | {"config": source.record.config}
    got = trim_record(decoded) | {"config": decoded.config}
    if _canonical(got) != _canonical(expected):
        raise CompactError(f"{source.relative}: the compact record does not decode to the original")
    if (decoded.contacts is None) != (source.contacts is None):
        raise CompactError(f"{source.relative}: the contacts do not decode to the original")
    if decoded.contacts is not None and source.contacts is not None:
        for name in ("time", "step_min_distance", "step", "substep", *CONTACT_ARRAYS):
            a, b = getattr(decoded.contacts, name), getattr(source.contacts, name)
            if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
                raise CompactError(f"{source.relative}: contacts.{name} does not round-trip")


def compact_directory(
    source: Path,
    out: Path,
    skip_unreadable: bool = False,
    force: bool = False,
    margin: float = CONTACT_MARGIN,
) -> CompactionResult:
    """Write the compact copy of a raw sweep directory (module docstring, docs/records.md).

    Parameters
    ----------
    source
        The raw sweep directory (``record.json`` + ``trajectory.npz`` per trial).
    out
        The compact directory to write; must not exist or be empty unless ``force``.
    skip_unreadable
        Keep unreadable records as listed problems (as ``--skip-unreadable`` of the analysis
        reports them) instead of refusing.
    force
        Replace a previous compact copy in ``out`` (its marker, manifest and condition files).
    margin
        Keep the sub-steps closer than this (m); must exceed every record's collision distance.

    Returns
    -------
    CompactionResult
        Files written, counts, size and time.

    Raises
    ------
    CompactError
        If ``source`` holds no record, a record is unreadable (unless ``skip_unreadable``), a
        collision distance is not below :data:`analysis.records.CONTACT_MARGIN`, a record does
        not round-trip, or ``out`` is not empty.
    """
    started = time.perf_counter()
    if not source.is_dir():
        raise CompactError(f"{source} is not a directory")
    if out.exists() and any(out.iterdir()):
        if not (force and is_compact(out)):
            raise CompactError(
                f"{out} is not empty (pass --force to replace a previous compact copy)"
            )
        for stale in out.glob(f"*/*/*{CONDITION_SUFFIX}"):
            stale.unlink()
        (out / MARKER_FILE).unlink()
    groups: dict[tuple[str, str, str], list[_Source]] = defaultdict(list)
    problems: list[dict[str, str]] = []
    for path in find_record_paths(source, exclude=[out]):
        try:
            item = _read_source(source, path, margin)
        except RecordError as exc:
            problems.append({"path": relative_path(path, source), "message": exc.detail})
            continue
        key = item.record.key
        groups[(key.env, key.human, key.planner)].append(item)
    if problems and not skip_unreadable:
        details = "\n".join(f"  {p['path']}: {p['message']}" for p in problems)
        raise CompactError(
            f"{len(problems)} record file(s) under {source} cannot be read "
            f"(pass --skip-unreadable to keep them as listed problems):\n{details}"
        )
    if not groups:
        raise CompactError(f"no readable trial record under {source}")
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, int] = {}
    n_bytes = 0
    for (env, human, planner), sources in sorted(groups.items()):
        sources.sort(key=lambda s: (s.record.key.trial, s.relative))
        name = f"{env}/{human}/{planner}{CONDITION_SUFFIX}"
        data = _gzip(_condition_text(sources, out, name))
        target = out / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
        files[name] = len(sources)
        n_bytes += len(data)
    manifest = source / MANIFEST_FILE
    if manifest.is_file():
        shutil.copyfile(manifest, out / MANIFEST_FILE)
        n_bytes += manifest.stat().st_size
    marker = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "contact_margin": margin,
        "dropped_step_fields": [".".join(p) for p in DROPPED_STEP_FIELDS],
        "n_records": sum(files.values()),
        "files": files,
        "problems": problems,
        "documentation": "docs/records.md",
    }
    marker_text = json.dumps(marker, indent=1, sort_keys=True) + "\n"
    (out / MARKER_FILE).write_text(marker_text, encoding="utf-8")
    n_bytes += len(marker_text.encode())
    return CompactionResult(
        out=out,
        n_records=sum(files.values()),
        n_problems=len(problems),
        files=files,
        n_bytes=n_bytes,
        seconds=time.perf_counter() - started,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.compact DIR OUT [options]`` (module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.compact", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("directory", type=Path, help="raw sweep directory")
    parser.add_argument("out", type=Path, help="compact directory to write")
    parser.add_argument(
        "--skip-unreadable",
        action="store_true",
        help="keep unreadable records as listed problems instead of refusing",
    )
    parser.add_argument(
        "--force", action="store_true", help="replace a previous compact copy in OUT"
    )
    parser.add_argument(
        "--margin",
        type=positive_number,
        default=CONTACT_MARGIN,
        help=f"keep sub-steps closer than this, m (default {CONTACT_MARGIN:g})",
    )
    args = parser.parse_args(argv)
    try:
        result = compact_directory(
            args.directory, args.out, args.skip_unreadable, args.force, args.margin
        )
    except (CompactError, RecordError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    per_trial = result.n_bytes / max(result.n_records, 1)
    print(
        f"wrote {result.n_records} records in {len(result.files)} condition files to "
        f"{result.out}: {result.n_bytes / 1e6:.2f} MB ({per_trial / 1e3:.1f} kB per record) "
        f"in {result.seconds:.1f} s"
        + (f"; {result.n_problems} unreadable record(s) listed" if result.n_problems else "")
    )
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
