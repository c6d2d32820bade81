"""Check the records of a sweep against its manifest and tabulate one row per trial (S1, S10).

Missing, duplicate, failed and unexpected trials are kept as explicit entries of a
:class:`Collection` (and rows of the trial table), never dropped silently; every output states the
gaps through :meth:`Completeness.sentence`.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.compact import CONDITION_SUFFIX, is_compact, load_compact_records, read_condition_file
from analysis.records import (
    RECORD_FILE,
    LoadedManifest,
    LoadedRecord,
    LoadResult,
    RecordError,
    RecordProblem,
    load_manifest,
    load_records,
    relative_path,
)
from records import (
    BOOKKEEPING_KEYS,
    FLOAT_FORMAT,
    LayoutError,
    PairingProblem,
    TrialKey,
    format_float,
    iterations_mean,
    pairing_problems,
    trial_dir,
)
from records import config_differences as differing_keys

KEY_COLUMNS = ("env", "human", "planner", "trial")
PAIR_COLUMNS = ("env", "human", "trial")

STATUS_MISSING = "missing"

CONFIG_KEYS_PER_TRIAL = frozenset(
    {"trial", "seed", "experiment", "job", "output_dir"} | BOOKKEEPING_KEYS
)
"""Config key names allowed to differ between the trials of one (env, behaviour, planner):
they identify the trial or the run, not the method."""

TRIAL_COLUMNS = (
    "env",
    "human",
    "planner",
    "trial",
    "seed",
    "status",
    "n_itr",
    "reached_goal",
    "n_collisions",
    "n_safe_collisions",
    "n_unsafe_collisions",
    "plan_time_mean",
    "iterations_mean",
    "feasible_share",
    "min_distance",
    "containment_position_rate",
    "containment_velocity_rate",
    "wall_time_s",
    "omega_max_judged",
    "git_commit",
    "config_hash",
    "error",
    "n_record_files",
    "record_path",
)

STOPS_COLUMN = "n_protective_stops"
"""Column of the trials table: steps at which SSM's monitor stopped the robot (the record's
``summary.n_protective_stops``, docs/method.md S13.5); present only when some record has it."""

NLP_COLUMN = "nlp_evaluation"
"""Column of the trials table: ``compiled``, ``interpreted`` or ``mixed`` (the record's ``nlp``,
docs/records.md); present only when some record has it. PlanTime depends on it."""


@dataclass(frozen=True)
class Duplicate:
    """Several record files that declare the same grid key; ``used`` is the one analysed."""

    key: TrialKey
    used: Path
    set_aside: tuple[Path, ...]


@dataclass(frozen=True)
class PathMismatch:
    """A record whose declared key does not match where it lies in the directory layout."""

    path: Path
    key: TrialKey


@dataclass(frozen=True)
class MixedProvenance:
    """One finding of mixed code versions or configs (S10 requires one code version)."""

    kind: str
    message: str
    files: tuple[Path, ...]
    """The records involved, those of the smallest groups (the odd ones) first."""


@dataclass(frozen=True)
class Completeness:
    """How much of the expected grid the records cover."""

    has_manifest: bool
    n_expected: int
    n_records: int
    n_ok: int
    """Ok records of expected trials (records not in the manifest are ``n_unexpected``)."""
    n_failed: int
    n_missing: int
    n_duplicate_keys: int
    n_unexpected: int
    n_unreadable: int

    @property
    def complete(self) -> bool:
        """True when every expected trial has exactly one ok record and nothing is odd."""
        return (
            self.has_manifest
            and self.n_ok == self.n_expected
            and self.n_failed == 0
            and self.n_missing == 0
            and self.n_duplicate_keys == 0
            and self.n_unreadable == 0
            and self.n_unexpected == 0
        )

    def sentence(self) -> str:
        """One line that every output carries to state the gaps of the grid."""
        if not self.has_manifest:
            head = (
                f"No manifest: analysed the {self.n_ok} ok trial(s) found "
                f"({self.n_failed} failed); completeness against the expected grid is unknown"
            )
        elif self.complete:
            return f"Complete grid: {self.n_ok} of {self.n_expected} expected trials ok."
        elif self.n_ok == self.n_expected and not (self.n_failed or self.n_missing):
            head = (  # every expected trial is there, but the records hold more than the grid
                f"NOT the manifest's grid: {self.n_ok} of {self.n_expected} expected trials ok"
            )
        else:
            head = (
                f"PARTIAL grid: {self.n_ok} of {self.n_expected} expected trials ok, "
                f"{self.n_missing} missing, {self.n_failed} failed"
            )
        extras = []
        if self.n_duplicate_keys:
            extras.append(f"{self.n_duplicate_keys} key(s) with duplicate records")
        if self.n_unexpected:
            extras.append(f"{self.n_unexpected} record(s) not in the manifest")
        if self.n_unreadable:
            extras.append(f"{self.n_unreadable} unreadable record file(s)")
        return head + ("; " + ", ".join(extras) if extras else "") + "."


@dataclass(frozen=True)
class Collection:
    """The records of one sweep, checked against its manifest."""

    root: Path
    manifest: LoadedManifest | None
    records: Mapping[TrialKey, LoadedRecord]
    expected: tuple[TrialKey, ...]
    missing: tuple[TrialKey, ...]
    unexpected: tuple[TrialKey, ...]
    duplicates: tuple[Duplicate, ...]
    problems: tuple[RecordProblem, ...]
    path_mismatches: tuple[PathMismatch, ...]
    mixed: tuple[MixedProvenance, ...]
    unpaired: tuple[PairingProblem, ...] = ()
    """Trials of one (env, behaviour, trial) whose planners differ in seed or initial dataset:
    the signed-rank tests would pair trials that did not see the same trial (S1.5)."""

    @property
    def ok_records(self) -> list[LoadedRecord]:
        """Records with status ok, in key order."""
        return [r for k, r in sorted(self.records.items()) if r.ok]

    @property
    def failed(self) -> list[LoadedRecord]:
        """Records with status failed, in key order."""
        return [r for k, r in sorted(self.records.items()) if not r.ok]

    @property
    def completeness(self) -> Completeness:
        """Counts of ok / failed / missing / duplicate / unexpected / unreadable trials."""
        expected = set(self.expected)
        in_grid = [r for k, r in self.records.items() if k in expected]
        n_ok = sum(1 for r in in_grid if r.ok)
        return Completeness(
            has_manifest=self.manifest is not None,
            n_expected=len(self.expected),
            n_records=len(self.records),
            n_ok=n_ok,
            n_failed=len(in_grid) - n_ok,
            n_missing=len(self.missing),
            n_duplicate_keys=len(self.duplicates),
            n_unexpected=len(self.unexpected),
            n_unreadable=len(self.problems),
        )

    def expected_per_cell(self) -> dict[tuple[str, str, str], int]:
        """Expected number of trials per (env, human, planner); from the manifest if any."""
        keys: Iterable[TrialKey] = self.expected if self.manifest is not None else self.records
        counts: dict[tuple[str, str, str], int] = defaultdict(int)
        for key in keys:
            counts[(key.env, key.human, key.planner)] += 1
        return dict(counts)


def canonical_record_path(root: Path, key: TrialKey) -> Path:
    """Where the record of ``key`` lies (:func:`records.trial_dir`, then ``record.json``);
    lexically, where a link in the way makes :func:`records.trial_dir` refuse the folder (a
    record found through it is then not the canonical one)."""
    try:
        return trial_dir(root, key) / RECORD_FILE
    except LayoutError:
        return root / key.env / key.human / key.planner / f"trial_{key.trial:02d}" / RECORD_FILE


def _choose(canonical: Path, records: Sequence[LoadedRecord]) -> LoadedRecord:
    for record in records:
        if record.path == canonical:
            return record
    return sorted(records, key=lambda r: str(r.path))[0]


def config_differences(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """Dotted config paths whose values differ between two configs, ignoring per-trial keys.

    Parameters
    ----------
    a, b
        Two resolved configs.

    Returns
    -------
    list of str
        Sorted dotted paths that differ (present in one only, or with different values), except
        those whose first or last component is in :data:`CONFIG_KEYS_PER_TRIAL`.
    """
    return [key for key, _, _ in differing_keys(a, b, CONFIG_KEYS_PER_TRIAL)]


def find_mixed_provenance(records: Sequence[LoadedRecord]) -> list[MixedProvenance]:
    """Find records from different code versions, experiments or configs (S10).

    Parameters
    ----------
    records
        The records to compare (one per key).

    Returns
    -------
    list of MixedProvenance
        Empty if all records share one git commit and one experiment name, and within each
        (env, behaviour, planner) the configs agree except for per-trial keys.
    """
    out = []
    for kind, attribute in (
        ("git_commit", lambda r: r.provenance.git_commit),
        ("experiment", lambda r: r.experiment),
    ):
        groups: dict[Any, list[Path]] = defaultdict(list)
        for record in records:
            groups[attribute(record)].append(record.path)
        if len(groups) > 1:
            parts = [
                f"{value!s} ({len(paths)} records)"
                for value, paths in sorted(groups.items(), key=str)
            ]
            out.append(
                MixedProvenance(
                    kind,
                    f"records come from {len(groups)} different {kind} values: " + ", ".join(parts),
                    # smallest groups first: the odd records are named before the error is cut
                    tuple(p for paths in sorted(groups.values(), key=len) for p in paths),
                )
            )
    cells: dict[tuple[str, str, str], list[LoadedRecord]] = defaultdict(list)
    for record in records:
        cells[(record.key.env, record.key.human, record.key.planner)].append(record)
    for cell, members in sorted(cells.items()):
        by_hash: dict[str, list[LoadedRecord]] = defaultdict(list)
        for record in members:
            by_hash[record.config_hash].append(record)
        if len(by_hash) <= 1:
            continue
        reference = next(iter(by_hash.values()))[0]
        differing: set[str] = set()
        files: list[Path] = []
        for group in by_hash.values():
            diff = config_differences(reference.config, group[0].config)
            if diff:
                differing.update(diff)
                files.extend(r.path for r in group)
        if differing:
            out.append(
                MixedProvenance(
                    "config",
                    f"{'/'.join(cell)}: {len(by_hash)} config hashes; configs differ in "
                    + ", ".join(sorted(differing)),
                    (reference.path, *files),
                )
            )
    return out


def collect(loaded: LoadResult, manifest: LoadedManifest | None) -> Collection:
    """Match the loaded records against the manifest.

    Parameters
    ----------
    loaded
        Result of :func:`analysis.records.load_records`.
    manifest
        The sweep manifest, or None if there is none (then the records define the grid).

    Returns
    -------
    Collection
        One record per key (duplicates resolved and reported), missing / unexpected keys, path
        mismatches and mixed-provenance findings.
    """
    by_key: dict[TrialKey, list[LoadedRecord]] = defaultdict(list)
    canonical: dict[TrialKey, Path] = {}  # each key's path resolved once (a few syscalls each)
    mismatches = []
    for record in loaded.records:
        by_key[record.key].append(record)
        if record.key not in canonical:
            canonical[record.key] = canonical_record_path(loaded.root, record.key)
        if record.path != canonical[record.key]:
            mismatches.append(PathMismatch(record.path, record.key))
    chosen: dict[TrialKey, LoadedRecord] = {}
    duplicates = []
    for key, group in sorted(by_key.items()):
        used = _choose(canonical[key], group)
        chosen[key] = used
        if len(group) > 1:
            aside = tuple(sorted(r.path for r in group if r is not used))
            duplicates.append(Duplicate(key, used.path, aside))
    if manifest is not None:
        listed = set(manifest.trials)  # once: a set per key made this quadratic (3 s a report)
        expected = tuple(sorted(listed))
        missing = tuple(k for k in expected if k not in chosen)
        unexpected = tuple(k for k in sorted(chosen) if k not in listed)
    else:
        expected = tuple(sorted(chosen))
        missing = ()
        unexpected = ()
    return Collection(
        root=loaded.root,
        manifest=manifest,
        records=chosen,
        expected=expected,
        missing=missing,
        unexpected=unexpected,
        duplicates=tuple(duplicates),
        problems=loaded.problems,
        path_mismatches=tuple(mismatches),
        mixed=tuple(find_mixed_provenance(list(chosen.values()))),
        unpaired=tuple(pairing_problems(chosen.values())),
    )


def _row(record: LoadedRecord, n_files: int, root: Path) -> dict[str, Any]:
    summary = record.summary
    row: dict[str, Any] = {
        "env": record.key.env,
        "human": record.key.human,
        "planner": record.key.planner,
        "trial": record.key.trial,
        "seed": record.seed,
        "status": record.status,
        "omega_max_judged": record.omega_max_judged,
        "git_commit": record.provenance.git_commit,
        "config_hash": record.config_hash,
        "error": None if record.error is None else f"{record.error.type}: {record.error.message}",
        "n_record_files": n_files,
        "record_path": relative_path(record.path, root),
        "wall_time_s": record.provenance.wall_time_s,
        NLP_COLUMN: None if record.nlp is None else record.nlp.kind,
        STOPS_COLUMN: None if summary is None else summary.n_protective_stops,
    }
    if summary is not None:
        row.update(
            n_itr=summary.n_itr,
            reached_goal=summary.reached_goal,
            n_collisions=summary.n_collisions,
            n_safe_collisions=summary.n_safe_collisions,
            n_unsafe_collisions=summary.n_unsafe_collisions,
            plan_time_mean=summary.plan_time_mean,
            iterations_mean=iterations_mean(record.steps),
            feasible_share=summary.feasible_share,
            min_distance=summary.min_distance,
            containment_position_rate=summary.containment_position_rate,
            containment_velocity_rate=summary.containment_velocity_rate,
            wall_time_s=summary.wall_time_s,
        )
    return row


def trials_frame(collection: Collection) -> pd.DataFrame:
    """One row per trial: every record, plus one ``status='missing'`` row per missing key.

    Parameters
    ----------
    collection
        The checked records.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`TRIAL_COLUMNS`, sorted by key; metric columns are NaN for failed and
        missing trials. ``n_record_files`` > 1 marks a key with duplicate records;
        ``record_path`` is relative to the sweep directory.
    """
    n_files = {d.key: 1 + len(d.set_aside) for d in collection.duplicates}
    rows = [_row(r, n_files.get(k, 1), collection.root) for k, r in collection.records.items()]
    for key in collection.missing:
        rows.append(
            {
                "env": key.env,
                "human": key.human,
                "planner": key.planner,
                "trial": key.trial,
                "status": STATUS_MISSING,
                "n_record_files": 0,
            }
        )
    # How the NLP was evaluated is a column only when some record says (records written before
    # the field existed have none: their tables stay as they were).
    optional = [c for c in (NLP_COLUMN, STOPS_COLUMN) if any(r.get(c) is not None for r in rows)]
    frame = pd.DataFrame(rows, columns=[*TRIAL_COLUMNS, *optional])
    numeric = [
        "n_itr",
        "n_collisions",
        "n_safe_collisions",
        "n_unsafe_collisions",
        "plan_time_mean",
        "iterations_mean",
        "feasible_share",
        "min_distance",
        "containment_position_rate",
        "containment_velocity_rate",
        "wall_time_s",
        "omega_max_judged",
    ]
    numeric += [c for c in (STOPS_COLUMN,) if c in frame.columns]
    frame = frame.astype({name: "float64" for name in numeric})
    frame = frame.astype({"trial": "int64", "n_record_files": "int64"})
    return frame.sort_values(list(KEY_COLUMNS), kind="stable").reset_index(drop=True)


def ok_trials(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows of trials with status ok (the ones with metrics).

    Parameters
    ----------
    frame
        Output of :func:`trials_frame`.

    Returns
    -------
    pandas.DataFrame
        A copy holding only ok trials.
    """
    return frame.loc[frame["status"] == "ok"].copy()


