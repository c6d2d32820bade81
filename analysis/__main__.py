"""Analyse a sweep: ``python -m analysis DIR [--out DIR/report] [options]`` (S10).

Reads every ``record.json`` under DIR (or, if DIR is a compact copy made by
``python -m analysis.compact``, its compact records: docs/records.md), checks them against
``DIR/manifest.json``, and writes into the report directory: trials.csv, table2.{md,tex,csv},
wilcoxon.csv, claims.csv, audit_collisions.csv, audit_summary.csv, audit_disagreements.csv,
human_motion.csv (the human's rebounds and contacts, analysis.human_motion),
provenance.csv, the figures (fig6_itr, fig_itr_distribution, fig4_snapshot; PNG and PDF) and
REPORT.md. All of them are functions of the records alone (files are named relative to DIR), so a
report can be rebuilt and compared (``python -m analysis.check_report``); the provenance of the
analysis run itself (command, time, machine, versions) goes to analysis_run.json.

Exit status:

* 0 - report written, audit consistent;
* 1 - report written, but the safety audit found a disagreement between the recomputed
  collisions and what a trial wrote (REPORT.md says so at the top);
* 2 - unusable input, nothing analysed: DIR missing, empty or foreign (no record), malformed
  manifest, unreadable records (unless ``--skip-unreadable``), or records from more than one git
  commit / experiment, or configs that differ within one (env, behaviour, planner) beyond
  per-trial keys (unless ``--allow-mixed``, which analyses them and puts a warning section in
  REPORT.md), or planners of one (env, behaviour, trial) that differ in seed or initial dataset
  (never paired by the signed-rank tests; no option overrides this).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.audit import (
    EXIT_DISAGREEMENT,
    EXIT_INPUT,
    EXIT_OK,
    AuditResult,
    audit_records,
    write_audit,
)
from analysis.claims import (
    CA,
    CASI_06,
    ROLE_DEFINITIONS,
    evaluate_claims,
    planner_roles,
    unclaimed,
    write_claims,
)
from analysis.collect import (
    Collection,
    InputError,
    gather,
    list_files,
    trials_frame,
    write_csv,
)
from analysis.figures import (
    choose_snapshot,
    fig4_snapshot,
    fig6_itr,
    fig_impact_potential,
    fig_itr_distribution,
    fig_plan_time,
    fig_safe_collisions,
    save_figure,
)
from analysis.human_motion import cell_motions, motion_frame, motion_section
from analysis.records import LoadedRecord, TrialKey
from analysis.report import (
    ReportInputs,
    analysis_run,
    provenance_frame,
    render_report,
    write_analysis_run,
    write_report,
)
from analysis.safety import positive_number
from analysis.stats import (
    SENSITIVITY_ZERO_METHODS,
    ZERO_METHOD,
    SignedRankResult,
    per_condition_tests,
    pooled_tests,
)
from analysis.tables import layout_from, table2_frame, table2_markdown, write_table2


def parse_fig4(text: str) -> tuple[str, str, int, int | None]:
    """Parse ``ENV,HUMAN,TRIAL[,STEP]``.

    Parameters
    ----------
    text
        The option value.

    Returns
    -------
    tuple
        (env, human, trial, step or None).
    """
    parts = text.split(",")
    if len(parts) not in (3, 4):
        raise argparse.ArgumentTypeError("expected ENV,HUMAN,TRIAL[,STEP]")
    try:
        trial = int(parts[2])
        step = int(parts[3]) if len(parts) == 4 else None
    except ValueError:
        raise argparse.ArgumentTypeError("TRIAL and STEP must be integers") from None
    return (parts[0], parts[1], trial, step)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("directory", type=Path, help="sweep directory (holds manifest.json)")
    parser.add_argument(
        "--out", type=Path, default=None, help="report directory (default DIR/report)"
    )
    parser.add_argument(
        "--allow-mixed",
        action="store_true",
        help="analyse records of mixed provenance, with a warning",
    )
    parser.add_argument(
        "--skip-unreadable", action="store_true", help="report unreadable records and go on"
    )
    parser.add_argument(
        "--fig4",
        type=parse_fig4,
        default=None,
        metavar="ENV,HUMAN,TRIAL[,STEP]",
        help="snapshot of Fig. 4",
    )
    parser.add_argument(
        "--fig4-casi",
        default=None,
        help="CASI planner shown in Fig. 4 (default: the one in the role of CASI (0.6), casi_06)",
    )
    parser.add_argument(
        "--fig4-ca",
        default=None,
        help="CA planner shown in Fig. 4 (default: the one in the role of CA, ca)",
    )
    parser.add_argument(
        "--omega-max",
        type=positive_number,
        default=None,
        help="audit listing threshold, a number > 0 (default: each record's)",
    )
    return parser


def option_arguments(args: argparse.Namespace) -> list[str]:
    """The options of a parsed command line, without the directories, as arguments again.

    Parameters
    ----------
    args
        Output of :func:`build_parser` ``.parse_args``.

    Returns
    -------
    list of str
        Arguments that, after ``DIR --out OUT``, rebuild the same report (defaults left out).
    """
    out: list[str] = []
    if args.allow_mixed:
        out.append("--allow-mixed")
    if args.skip_unreadable:
        out.append("--skip-unreadable")
    if args.fig4 is not None:
        out += ["--fig4", ",".join(str(part) for part in args.fig4 if part is not None)]
    if args.fig4_casi is not None:
        out += ["--fig4-casi", args.fig4_casi]
    if args.fig4_ca is not None:
        out += ["--fig4-ca", args.fig4_ca]
    if args.omega_max is not None:
        out += ["--omega-max", repr(args.omega_max)]
    return out


#: Count columns of a test row (:func:`analysis.stats.pooled_tests`).
TEST_COUNTS = ("n_matched", "n_dropped_a", "n_dropped_b")


def tests_frame(
    trials: pd.DataFrame, planners: Sequence[str], conditions: Sequence[tuple[str, str]]
) -> pd.DataFrame:
    """Pooled tests (main and sensitivity) and per-condition tests in one table.

    Parameters
    ----------
    trials
        Trial table.
    planners
        Planners in display order.
    conditions
        Conditions in display order.

    Returns
    -------
    pandas.DataFrame
        Column ``scope`` is "pooled" or "per_condition"; ``env``/``human`` are "all" for pooled.
    """
    frames = [
        pooled_tests(trials, planners, zero_method=z).assign(scope="pooled", env="all", human="all")
        for z in (ZERO_METHOD, *SENSITIVITY_ZERO_METHODS)
    ]
    frames.append(per_condition_tests(trials, planners, conditions).assign(scope="per_condition"))
    first = ["scope", "env", "human", "metric", "planner_a", "planner_b"]
    made = [f for f in frames if not f.empty]
    if not made:  # one planner: no pair to test; the report says so (no_pairs_note)
        columns = [*(f.name for f in dataclasses.fields(SignedRankResult)), *TEST_COUNTS]
        return pd.DataFrame(columns=[*first, *columns])
    frame = pd.concat(made, ignore_index=True)
    return frame[first + [c for c in frame.columns if c not in first]]


def initial_gp_inputs(record: LoadedRecord) -> np.ndarray | None:
    """The human positions ``pH`` (n, 2) of the record's initial dataset; None if not stored."""
    gp = record.gp
    if gp is None or gp.initial_inputs is None:
        return None
    return np.asarray(gp.initial_inputs, dtype=float)[:, :2]


