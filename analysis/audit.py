"""Safety audit: recompute each collision from ``trajectory.npz``, check the trial's counts (S8).

The sub-steps come from each trial's ``trajectory.npz``, or, for a compact directory
(docs/records.md), from the sub-steps it kept within :data:`analysis.records.CONTACT_MARGIN`;
both give the same events with the same numbers.

A collision is a sub-step (indices 1..S of a step) with ``||pR - pH|| < d_coll``; a 1-s step with
at least one is one collision transition. Its impact potential is
``Omega = (e + 1) ||vR - vH|| / (1/mR + 1/mH)`` (S5) at each colliding sub-step; the collision is
unsafe if ``Omega > Omega_max`` at any of them (S8, S11.6). ``d_coll``, ``e``, ``mR``, ``mH`` come
from the record's config if present (:data:`CONFIG_PATHS`), else the S5/S8 values.

The comparison with what the trial wrote always uses the record's own ``omega_max_judged``; the
``--omega-max`` option only changes the threshold of the listing (and of ``--fail-on-unsafe``).

Usage::

    python -m analysis.audit DIR [--out REPORT_DIR] [--omega-max X] [--fail-on-unsafe]
                                 [--skip-unreadable]

Without ``--out`` it only prints (totals per planner and the collisions above the listing
threshold) and writes no file, so it can be pointed at committed records without touching the
working tree; with ``--out`` it also writes audit_collisions.csv, audit_summary.csv and
audit_disagreements.csv there.

Exit status: 0 all consistent; 1 a disagreement with the trials' counts (or, with
``--fail-on-unsafe``, an unsafe collision); 2 unusable input (no records, unreadable records).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.collect import InputError, gather, write_csv
from analysis.records import (
    LoadedRecord,
    NearContacts,
    RecordError,
    TrialKey,
    judged_as_original,
    load_contacts,
    relative_path,
)
from analysis.safety import (
    COLLISION_DISTANCE,
    CONFIG_PATHS,
    DEFAULTS,
    HUMAN_MASS,
    REFERENCE_THRESHOLDS,
    RESTITUTION,
    ROBOT_MASS,
    SafetyParameters,
    positive_number,
    safety_parameters,
)
from analysis.tables import order_envs, order_humans, order_planners

__all__ = [
    "COLLISION_DISTANCE",
    "CONFIG_PATHS",
    "DEFAULTS",
    "HUMAN_MASS",
    "REFERENCE_THRESHOLDS",
    "RESTITUTION",
    "ROBOT_MASS",
    "SafetyParameters",
    "safety_parameters",
]

IMPACT_RTOL = 1e-6
"""Relative tolerance when comparing a recomputed float with the recorded one."""
IMPACT_ATOL = 1e-9
TIME_ATOL = 1e-9

EXIT_OK = 0
EXIT_DISAGREEMENT = 1
EXIT_INPUT = 2


class ContactMarginError(ValueError):
    """The stored sub-steps of a compact record cannot show a collision at this distance."""


@dataclass(frozen=True)
class CollisionEvent:
    """One collision transition recomputed from the trajectory."""

    key: TrialKey
    step: int
    n_substeps: int
    first_substep: int
    first_time: float
    min_distance: float
    max_relative_speed: float
    max_impact_potential: float
    threshold: float
    safe: bool
    threshold_judged: float
    safe_judged: bool


@dataclass(frozen=True)
class Disagreement:
    """A difference between the recomputation and what the trial wrote (an audit error)."""

    key: TrialKey
    path: Path
    step: int | None
    field: str
    recorded: str
    recomputed: str


def recompute_collisions(
    key: TrialKey,
    contacts: NearContacts,
    params: SafetyParameters,
    threshold: float,
    threshold_judged: float,
) -> list[CollisionEvent]:
    """All collision transitions of a trial (S8).

    Parameters
    ----------
    key
        The trial key (carried into the events).
    contacts
        The judged sub-steps (1..S) of each step that came closer than ``contacts.margin``;
        ``params.collision_distance`` must be below that margin.
    params
        Collision distance and impact-potential constants.
    threshold
        Omega_max for the ``safe`` flag of the listing.
    threshold_judged
        The record's own Omega_max, for ``safe_judged`` (compared with the trial's counts).

    Returns
    -------
    list of CollisionEvent
        One per step with at least one colliding sub-step, in step order.

    Raises
    ------
    ContactMarginError
        If the collision distance is not below the margin of ``contacts`` (a collision could
        hide among the sub-steps that were not kept).
    """
    if not params.collision_distance < contacts.margin:
        raise ContactMarginError(
            f"collision distance {params.collision_distance:g} m is not below the margin "
            f"{contacts.margin:g} m of the stored sub-steps"
        )
    distance = np.linalg.norm(contacts.robot_position - contacts.human_position, axis=-1)
    relative_speed = np.linalg.norm(contacts.robot_velocity - contacts.human_velocity, axis=-1)
    colliding = distance < params.collision_distance
    events = []
    for step in np.unique(contacts.step[colliding]):
        hits = np.flatnonzero(colliding & (contacts.step == step))  # in sub-step order
        omega = params.impact_potential(relative_speed[hits])
        max_omega = float(np.max(omega))
        first = int(contacts.substep[hits[0]])  # index into the (S + 1) sub-step axis
        events.append(
            CollisionEvent(
                key=key,
                step=int(step),
                n_substeps=int(hits.size),
                first_substep=first,
                first_time=float(contacts.time[first]),
                min_distance=float(np.min(distance[hits])),
                max_relative_speed=float(np.max(relative_speed[hits])),
                max_impact_potential=max_omega,
                threshold=float(threshold),
                safe=bool(max_omega <= threshold),
                threshold_judged=float(threshold_judged),
                safe_judged=bool(max_omega <= threshold_judged),
            )
        )
    return events


#: ORIGINAL 8.1: samples of the interpolated 1-s transition (both ends included).
ORIGINAL_SAMPLES = 101


def _hermite(
    p0: np.ndarray, v0: np.ndarray, p1: np.ndarray, v1: np.ndarray, duration: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of the cubic Hermite spline through two states, sampled."""
    s = np.linspace(0.0, 1.0, ORIGINAL_SAMPLES)[:, None]
    basis = (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2)
    slope = (6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s)
    terms = (p0, v0 * duration, p1, v1 * duration)
    position = sum(b * t for b, t in zip(basis, terms, strict=True))
    velocity = sum(d * t for d, t in zip(slope, terms, strict=True)) / duration
    return np.asarray(position), np.asarray(velocity)


