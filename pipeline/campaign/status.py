"""Where a sweep stands: its records counted against its manifest (S9).

    python -m pipeline.campaign.status DIR            (or: make status EXP=paper)
    python -m pipeline.campaign.status DIR --json     (the same, machine-readable)

It only reads: ``DIR/manifest.json``, each expected trial's ``record.json`` and
``trajectory.npz`` and ``DIR/sweep_summary.json``. Records are written atomically
(write-then-rename, see :mod:`records.files`), so a record that exists is complete, and the
command gives a true count while the sweep runs. Temporary files of a write in progress are
never counted.

Every expected trial is in exactly one state:

``ok``
    an ``ok`` record that passes :func:`records.check_trial` (schema, summary consistent with
    its steps and its trajectory);
``failed``
    a ``failed`` record (listed with its error);
``pending``
    no record yet, while the sweep may still be running or was interrupted (no summary newer
    than the manifest): the trial is running or not started;
``missing``
    no record although the sweep that wrote the manifest has finished;
``unreadable``
    a ``record.json`` that does not parse under the schema, or an ok record that is not
    consistent with its trajectory or its own steps (never written by this code; listed with
    the reason).

Records under ``DIR`` whose trial is not in the manifest are counted as ``unexpected``. Trials
of one (env, behaviour, trial) whose planners do not share the seed and the initial dataset are
listed as unpaired (:func:`records.pairing_problems`: the signed-rank tests need them paired);
temporary files and running markers are listed too: writes in progress while a sweep runs, or
leftovers of a killed run (the next sweep removes them).

A finished run kept as compact records (docs/records.md), such as the committed
``results/paper/records``, is counted the same way from its condition files: ``DIR`` may be the
compact directory itself or the folder that holds it as ``records/`` (so ``make status
EXP=paper`` counts the committed run on a fresh clone); the records are read by the reader the
analysis uses (:func:`records.compact.read_compact`: the schema, each trial's config against
its digest) and checked for pairing, while ``python -m analysis`` checks them in full (the
audit).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import records
from pipeline.campaign.manifest import read_manifest
from records.compact import locate, read_compact

#: States of an expected trial, in display order.
STATES = ("ok", "failed", "pending", "missing", "unreadable")


@dataclass(frozen=True)
class TrialState:
    """The state of one expected trial."""

    env: str
    human: str
    planner: str
    trial: int
    state: str
    """One of :data:`STATES`."""
    error: str | None = None
    """First line of the error of a failed trial (type and message)."""

    @property
    def label(self) -> str:
        """``env/human/planner/trial_kk``, the trial's directory under the results folder."""
        return f"{self.env}/{self.human}/{self.planner}/trial_{self.trial:02d}"