def impact_potentials(audit: AuditResult) -> dict[str, np.ndarray]:
    """Planner -> the largest impact potential of each of its recomputed collisions (S8)."""
    out: dict[str, list[float]] = {}
    for event in audit.events:
        out.setdefault(event.key.planner, []).append(event.max_impact_potential)
    return {planner: np.asarray(values, dtype=float) for planner, values in out.items()}


def planner_definitions(collection: Collection) -> dict[str, tuple[str, float | None]]:
    """Planner -> (``planner.safety``, ``planner.omega_max``) as its ok records were configured.

    A record whose config does not say (``planner.safety`` absent) defines nothing, unless its
    planner bears the name of one of the paper's three, whose definition it then takes.
    """
    out: dict[str, tuple[str, float | None]] = {}
    for record in collection.ok_records:
        name = record.key.planner
        block = record.config.get("planner", {})
        if "safety" not in block:
            if name in ROLE_DEFINITIONS:
                out.setdefault(name, ROLE_DEFINITIONS[name])
            continue
        omega_max = block.get("omega_max")
        out.setdefault(
            name, (str(block["safety"]), None if omega_max is None else float(omega_max))
        )
    return out


def mixed_message(collection: Collection) -> str:
    """Error text naming the files of every mixed-provenance finding."""
    parts = ["records of mixed provenance (pass --allow-mixed to analyse them anyway):"]
    for finding in collection.mixed:
        parts.append(f"- {finding.kind}: {finding.message}")
        parts.append(list_files(list(finding.files)))
    return "\n".join(parts)


def unpaired_message(collection: Collection) -> str:
    """Error text naming every trial whose planners are not paired (S1.5)."""
    parts = [
        f"{len(collection.unpaired)} trial(s) whose planners did not see the same trial (seed "
        "and initial dataset, S1.5); the signed-rank tests pair them, so nothing was analysed:"
    ]
    parts += [f"- {problem.message}" for problem in collection.unpaired]
    return "\n".join(parts)


class _Progress:
    """``analysis: <what> (12 s)`` lines on stdout, time since the start: a report of 1350
    trials takes minutes (``make report`` was silent for 3)."""

    def __init__(self) -> None:
        self.started = time.perf_counter()

    def __call__(self, what: str) -> None:
        elapsed = time.perf_counter() - self.started
        print(f"analysis: {what} ({elapsed:.0f} s)", flush=True)