def recompute_collisions_original(
    key: TrialKey,
    record: LoadedRecord,
    contacts: NearContacts,
    params: SafetyParameters,
    threshold: float,
    threshold_judged: float,
) -> list[CollisionEvent]:
    """Collision transitions by the original's rule (ORIGINAL 8.1; docs/fidelity.md).

    Each step's two end states (its start, from the record; its end, the next step's start or,
    for the last step, the kept last sub-step) are joined by a cubic Hermite spline per agent,
    sampled at 101 instants. A collision is a sample closer than the collision distance; the
    transition is unsafe if the impact potential exceeds the threshold at any sample of the
    second. Written here independently of the trial's own code.

    Raises
    ------
    ContactMarginError
        If a step's end state was not kept (a compact form made without ``step_ends``).
    """
    duration = float(contacts.time[-1] - contacts.time[0])
    last = contacts.time.shape[0] - 1
    ends = {
        int(k): i
        for i, (k, j) in enumerate(zip(contacts.step, contacts.substep, strict=True))
        if j == last
    }
    events = []
    steps = record.steps
    for index, step in enumerate(steps):
        start = [step.human_position, step.human_velocity, step.robot_position, step.robot_velocity]
        if index + 1 < len(steps):
            following = steps[index + 1]
            end = [
                following.human_position,
                following.human_velocity,
                following.robot_position,
                following.robot_velocity,
            ]
        elif index in ends:
            i = ends[index]
            end = [
                contacts.human_position[i],
                contacts.human_velocity[i],
                contacts.robot_position[i],
                contacts.robot_velocity[i],
            ]
        else:
            raise ContactMarginError(
                f"step {index}: its end state was not kept; the original's rule cannot be "
                "recomputed (compact the records again)"
            )
        p_h, v_h = _hermite(start[0], start[1], end[0], end[1], duration)
        p_r, v_r = _hermite(start[2], start[3], end[2], end[3], duration)
        distance = np.linalg.norm(p_r - p_h, axis=1)
        speed = np.linalg.norm(v_r - v_h, axis=1)
        hits = np.flatnonzero(distance < params.collision_distance)
        if hits.size == 0:
            continue
        window = float(np.max(params.impact_potential(speed)))
        events.append(
            CollisionEvent(
                key=key,
                step=index,
                n_substeps=int(hits.size),
                first_substep=int(hits[0]),
                first_time=float(hits[0] * duration / (ORIGINAL_SAMPLES - 1)),
                min_distance=float(np.min(distance[hits])),
                max_relative_speed=float(np.max(speed[hits])),
                max_impact_potential=float(np.max(params.impact_potential(speed[hits]))),
                threshold=float(threshold),
                safe=bool(window <= threshold),
                threshold_judged=float(threshold_judged),
                safe_judged=bool(window <= threshold_judged),
            )
        )
    return events