@dataclass(frozen=True)
class SweepStatus:
    """Counts of a sweep's trials by state, per planner and in total."""

    results_dir: Path
    experiment: str
    created_at: str
    finished: bool
    """True iff ``sweep_summary.json`` is at least as recent as the manifest."""
    trials: tuple[TrialState, ...]
    n_unexpected: int = 0
    """Records under the results folder whose trial is not in the manifest."""
    planners: tuple[str, ...] = field(default=())
    """Planners in manifest order."""
    compact: bool = False
    """The records were read from a compact directory (a finished run, docs/records.md)."""
    unpaired: tuple[str, ...] = field(default=())
    """One line per (env, behaviour, trial) whose planners differ in seed or dataset."""
    leftovers: tuple[Path, ...] = field(default=())
    """Temporary files and running markers under the folder."""

    def counts(self, planner: str | None = None) -> dict[str, int]:
        """Number of trials per state, for one planner or (None) for all."""
        c = Counter(t.state for t in self.trials if planner is None or t.planner == planner)
        return {s: c.get(s, 0) for s in STATES}

    @property
    def failures(self) -> tuple[TrialState, ...]:
        """The failed trials, in manifest order."""
        return tuple(t for t in self.trials if t.state == "failed")

    @property
    def complete(self) -> bool:
        """Every expected trial has an ``ok`` record."""
        return all(t.state == "ok" for t in self.trials)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``--json``."""
        return {
            "results_dir": str(self.results_dir),
            "experiment": self.experiment,
            "created_at": self.created_at,
            "finished": self.finished,
            "compact": self.compact,
            "n_trials": len(self.trials),
            "total": self.counts(),
            "per_planner": {p: self.counts(p) for p in self.planners},
            "n_unexpected": self.n_unexpected,
            "unpaired": list(self.unpaired),
            "leftovers": [str(p) for p in self.leftovers],
            "failures": [
                {"key": t.label, "error": t.error}
                for t in self.trials
                if t.state in ("failed", "unreadable")
            ],
        }


#: Longest error text shown per failed trial (the record holds the full traceback).
_ERROR_CHARS = 240


def _error_line(error: records.TrialError | None) -> str:
    message = "" if error is None else error.message
    lines = [x.strip() for x in message.splitlines() if x.strip()]
    text = f"{'Error' if error is None else error.type}: {' / '.join(lines[:2])}"
    return text if len(text) <= _ERROR_CHARS else text[: _ERROR_CHARS - 3] + "..."


def _state(check: records.TrialCheck, finished: bool) -> tuple[str, str | None]:
    if check.state == "absent":
        return ("missing" if finished else "pending"), None
    if check.state == "invalid":
        return "unreadable", check.reason
    if check.state == "failed":
        return "failed", _error_line(None if check.record is None else check.record.error)
    return "ok", None


def _count_unexpected(results_dir: Path, expected: set[Path]) -> int:
    found = {p.parent for p in records.record_paths(results_dir)}
    return len(found - expected)


def _compact_status(root: Path) -> SweepStatus:
    manifest = read_manifest(root)
    found = {t.record.key: t.record for t in read_compact(root).trials}
    states: list[TrialState] = []
    planners: dict[str, None] = {}
    for key in manifest.trials:
        planners[key.planner] = None
        record = found.get(key)
        if record is None:
            state, error = "missing", None
        elif record.status == records.STATUS_OK:
            state, error = "ok", None
        else:
            state, error = "failed", _error_line(record.error)
        states.append(TrialState(key.env, key.human, key.planner, key.trial, state, error))
    return SweepStatus(
        results_dir=root,
        experiment=manifest.experiment,
        created_at=manifest.created_at or "",
        finished=True,
        trials=tuple(states),
        n_unexpected=len(set(found) - set(manifest.trials)),
        planners=tuple(planners),
        compact=True,
        unpaired=tuple(p.message for p in records.pairing_problems(found.values())),
    )


def sweep_status(results_dir: str | Path) -> SweepStatus:
    """Read the manifest of ``results_dir`` and the state of every trial it expects.

    Parameters
    ----------
    results_dir : str or Path
        The folder a sweep writes to (its ``results_dir``).

    Returns
    -------
    SweepStatus

    Raises
    ------
    FileNotFoundError, ValueError
        No manifest, or a manifest that is not valid (the message names the path).
    """
    root = Path(results_dir)
    compact = locate(root)
    if compact is not None and (compact == root or not (root / records.MANIFEST_FILE).is_file()):
        return _compact_status(compact)
    manifest = read_manifest(root)
    created_at = manifest.created_at or ""
    finished = False
    summary_path = root / records.SUMMARY_FILE
    if summary_path.is_file():
        try:
            summary = records.read_json(summary_path)
            # ISO 8601 UTC strings of one format compare in time order.
            finished = str(summary.get("finished_at", "")) >= created_at
        except (records.RecordError, AttributeError):
            finished = False
    states: list[TrialState] = []
    directories: set[Path] = set()
    planners: dict[str, None] = {}
    found: list[records.TrialRecord] = []
    for key in manifest.trials:
        planners[key.planner] = None
        try:
            directory = records.trial_dir(root, key)
            check = records.check_trial(directory, key)
        except records.LayoutError as refused:  # a link in the way: nothing there is trusted
            directory = root / key.env / key.human / key.planner / f"trial_{key.trial:02d}"
            check = records.TrialCheck("invalid", reason=str(refused))
        directories.add(directory)
        if check.state in ("ok", "failed") and check.record is not None:
            found.append(check.record)
        state, error = _state(check, finished)
        states.append(TrialState(key.env, key.human, key.planner, key.trial, state, error))
    return SweepStatus(
        results_dir=root,
        experiment=manifest.experiment,
        created_at=created_at,
        finished=finished,
        trials=tuple(states),
        n_unexpected=_count_unexpected(root, directories),
        planners=tuple(planners),
        unpaired=tuple(p.message for p in records.pairing_problems(found)),
        leftovers=tuple(records.leftover_files(root)),
    )


def format_status(status: SweepStatus) -> str:
    """Human-readable table of a :class:`SweepStatus`, failures listed by key."""
    if status.compact:
        phase = "finished, kept as compact records (docs/records.md)"
    elif status.finished:
        phase = "finished"
    else:
        phase = "running or interrupted (pending = running or not started)"
    lines = [
        f"{status.experiment}: {len(status.trials)} trials in {status.results_dir} "
        f"(manifest {status.created_at}); sweep {phase}",
        "",
    ]
    header = ["planner", *STATES, "total"]
    rows = []
    for name, counts in [
        *((p, status.counts(p)) for p in status.planners),
        ("all", status.counts()),
    ]:
        rows.append([name, *(str(counts[s]) for s in STATES), str(sum(counts.values()))])
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        cells = [
            c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ]
        lines.append("  ".join(cells))
    if status.n_unexpected:
        lines += ["", f"{status.n_unexpected} record(s) under the folder are not in the manifest"]
    if status.unpaired:
        lines += ["", f"{len(status.unpaired)} trial(s) whose planners are not paired (S1.5):"]
        lines += [f"  {line}" for line in status.unpaired[:20]]
    if status.leftovers:
        lines += [
            "",
            f"{len(status.leftovers)} temporary file(s) or running marker(s): writes in progress,"
            " or left by a killed run (the next sweep removes them):",
        ]
        lines += [f"  {p}" for p in status.leftovers[:20]]
    bad = [t for t in status.trials if t.state in ("failed", "unreadable")]
    if bad:
        lines += ["", f"{len(bad)} failed or unreadable:"]
        lines += [f"  {t.label}: {t.error}" for t in bad]
        lines += ["rerun the sweep's command to retry only these (done trials are skipped)"]
    missing = [t for t in status.trials if t.state == "missing"]
    if missing:
        lines += ["", f"{len(missing)} missing (no record although the sweep finished):"]
        lines += [f"  {t.label}" for t in missing[:20]]
        if len(missing) > 20:
            lines.append(f"  ... and {len(missing) - 20} more")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: print the status of a sweep; exit 2 without a manifest."""
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.campaign.status", description=__doc__.split("\n")[0]
    )
    parser.add_argument("results_dir", type=Path, help="the sweep's results folder")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)
    try:
        status = sweep_status(args.results_dir)
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(status.to_dict(), indent=1))
    else:
        print(format_status(status))
    return 0


if __name__ == "__main__":
    sys.exit(main())
