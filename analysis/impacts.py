"""What the human did at each unsafe impact (docs/extensions.md, docs/method.md S13.3).

The SI constraint of S5 bounds the impact with every human velocity in ``E_v^1``, the ellipsoid of
the human's *average* velocity over the coming 1-s step (S4). An impact happens at an instant.
For every collision of a sweep this module takes its worst colliding sub-step (the largest
impact potential, as the audit recomputes it, S8) and reports the human's and the robot's speed
there, the human's average speed over that step, and whether the human's velocity at that
instant, and its average velocity, lay in ``E_v^1``. ``E_v^1`` is recomputed from the recorded
``E_p^1`` (``E_v^1 = (E_p^1 - pH) / dt``, S4 step 1), so compact records (which keep only the
position ellipsoids, docs/records.md) give the same numbers as raw ones.

Usage::

    python -m analysis.impacts DIR [--out OUT]
    python -m analysis.impacts impacts.csv [--out OUT]

Prints a Markdown table per planner and verdict (safe / unsafe at the planner's judged
``Omega_max``); with ``--out``, writes it to ``OUT/IMPACTS.md`` and, from records, one row per
collision to ``OUT/impacts.csv``. Given an ``impacts.csv`` (the per-collision summary a run whose
records are not committed keeps, docs/extensions.md), it rebuilds the table from those rows and
writes only ``OUT/IMPACTS.md``. Exit status 0; 2 on unusable input.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.audit import CollisionEvent, audit_records
from analysis.collect import Collection, InputError, gather, read_csv, write_csv
from analysis.records import LoadedRecord, NearContacts, load_contacts
from analysis.tables import order_planners, planner_label

#: Numerical tolerance on the ellipsoid's quadratic form (as
#: :func:`pipeline.method.ellipsoids.contains`).
TOLERANCE = 1e-9


def inside(centre: np.ndarray, shape: np.ndarray, point: np.ndarray) -> bool:
    """``(x - c)^T Q^-1 (x - c) <= 1`` for a positive-definite 2x2 ``Q`` (S4)."""
    offset = np.asarray(point, dtype=float) - np.asarray(centre, dtype=float)
    return bool(offset @ np.linalg.solve(np.asarray(shape, dtype=float), offset) <= 1 + TOLERANCE)


def impact_rows(root: Path, collection: Collection | None = None) -> pd.DataFrame:
    """One row per collision of the sweep at ``root`` (see the module docstring).

    ``collection``: the sweep's records, if the caller has gathered them already.
    """
    if collection is None:
        collection = gather(root, exclude=[root / "report"])
    audit = audit_records(collection.ok_records, None, root)
    rows = []
    for record_audit in audit.audits:
        if not record_audit.events:
            continue
        record = record_audit.record
        near = load_contacts(record)
        for event in record_audit.events:
            rows.append(_impact_row(record, near, event, record_audit.params.collision_distance))
    return pd.DataFrame(rows)


def _impact_row(
    record: LoadedRecord, near: NearContacts, event: CollisionEvent, collision_distance: float
) -> dict[str, object]:
    """The row of one collision: its worst colliding sub-step and the step's ``E_v^1``."""
    step = record.steps[event.step]
    mine = np.flatnonzero(near.step == event.step)
    distance = np.linalg.norm(near.robot_position[mine] - near.human_position[mine], axis=1)
    relative = np.linalg.norm(near.robot_velocity[mine] - near.human_velocity[mine], axis=1)
    hits = distance < collision_distance
    worst = mine[hits][np.argmax(relative[hits])]  # the largest impact potential (S5)
    dt = float(record.config["robot"]["dt"])
    e_p = step.ellipsoids.position[0]
    centre_v = (np.asarray(e_p.centre) - np.asarray(step.human_position)) / dt
    shape_v = np.asarray(e_p.shape) / dt**2
    following = record.steps[event.step + 1] if event.step + 1 < len(record.steps) else None
    average = (
        (np.asarray(following.human_position) - np.asarray(step.human_position)) / dt
        if following is not None
        else None
    )
    return {
        "env": event.key.env,
        "human": event.key.human,
        "planner": event.key.planner,
        "trial": event.key.trial,
        "step": event.step,
        "substep": int(near.substep[worst]),
        "omega": event.max_impact_potential,
        "unsafe": not event.safe_judged,
        "human_speed": float(np.linalg.norm(near.human_velocity[worst])),
        "robot_speed": float(np.linalg.norm(near.robot_velocity[worst])),
        "human_average_speed": np.nan if average is None else float(np.linalg.norm(average)),
        "instant_in_Ev1": inside(centre_v, shape_v, near.human_velocity[worst]),
        "average_in_Ev1": bool(step.contained_velocity),
        "plan_status": step.plan_status,
    }