def _close(a: float, b: float, atol: float = IMPACT_ATOL) -> bool:
    return bool(np.isclose(a, b, rtol=IMPACT_RTOL, atol=atol, equal_nan=True))


def compare_with_record(
    record: LoadedRecord, events: Sequence[CollisionEvent], contacts: NearContacts
) -> list[Disagreement]:
    """Compare recomputed collisions with the record's per-step fields and summary.

    Parameters
    ----------
    record
        An ok record.
    events
        Output of :func:`recompute_collisions` for its trajectory.
    contacts
        The trajectory's near contacts (number of steps and per-step minimum distance).

    Returns
    -------
    list of Disagreement
        Empty if the record agrees with the recomputation.
    """
    out: list[Disagreement] = []

    def add(step: int | None, name: str, recorded: object, recomputed: object) -> None:
        out.append(
            Disagreement(record.key, record.path, step, name, str(recorded), str(recomputed))
        )

    n_steps = contacts.n_steps
    if n_steps != len(record.steps):
        add(None, "number of steps (trajectory.npz vs record steps)", len(record.steps), n_steps)
    by_step = {e.step: e for e in events}
    for index, step in enumerate(record.steps):
        event = by_step.get(index)
        recorded = step.collision
        if recorded is None and event is None:
            continue
        if recorded is None or event is None:
            add(index, "collision", recorded is not None, event is not None)
            continue
        if recorded.safe != event.safe_judged:
            add(index, "collision.safe", recorded.safe, event.safe_judged)
        if recorded.n_substeps != event.n_substeps:
            add(index, "collision.n_substeps", recorded.n_substeps, event.n_substeps)
        for name, got, want, atol in (
            (
                "max_impact_potential",
                recorded.max_impact_potential,
                event.max_impact_potential,
                IMPACT_ATOL,
            ),
            ("min_distance", recorded.min_distance, event.min_distance, IMPACT_ATOL),
            ("first_time", recorded.first_time, event.first_time, TIME_ATOL),
        ):
            if not _close(got, want, atol):
                add(index, f"collision.{name}", f"{got:.9g}", f"{want:.9g}")
    summary = record.summary
    if summary is not None:
        n_unsafe = sum(1 for e in events if not e.safe_judged)
        for name, got, want in (
            ("summary.n_collisions", summary.n_collisions, len(events)),
            ("summary.n_safe_collisions", summary.n_safe_collisions, len(events) - n_unsafe),
            ("summary.n_unsafe_collisions", summary.n_unsafe_collisions, n_unsafe),
        ):
            if got != want:
                add(None, name, got, want)
        distances = contacts.step_min_distance
        min_distance = float(np.min(distances)) if distances.size else float("nan")
        if not _close(summary.min_distance, min_distance):
            add(None, "summary.min_distance", f"{summary.min_distance:.9g}", f"{min_distance:.9g}")
        steps_with = [s for s in record.steps if s.collision is not None]
        steps_unsafe = sum(
            1 for s in steps_with if s.collision is not None and not s.collision.safe
        )
        for name, got, want in (
            ("summary.n_collisions vs steps[].collision", summary.n_collisions, len(steps_with)),
            (
                "summary.n_unsafe_collisions vs steps[].collision.safe",
                summary.n_unsafe_collisions,
                steps_unsafe,
            ),
        ):
            if got != want:
                add(None, name, got, want)
    return out


@dataclass(frozen=True)
class RecordAudit:
    """Audit of one record."""

    record: LoadedRecord
    params: SafetyParameters
    events: tuple[CollisionEvent, ...]
    disagreements: tuple[Disagreement, ...]
    n_steps: int