def mean_and_se(values: np.ndarray) -> tuple[float, float, int]:
    """Mean, standard error (sample std / sqrt(n)) and n of the finite values.

    Parameters
    ----------
    values
        1-D array; NaNs are ignored.

    Returns
    -------
    tuple of (float, float, int)
        NaN mean for n = 0; NaN standard error for n < 2.
    """
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    n = int(finite.size)
    if n == 0:
        return (float("nan"), float("nan"), 0)
    se = float(np.std(finite, ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    return (float(np.mean(finite)), se, n)


def write_csv(frame: pd.DataFrame, path: Path, exact: bool = False) -> Path:
    """Write a table as every committed CSV is written: floats at 12 significant digits.

    The one CSV writer of the analysis (``records.FLOAT_DIGITS``; records/text.py says why).

    Parameters
    ----------
    frame
        The table (its index is not written).
    path
        Target file; its folder is created.
    exact
        Write every float with all its digits instead (the shortest text that reads back as
        the same double): for a table that is the input of a later analysis, such as the
        ablation's summaries, whose statistics (the ties of a signed-rank test) must see the
        values the records hold. Such a table is written once by its run, never rebuilt by
        ``make report``, so the CPU it is read on does not change it.

    Returns
    -------
    Path
        ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    # float_format reaches float columns only; a float inside a mixed (object) column is
    # formatted here the same way.
    if exact:
        frame.to_csv(path, index=False)
        return path
    mixed = frame.select_dtypes(include="object", exclude="str").columns
    if len(mixed):
        frame = frame.assign(
            **{
                str(c): frame[c].map(lambda v: format_float(v) if isinstance(v, float) else v)
                for c in mixed
            }
        )
    frame.to_csv(path, index=False, float_format=FLOAT_FORMAT)
    return path


def read_csv(path: Path) -> pd.DataFrame:
    """Read a table :func:`write_csv` wrote: only an empty field is missing.

    pandas by default also reads ``None``, ``NA``, ``null`` or ``nan`` as missing, which would
    turn the label of the unconstrained baseline, ``None``, into NaN.
    """
    return pd.read_csv(path, keep_default_na=False, na_values=[""])


class InputError(Exception):
    """The input directory cannot be analysed; the message names the directory or files."""


MAX_LISTED_FILES = 20
"""How many file names an error message lists before summarising the rest."""


def list_files(paths: Sequence[Path], limit: int = MAX_LISTED_FILES) -> str:
    """Paths one per line (indented), at most ``limit`` then a count of the rest.

    Parameters
    ----------
    paths
        Files to name.
    limit
        Maximum listed.

    Returns
    -------
    str
        Text for an error message.
    """
    lines = [f"  {p}" for p in paths[:limit]]
    if len(paths) > limit:
        lines.append(f"  ... and {len(paths) - limit} more")
    return "\n".join(lines)


def gather(root: Path, exclude: Sequence[Path] = (), allow_unreadable: bool = False) -> Collection:
    """Load and check the records under ``root`` (I/O), refusing unusable input.

    Parameters
    ----------
    root
        The sweep directory.
    exclude
        Directories not to search (the report directory).
    allow_unreadable
        If True, unreadable records are kept in ``Collection.problems`` instead of being fatal.

    Returns
    -------
    Collection
        The checked records. A compact directory (docs/records.md) is detected and read
        transparently.

    Raises
    ------
    InputError
        If ``root`` is not a directory, holds no record (empty or foreign directory), the
        manifest or the compact files are malformed, or (unless ``allow_unreadable``) some record
        cannot be read.
    """
    if not root.is_dir():
        raise InputError(f"{root} is not a directory")
    try:
        manifest = load_manifest(root)
    except RecordError as exc:
        raise InputError(f"malformed manifest: {exc}") from None
    if is_compact(root):
        try:
            loaded = load_compact_records(root)
        except RecordError as exc:
            raise InputError(f"malformed compact records: {exc}") from None
    else:
        loaded = load_records(root, exclude)
    if loaded.problems and not allow_unreadable:
        details = "\n".join(f"  {p.path}: {p.message}" for p in loaded.problems)
        raise InputError(
            f"{len(loaded.problems)} record file(s) under {root} cannot be read "
            f"(fix or remove them, or pass --skip-unreadable to report them and go on):\n{details}"
        )
    if not loaded.records:
        if loaded.problems:
            raise InputError(f"no readable trial record under {root} (all are unreadable)")
        if manifest is not None:
            raise InputError(
                f"{manifest.path} lists {len(manifest.trials)} trial(s) but no record "
                f"({RECORD_FILE}) exists under {root}"
            )
        if loaded.n_other_files:
            raise InputError(
                f"{root} does not look like a sweep directory: it holds {loaded.n_other_files} "
                f"file(s) but no {RECORD_FILE} and no manifest.json"
            )
        raise InputError(f"{root} is empty: no {RECORD_FILE} and no manifest.json found")
    return collect(loaded, manifest)


def gather_cell(root: Path, env: str, human: str, planner: str) -> Collection:
    """The records of one (env, behaviour, planner) cell under ``root`` (I/O).

    In a compact directory only the cell's condition file is decoded (a figure of a few trials
    of one cell needs neither the other 1300 records nor their checks); its records are chosen
    by :func:`collect` as :func:`gather` chooses them. Any other directory, or a compact one
    without that file, is read whole by :func:`gather`.

    Parameters
    ----------
    root
        The sweep directory.
    env, human, planner
        The cell.

    Returns
    -------
    Collection
        The cell's records (all of ``root``'s when it is not compact).

    Raises
    ------
    InputError
        As :func:`gather`, or if the cell's condition file is malformed.
    """
    path = root / env / human / f"{planner}{CONDITION_SUFFIX}"
    if not (root.is_dir() and is_compact(root) and path.is_file()):
        return gather(root, exclude=[root / "report"])
    try:
        records = sorted(read_condition_file(path, root), key=lambda r: r.path)
    except RecordError as exc:
        raise InputError(f"malformed compact records: {exc}") from None
    return collect(LoadResult(root, tuple(records)), None)