#: The columns of ``impacts.csv``, in the order :func:`impact_rows` writes them.
COLUMNS = (
    "env",
    "human",
    "planner",
    "trial",
    "step",
    "substep",
    "omega",
    "unsafe",
    "human_speed",
    "robot_speed",
    "human_average_speed",
    "instant_in_Ev1",
    "average_in_Ev1",
    "plan_status",
)
#: The columns that must hold True or False.
BOOLEAN_COLUMNS = ("unsafe", "instant_in_Ev1", "average_in_Ev1")


def read_impact_rows(path: Path) -> pd.DataFrame:
    """The rows of an ``impacts.csv`` written by :func:`main` (``--out``).

    Raises
    ------
    InputError
        If a column is missing or a verdict column holds anything but True/False.
    """
    try:
        rows = read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: not a readable impacts.csv ({exc})") from exc
    missing = [c for c in COLUMNS if c not in rows.columns]
    if missing:
        raise InputError(f"{path}: not an impacts table (no column {', '.join(missing)})")
    for column in BOOLEAN_COLUMNS:
        if rows[column].dtype != bool:
            bad = rows.loc[~rows[column].isin([True, False]), column].iloc[0]
            raise InputError(f"{path}: column {column!r} holds {bad!r}, not True/False")
    return rows


def impacts_markdown(rows: pd.DataFrame) -> str:
    """Per planner and verdict: counts, median speeds, shares inside ``E_v^1``."""
    lines = [
        "| planner | collisions | Omega (median) | human speed at impact (median, m/s) | "
        "its average speed over the step | robot speed at impact | instant velocity in E_v^1 | "
        "average velocity in E_v^1 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for planner in order_planners(rows["planner"].unique()):
        for unsafe in (False, True):
            group = rows.loc[(rows["planner"] == planner) & (rows["unsafe"] == unsafe)]
            if group.empty:
                continue
            lines.append(
                f"| {planner_label(planner)} | {len(group)} {'unsafe' if unsafe else 'safe'} | "
                f"{group['omega'].median():.3f} | {group['human_speed'].median():.3f} | "
                f"{group['human_average_speed'].median():.3f} | "
                f"{group['robot_speed'].median():.3f} | {group['instant_in_Ev1'].mean():.3f} | "
                f"{group['average_in_Ev1'].mean():.3f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.impacts DIR [--out CSV]``."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.impacts", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "directory", type=Path, help="sweep directory (raw or compact), or an impacts.csv"
    )
    parser.add_argument("--out", type=Path, default=None, help="writes IMPACTS.md, impacts.csv")
    args = parser.parse_args(argv)
    from_rows = args.directory.is_file()
    try:
        if from_rows and args.directory.suffix != ".csv":
            raise InputError(f"{args.directory}: expected a records directory or an impacts.csv")
        rows = read_impact_rows(args.directory) if from_rows else impact_rows(args.directory)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if rows.empty:
        print("no collision in these records")
        return 0
    text = (
        f"# The collisions of `{args.directory}` at their worst instant\n\n"
        "Per planner and verdict (at the planner's judged Omega_max, S8): medians over the "
        "collisions, and the shares whose human velocity at that instant, and whose average "
        "velocity over the step, lay in `E_v^1` (`python -m analysis.impacts`).\n\n"
        + impacts_markdown(rows)
    )
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "IMPACTS.md").write_text(text)
        if not from_rows:
            write_csv(rows, args.out / "impacts.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
