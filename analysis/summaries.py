"""Per-trial and per-collision summaries of a run whose records are not committed (docs/records.md).

A run beyond the paper whose question is answered by per-trial numbers (a pairing with the
standard planners, the impacts' table) need not commit its compact records: under a contact-
heavy behaviour they weigh 80 kB a trial (``results/stress_pn`` 37 MB), its summaries 3 kB.
``python -m analysis.summaries RECORDS OUT`` writes, from a run's records (raw or compact):

* ``OUT/trials.csv``: one row per trial, the columns of a report's ``trials.csv``, written
  exactly (every float's shortest repr), as ``analysis.ablation summarise`` writes its summaries;
* ``OUT/planners.csv`` and ``OUT/behaviours.csv``: each planner's ``safety``, ``Omega_max`` and
  label, and each behaviour's label, from the records' configs (a trials table has no labels;
  :func:`analysis.compare.load_run` learns them from these files beside a ``trials.csv``);
* ``OUT/provenance.csv``: each trial's git commit, dirty flag, config hash and host (as a
  report's ``provenance.csv``);
* ``OUT/impacts.csv``: one row per collision at its worst sub-step, as the audit recomputes it
  from the sub-steps (``python -m analysis.impacts``), when the run has a collision.

Everything committed beside them (a pairing, ``IMPACTS.md``) is rebuilt from these files alone.
Exit status 0; 2 on unusable input.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

import pandas as pd

from analysis.collect import Collection, InputError, gather, trials_frame, write_csv
from analysis.impacts import impact_rows
from analysis.labels import BEHAVIOURS_FILE, PLANNERS_FILE
from analysis.report import provenance_frame

#: The per-trial table, the per-collision table and the trials' provenance.
TRIALS_FILE, IMPACTS_FILE, PROVENANCE_FILE = "trials.csv", "impacts.csv", "provenance.csv"

__all__ = [
    "BEHAVIOURS_FILE",
    "IMPACTS_FILE",
    "PLANNERS_FILE",
    "PROVENANCE_FILE",
    "TRIALS_FILE",
    "behaviour_rows",
    "main",
    "planner_rows",
    "write_summaries",
]


def planner_rows(collection: Collection, source: str, keep: Sequence[str] | None) -> list[dict]:
    """One row per planner of ``collection`` (those in ``keep``, if given), first record's config.

    Columns: ``planner, label, safety, omega_max, omega_max_judged, source``.
    """
    rows: dict[str, dict] = {}
    for record in collection.ok_records:
        block = record.config.get("planner", {})
        name = record.key.planner
        if (keep is not None and name not in keep) or name in rows:
            continue
        rows[name] = {
            "planner": name,
            "label": block.get("label") or name,
            "safety": block.get("safety"),
            "omega_max": block.get("omega_max"),
            "omega_max_judged": block.get("omega_max_judged"),
            "source": source,
        }
    return list(rows.values())


def behaviour_rows(collections: Iterable[Collection]) -> pd.DataFrame:
    """One row per behaviour (``human, label``), the first record's label of each name."""
    humans: dict[str, str] = {}
    for collection in collections:
        for record in collection.ok_records:
            block = record.config.get("human", {})
            humans.setdefault(record.key.human, block.get("label") or record.key.human)
    return pd.DataFrame({"human": list(humans), "label": list(humans.values())})


def write_summaries(records: Path, out: Path) -> list[Path]:
    """Write the summaries of the module docstring (I/O). Returns the files written.

    Everything is read before the first file is written, so unusable records leave ``out``
    as it was.

    Raises
    ------
    InputError
        If ``records`` holds no ok trial.
    """
    collection = gather(records, exclude=[records / "report"])
    trials = trials_frame(collection)
    if trials.empty or not (trials["status"] == "ok").any():
        raise InputError(f"{records}: no ok trial")
    tables = {
        TRIALS_FILE: trials,
        PLANNERS_FILE: pd.DataFrame(planner_rows(collection, str(records), None)),
        BEHAVIOURS_FILE: behaviour_rows([collection]),
        PROVENANCE_FILE: provenance_frame(collection),
    }
    impacts = impact_rows(records, collection)
    out.mkdir(parents=True, exist_ok=True)
    # Exact: the summaries are what the committed tables are rebuilt from.
    written = [write_csv(t, out / name, exact=True) for name, t in tables.items()]
    if impacts.empty:
        (out / IMPACTS_FILE).unlink(missing_ok=True)
    else:  # as analysis.impacts writes it, so that IMPACTS.md rebuilds from it unchanged
        written.append(write_csv(impacts, out / IMPACTS_FILE))
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.summaries RECORDS OUT``."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.summaries", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("records", type=Path, help="the run's records (raw or compact)")
    parser.add_argument("out", type=Path, help="the summaries folder")
    args = parser.parse_args(argv)
    try:
        written = write_summaries(args.records, args.out)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