def audit_record(
    record: LoadedRecord, contacts: NearContacts, omega_max: float | None = None
) -> RecordAudit:
    """Recompute and check the collisions of one ok record.

    Parameters
    ----------
    record
        An ok record.
    contacts
        Its near contacts (:func:`analysis.records.load_contacts`).
    omega_max
        Threshold of the listing; None for the record's ``omega_max_judged``.

    Returns
    -------
    RecordAudit
        Events and disagreements. A record without a usable ``omega_max_judged`` gets a
        disagreement on that field.
    """
    params = safety_parameters(record.config)
    judged = record.omega_max_judged if record.omega_max_judged is not None else float("nan")
    threshold = judged if omega_max is None else omega_max
    if judged_as_original(record.config):
        events = recompute_collisions_original(
            record.key, record, contacts, params, threshold, judged
        )
    else:
        events = recompute_collisions(record.key, contacts, params, threshold, judged)
    disagreements = compare_with_record(record, events, contacts)
    if not np.isfinite(judged):
        disagreements.insert(
            0, Disagreement(record.key, record.path, None, "omega_max_judged", "null", "a number")
        )
    return RecordAudit(record, params, tuple(events), tuple(disagreements), contacts.n_steps)


@dataclass(frozen=True)
class AuditResult:
    """Audit of a set of records."""

    audits: tuple[RecordAudit, ...]
    unreadable: tuple[Disagreement, ...]
    omega_max: float | None
    root: Path | None = None
    """The sweep directory; outputs name files relative to it."""

    @property
    def events(self) -> list[CollisionEvent]:
        """All recomputed collision events."""
        return [e for a in self.audits for e in a.events]

    @property
    def disagreements(self) -> list[Disagreement]:
        """All disagreements, unreadable trajectories included."""
        return [*self.unreadable, *(d for a in self.audits for d in a.disagreements)]

    @property
    def n_unsafe(self) -> int:
        """Unsafe collisions at the listing threshold."""
        return sum(1 for e in self.events if not e.safe)


def audit_records(
    records: Sequence[LoadedRecord], omega_max: float | None = None, root: Path | None = None
) -> AuditResult:
    """Audit every ok record (I/O: reads each ``trajectory.npz`` of a raw directory).

    Parameters
    ----------
    records
        Records (failed ones are skipped: they have no trajectory to judge).
    omega_max
        Listing threshold; None for each record's own.
    root
        The sweep directory, to name files relative to it in the outputs.

    Returns
    -------
    AuditResult
        Per-record audits; a missing or malformed trajectory, or a compact record whose stored
        sub-steps cannot show a collision at its collision distance, is a disagreement.
    """
    audits = []
    unreadable = []
    for record in records:
        if not record.ok:
            continue
        try:
            contacts = load_contacts(record)
            audits.append(audit_record(record, contacts, omega_max))
        except RecordError as exc:
            unreadable.append(
                Disagreement(record.key, exc.path, None, "trajectory.npz", exc.detail, "")
            )
        except ContactMarginError as exc:
            unreadable.append(
                Disagreement(record.key, record.path, None, "stored sub-steps", str(exc), "")
            )
    return AuditResult(tuple(audits), tuple(unreadable), omega_max, root)


EVENT_COLUMNS = (
    "env",
    "human",
    "planner",
    "trial",
    "step",
    "n_substeps",
    "first_substep",
    "first_time",
    "min_distance",
    "max_relative_speed",
    "max_impact_potential",
    "threshold",
    "verdict",
    "threshold_judged",
    "verdict_judged",
)


def events_frame(result: AuditResult) -> pd.DataFrame:
    """Every collision event, one row each (``audit_collisions.csv``).

    Parameters
    ----------
    result
        The audit.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`EVENT_COLUMNS`; ``verdict`` is "safe" / "unsafe" at ``threshold``.
    """
    rows = []
    for event in result.events:
        row = asdict(event)
        key = row.pop("key")
        row.update(env=key["env"], human=key["human"], planner=key["planner"], trial=key["trial"])
        row["verdict"] = "safe" if event.safe else "unsafe"
        row["verdict_judged"] = "safe" if event.safe_judged else "unsafe"
        rows.append(row)
    return pd.DataFrame(rows, columns=list(EVENT_COLUMNS))