def run(args: argparse.Namespace, command: str) -> int:
    """Run the whole analysis (I/O) and return the exit status."""
    root: Path = args.directory
    out_dir: Path = args.out if args.out is not None else root / "report"
    progress = _Progress()
    progress(f"reading the records of {root}")
    try:
        collection = gather(root, exclude=[out_dir], allow_unreadable=args.skip_unreadable)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    if collection.mixed and not args.allow_mixed:
        print(f"error: {mixed_message(collection)}", file=sys.stderr)
        return EXIT_INPUT
    if collection.unpaired:
        print(f"error: {unpaired_message(collection)}", file=sys.stderr)
        return EXIT_INPUT
    progress(f"{len(collection.records)} records read; tables and signed-rank tests")
    note = collection.completeness.sentence()
    trials = trials_frame(collection)
    write_csv(trials, out_dir / "trials.csv")
    layout = layout_from(trials)
    table = table2_frame(trials, layout, collection.expected_per_cell())
    write_table2(table, layout, note, out_dir)
    tests = tests_frame(trials, layout.planners, layout.conditions)
    write_csv(tests, out_dir / "wilcoxon.csv")
    progress(f"safety audit of {len(collection.ok_records)} ok trials")
    audit = audit_records(collection.ok_records, args.omega_max, root)
    write_audit(audit, out_dir)
    motions = cell_motions(collection.ok_records)
    motion_frame(motions).to_csv(out_dir / "human_motion.csv", index=False)
    unsafe_judged: dict[str, int] = {}
    for event in audit.events:
        if not event.safe_judged:
            unsafe_judged[event.key.planner] = unsafe_judged.get(event.key.planner, 0) + 1
    pooled = tests.loc[(tests["scope"] == "pooled") & (tests["zero_method"] == ZERO_METHOD)]
    definitions = planner_definitions(collection)
    roles = planner_roles(definitions)
    progress("claims and figures")
    claims = evaluate_claims(
        pooled,
        trials,
        layout.planners,
        unsafe_judged,
        roles=roles,
        unconstrained=unclaimed(definitions),
    )
    write_claims(claims, note, out_dir / "claims.csv")
    figures = [
        *save_figure(
            fig6_itr(trials, layout.planners, layout.conditions, note), out_dir, "fig6_itr"
        ),
        *save_figure(
            fig_itr_distribution(trials, layout.planners, layout.conditions, note),
            out_dir,
            "fig_itr_distribution",
        ),
        *save_figure(
            fig_safe_collisions(trials, layout.planners, layout.conditions, note),
            out_dir,
            "fig_safecoll",
        ),
        *save_figure(
            fig_plan_time(trials, layout.planners, layout.conditions, note),
            out_dir,
            "fig_plantime",
        ),
        *save_figure(
            fig_impact_potential(impact_potentials(audit), layout.planners, note),
            out_dir,
            "fig_impact_potential",
        ),
    ]
    snapshot = choose_snapshot(
        collection,
        casi=args.fig4_casi or roles.get(CASI_06, CASI_06),
        ca=args.fig4_ca or roles.get(CA, CA),
        requested=args.fig4,
    )
    notes: list[str] = []
    if snapshot is not None:
        casi_rec = collection.records[
            TrialKey(snapshot.env, snapshot.human, snapshot.casi, snapshot.trial)
        ]
        ca_rec = collection.records[
            TrialKey(snapshot.env, snapshot.human, snapshot.ca, snapshot.trial)
        ]
        fig, notes = fig4_snapshot(casi_rec, ca_rec, snapshot, initial_gp_inputs(casi_rec))
        figures += save_figure(fig, out_dir, "fig4_snapshot")
    elif args.fig4 is not None:
        print(
            f"warning: --fig4 {args.fig4}: no ok records for both planners there", file=sys.stderr
        )
    write_csv(provenance_frame(collection), out_dir / "provenance.csv")
    inputs = ReportInputs(
        collection=collection,
        trials=trials,
        table_markdown=table2_markdown(table, layout, note),
        tests=tests,
        claims=tuple(claims),
        audit=audit,
        figures=tuple(figures),
        snapshot=snapshot,
        snapshot_notes=tuple(notes),
        out_dir=out_dir,
        command=command,
        allow_mixed=args.allow_mixed,
        arguments=tuple(option_arguments(args)),
        figure_planners=tuple(layout.planners),
        motion_lines=tuple(motion_section(motions)),
    )
    report = write_report(render_report(inputs), out_dir)
    write_analysis_run(analysis_run(inputs), out_dir)
    print(f"{note}\nwrote {report} and its tables and figures in {out_dir}")
    for problem in collection.problems:
        print(f"warning: unreadable record {problem.path}: {problem.message}", file=sys.stderr)
    if collection.mixed:
        print(f"warning: {mixed_message(collection)}", file=sys.stderr)
    if audit.disagreements:
        print(
            f"error: safety audit: {len(audit.disagreements)} disagreement(s); see "
            f"{out_dir / 'audit_disagreements.csv'}",
            file=sys.stderr,
        )
        return EXIT_DISAGREEMENT
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m analysis``."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(arguments)
    return run(args, "python -m analysis " + " ".join(arguments))


if __name__ == "__main__":
    sys.exit(main())