def disagreements_frame(result: AuditResult) -> pd.DataFrame:
    """Every disagreement, one row each.

    Parameters
    ----------
    result
        The audit.

    Returns
    -------
    pandas.DataFrame
        Columns env, human, planner, trial, step, field, recorded, recomputed, path.
    """
    rows = [
        {
            "env": d.key.env,
            "human": d.key.human,
            "planner": d.key.planner,
            "trial": d.key.trial,
            "step": d.step,
            "field": d.field,
            "recorded": d.recorded,
            "recomputed": d.recomputed,
            "path": _name(d.path, result.root),
        }
        for d in result.disagreements
    ]
    columns = [
        "env",
        "human",
        "planner",
        "trial",
        "step",
        "field",
        "recorded",
        "recomputed",
        "path",
    ]
    return pd.DataFrame(rows, columns=columns)


def _stats_row(audits: Sequence[RecordAudit]) -> dict[str, Any]:
    events = [e for a in audits for e in a.events]
    flags_p = [s.contained_position for a in audits for s in a.record.steps]
    flags_v = [s.contained_velocity for a in audits for s in a.record.steps]
    row: dict[str, Any] = {
        "n_trials": len(audits),
        "n_steps": len(flags_p),
        "n_collisions": len(events),
        "n_safe": sum(1 for e in events if e.safe),
        "n_unsafe": sum(1 for e in events if not e.safe),
        "n_unsafe_judged": sum(1 for e in events if not e.safe_judged),
        "n_recorded_collisions": sum(
            a.record.summary.n_collisions for a in audits if a.record.summary is not None
        ),
        "n_recorded_unsafe": sum(
            a.record.summary.n_unsafe_collisions for a in audits if a.record.summary is not None
        ),
        "n_disagreements": sum(len(a.disagreements) for a in audits),
        "containment_position_rate": float(np.mean(flags_p)) if flags_p else float("nan"),
        "containment_velocity_rate": float(np.mean(flags_v)) if flags_v else float("nan"),
    }
    for threshold in REFERENCE_THRESHOLDS:
        label = f"{threshold:g}".replace(".", "")
        row[f"n_unsafe_at_{label}"] = sum(1 for e in events if e.max_impact_potential > threshold)
    return row


def summary_frame(result: AuditResult) -> pd.DataFrame:
    """Totals per condition, per planner and overall (``audit_summary.csv``).

    Parameters
    ----------
    result
        The audit.

    Returns
    -------
    pandas.DataFrame
        One row per level: ``level`` is "condition" (env, human, planner), "planner" (pooled
        over conditions) or "total". Counts at the listing threshold, at the judged threshold,
        at each of :data:`REFERENCE_THRESHOLDS`, the trial-written counts, and the empirical
        containment rates (share of steps whose true next position / average velocity lay in
        the first predicted ellipsoid, S7 d).
    """
    audits = list(result.audits)
    rows = []
    envs = order_envs({a.record.key.env for a in audits})
    humans = order_humans({a.record.key.human for a in audits})
    planners = order_planners({a.record.key.planner for a in audits})
    for env in envs:
        for human in humans:
            for planner in planners:
                group = [
                    a
                    for a in audits
                    if (a.record.key.env, a.record.key.human, a.record.key.planner)
                    == (env, human, planner)
                ]
                if group:
                    rows.append(
                        {
                            "level": "condition",
                            "env": env,
                            "human": human,
                            "planner": planner,
                            **_stats_row(group),
                        }
                    )
    for planner in planners:
        group = [a for a in audits if a.record.key.planner == planner]
        rows.append(
            {
                "level": "planner",
                "env": "all",
                "human": "all",
                "planner": planner,
                **_stats_row(group),
            }
        )
    rows.append(
        {"level": "total", "env": "all", "human": "all", "planner": "all", **_stats_row(audits)}
    )
    return pd.DataFrame(rows)


def write_audit(result: AuditResult, out_dir: Path) -> dict[str, Path]:
    """Write audit_collisions.csv, audit_summary.csv and audit_disagreements.csv.

    Parameters
    ----------
    result
        The audit.
    out_dir
        Report directory.

    Returns
    -------
    dict
        Name -> path.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "collisions": out_dir / "audit_collisions.csv",
        "summary": out_dir / "audit_summary.csv",
        "disagreements": out_dir / "audit_disagreements.csv",
    }
    write_csv(events_frame(result), paths["collisions"])
    write_csv(summary_frame(result), paths["summary"])
    write_csv(disagreements_frame(result), paths["disagreements"])
    return paths


def _name(path: Path, root: Path | None) -> str:
    return path.as_posix() if root is None else relative_path(path, root)


def format_disagreement(d: Disagreement, root: Path | None = None) -> str:
    """One line naming the file (relative to ``root`` if given), the step and the field."""
    where = "" if d.step is None else f" step {d.step}"
    return (
        f"{_name(d.path, root)}:{where} {d.field}: recorded {d.recorded}, recomputed {d.recomputed}"
    )


MAX_PRINTED = 20
"""Unsafe collisions listed one by one on the console (the CSV has all)."""


def format_audit(result: AuditResult, omega_max: float | None, root: Path | None = None) -> str:
    """The console summary: totals, a line per planner, the collisions above the threshold.

    Parameters
    ----------
    result
        The audit.
    omega_max
        The listing threshold, or None for each record's own ``omega_max_judged``.
    root
        Directory the record paths are named relative to.

    Returns
    -------
    str
        Lines of text.
    """
    summary = summary_frame(result)
    total = summary.iloc[-1]
    threshold = "each record's omega_max_judged" if omega_max is None else f"{omega_max:g}"
    largest = max((e.max_impact_potential for e in result.events), default=float("nan"))
    lines = [
        f"audited {int(total['n_trials'])} trials: {int(total['n_collisions'])} collisions, "
        f"{int(total['n_unsafe'])} unsafe at {threshold}; largest impact potential "
        f"{largest:.3g}; {len(result.disagreements)} disagreement(s) with the trials' counts"
    ]
    for r in summary.loc[summary["level"] == "planner"].itertuples():
        lines.append(
            f"  {r.planner}: {r.n_trials} trials, {r.n_collisions} collisions, "
            f"{r.n_unsafe} unsafe at {threshold}"
        )
    unsafe = [e for e in result.events if not e.safe]
    for e in unsafe[:MAX_PRINTED]:
        lines.append(
            f"  unsafe: {e.key} step {e.step}: Omega {e.max_impact_potential:.4g} > "
            f"{e.threshold:g}, closest {e.min_distance:.3g} m"
        )
    if len(unsafe) > MAX_PRINTED:
        lines.append(f"  ... and {len(unsafe) - MAX_PRINTED} more (--out DIR writes them all)")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.audit DIR [options]`` (module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.audit", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("directory", type=Path, help="sweep directory (holds manifest.json)")
    parser.add_argument(
        "--out", type=Path, default=None, help="write the audit CSVs here (default: print only)"
    )
    parser.add_argument(
        "--omega-max",
        type=positive_number,
        default=None,
        help="listing threshold, a number > 0 (default: each record's omega_max_judged)",
    )
    parser.add_argument(
        "--fail-on-unsafe", action="store_true", help="exit 1 on any unsafe collision"
    )
    parser.add_argument(
        "--skip-unreadable", action="store_true", help="report unreadable records and go on"
    )
    args = parser.parse_args(argv)
    exclude = [args.out] if args.out is not None else []
    try:
        collection = gather(args.directory, exclude=exclude, allow_unreadable=args.skip_unreadable)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    result = audit_records(collection.ok_records, args.omega_max, collection.root)
    print(format_audit(result, args.omega_max, collection.root))
    if args.out is not None:
        paths = write_audit(result, args.out)
        print(f"wrote {paths['collisions']}, {paths['summary']}, {paths['disagreements']}")
    for problem in collection.problems:
        print(f"warning: unreadable record {problem.path}: {problem.message}", file=sys.stderr)
    disagreements = result.disagreements
    for d in disagreements:
        print(f"error: audit disagreement: {format_disagreement(d)}", file=sys.stderr)
    if disagreements:
        print(
            f"error: {len(disagreements)} disagreement(s) between recomputation and records",
            file=sys.stderr,
        )
        return EXIT_DISAGREEMENT
    if args.fail_on_unsafe and result.n_unsafe:
        print(f"error: {result.n_unsafe} unsafe collision(s) (--fail-on-unsafe)", file=sys.stderr)
        return EXIT_DISAGREEMENT
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
