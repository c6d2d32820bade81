"""REPORT.md: table, tests, claims, figures, audit, grid completeness and provenance (S10)."""

from __future__ import annotations

import json
import platform
import subprocess
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.audit import AuditResult, format_disagreement, summary_frame
from analysis.claims import ClaimCheck, claims_markdown
from analysis.collect import STOPS_COLUMN, Collection
from analysis.compact import is_compact
from analysis.figures import Snapshot
from analysis.records import relative_path
from analysis.run_files import MACHINE_FILE, RUN_FILE
from analysis.stats import (
    ALTERNATIVE,
    CORRECTION,
    FAMILY_DESCRIPTION,
    SENSITIVITY_ZERO_METHODS,
    ZERO_METHOD,
)
from analysis.tables import TABLE_METRICS, human_label, planner_label

MAX_LISTED = 40
"""Longest list of keys written into REPORT.md; the CSVs have all of them."""
ANALYSIS_PACKAGES = ("numpy", "scipy", "pandas", "matplotlib")
HOLM_ALPHA = 0.05


@dataclass(frozen=True)
class ReportInputs:
    """Everything REPORT.md shows (computed elsewhere)."""

    collection: Collection
    trials: pd.DataFrame
    table_markdown: str
    tests: pd.DataFrame
    claims: tuple[ClaimCheck, ...]
    audit: AuditResult
    figures: tuple[Path, ...]
    snapshot: Snapshot | None
    snapshot_notes: tuple[str, ...]
    out_dir: Path
    command: str
    allow_mixed: bool
    arguments: tuple[str, ...] = ()
    """The analysis options without the directories (recorded in ``analysis_run.json``)."""
    figure_planners: tuple[str, ...] = ()
    """Planners in display order (the tables' order)."""
    motion_lines: tuple[str, ...] = ()
    """The section on the simulated human's motion (``analysis.human_motion.motion_section``)."""


def _bullets(items: Sequence[str], limit: int = MAX_LISTED) -> list[str]:
    lines = [f"- {item}" for item in items[:limit]]
    if len(items) > limit:
        lines.append(f"- ... and {len(items) - limit} more (see trials.csv)")
    return lines


def _fmt(value: object, spec: str = ".3g") -> str:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return str(value)
    return "" if not np.isfinite(number) else format(number, spec)


def _metric(name: object) -> str:
    return TABLE_METRICS.get(str(name), str(name))


def _pair(a: object, b: object) -> str:
    return f"{planner_label(str(a))} vs {planner_label(str(b))}"


def _relative(path: Path, base: Path) -> str:
    try:
        return path.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def _name(path: Path, inputs: ReportInputs) -> str:
    """A record file named relative to the sweep directory (the report is location-free)."""
    return relative_path(path, inputs.collection.root)


def completeness_section(inputs: ReportInputs) -> list[str]:
    """Grid completeness: counts and every missing / failed / duplicate / odd trial by key."""
    c = inputs.collection
    comp = c.completeness
    lines = ["## Grid completeness", "", f"**{comp.sentence()}**", ""]
    if c.manifest is None:
        lines += [
            "No `manifest.json` in the sweep directory: the expected grid is unknown; the trials "
            "found are analysed as they are.",
            "",
        ]
    else:
        lines += [
            f"Manifest: `{_name(c.manifest.path, inputs)}` (experiment `{c.manifest.experiment}`, "
            f"{len(c.manifest.trials)} trials, "
            + (
                f"git commit `{c.manifest.git_commit}`)."
                if c.manifest.git_commit is not None
                else "**no git commit: the code version is unknown**)."
            ),
            "",
        ]
    if c.missing:
        lines += [f"Missing trials ({len(c.missing)}):", *_bullets([str(k) for k in c.missing]), ""]
    failed = c.failed
    if failed:
        items = [
            f"{r.key}: {r.error.type if r.error else ''}: {r.error.message if r.error else ''} "
            f"(`{_name(r.path, inputs)}`)"
            for r in failed
        ]
        lines += [
            f"Failed trials ({len(failed)}), excluded from all metrics:",
            *_bullets(items),
            "",
        ]
    if c.duplicates:
        items = [
            f"{d.key}: analysed `{_name(d.used, inputs)}`; set aside "
            + ", ".join(f"`{_name(p, inputs)}`" for p in d.set_aside)
            for d in c.duplicates
        ]
        lines += [f"Duplicate records ({len(c.duplicates)} keys):", *_bullets(items), ""]
    if c.unexpected:
        lines += [
            f"Records not in the manifest ({len(c.unexpected)}), analysed:",
            *_bullets([str(k) for k in c.unexpected]),
            "",
        ]
    if c.problems:
        lines += [
            f"Unreadable record files ({len(c.problems)}), not analysed:",
            *_bullets([f"`{_name(p.path, inputs)}`: {p.message}" for p in c.problems]),
            "",
        ]
    if c.path_mismatches:
        items = [f"`{_name(m.path, inputs)}` declares {m.key}" for m in c.path_mismatches]
        lines += [
            "Records outside the expected layout `DIR/<env>/<human>/<planner>/trial_<kk>/`:",
            *_bullets(items),
            "",
        ]
    ok = inputs.trials.loc[inputs.trials["status"] == "ok"]
    not_reached = ok.loc[ok["reached_goal"] == False]  # noqa: E712 - object column of bools
    if len(not_reached):
        items = [
            f"{r.env}/{r.human}/{r.planner}/trial_{int(r.trial):02d} (#Itr = {_fmt(r.n_itr, 'g')})"
            for r in not_reached.itertuples()
        ]
        lines += [
            f"Trials that did not reach the goal ({len(items)}; counted with #Itr as "
            "recorded, S7):",
            *_bullets(items),
            "",
        ]
    return lines


def no_pairs_note(planners: Sequence[str]) -> str:
    """Why a report has no signed-rank test and no claim comparing planners (S10).

    Parameters
    ----------
    planners
        The planners the records hold.
    """
    held = ", ".join(f"`{p}`" for p in planners) or "none"
    return (
        f"**No comparison can be made**: a signed-rank test pairs two planners' trials, and "
        f"the records hold one planner ({held}). The claims (b)-(e), which compare planners, "
        "cannot be decided from them; only claim (a) is checked."
    )


def tests_section(inputs: ReportInputs) -> list[str]:
    """Pooled tests, the sensitivity check and the per-condition summary."""
    tests = inputs.tests
    pooled = tests.loc[(tests["scope"] == "pooled") & (tests["zero_method"] == ZERO_METHOD)]
    lines = [
        "## Wilcoxon signed-rank tests",
        "",
        "`scipy.stats.wilcoxon(d, zero_method=..., correction=False, alternative='two-sided', "
        "method=...)` on `d = A - B`, pairs matched explicitly by (env, behaviour, trial) with an "
        "inner join (S10, S11.7). Options: "
        f"alternative=`{ALTERNATIVE}`, zero_method=`{ZERO_METHOD}` (main), "
        f"correction=`{CORRECTION}`, "
        "method decided by a copy of scipy's `auto` rule (n > 50: asymptotic; else exact without "
        "zeros/ties; else permutation for n <= 13, asymptotic above) and reported per test. "
        "Effect size r_rb = matched-pairs rank-biserial correlation on the non-zero differences "
        "(negative: A lower). All-zero differences: test undefined, p = 1 by convention, noted. "
        "Smallest attainable p = 2 / 2^n for n non-zero differences: no test of this size can "
        "give a smaller p, so a comparison whose bound is above a level cannot be significant "
        "at that level (S10).",
        "",
        "| Metric | A vs B | matched | dropped A/B | non-zero | statistic | p | "
        "smallest attainable p | method | r_rb | median A-B | direction of A | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    if tests.empty:  # a subset of one planner: say so instead of empty tables
        return [*lines[:-2], no_pairs_note(inputs.figure_planners), ""]
    for r in pooled.itertuples():
        lines.append(
            f"| {_metric(r.metric)} | {_pair(r.planner_a, r.planner_b)} | {r.n_matched} | "
            f"{r.n_dropped_a}/{r.n_dropped_b} | "
            f"{r.n_nonzero} | {_fmt(r.statistic, '.1f')} | {_fmt(r.p_value)} | "
            f"{_fmt(r.min_attainable_p)} | {r.method} | "
            f"{_fmt(r.rank_biserial, '+.3f')} | {_fmt(r.median_difference, '+.4g')} | "
            f"{r.direction} | {r.note} |"
        )
    lines += ["", "Sensitivity of the pooled p-values to the treatment of zero differences:", ""]
    header = (
        "| Metric | A vs B | "
        + " | ".join(f"p ({z})" for z in (ZERO_METHOD, *SENSITIVITY_ZERO_METHODS))
        + " |"
    )
    lines += [header, "|---|---|" + "---|" * (1 + len(SENSITIVITY_ZERO_METHODS))]
    by = tests.loc[tests["scope"] == "pooled"].set_index(
        ["metric", "planner_a", "planner_b", "zero_method"]
    )
    for r in pooled.itertuples():
        ps = [
            _fmt(by.loc[(r.metric, r.planner_a, r.planner_b, z), "p_value"])
            for z in (ZERO_METHOD, *SENSITIVITY_ZERO_METHODS)
        ]
        lines.append(
            f"| {_metric(r.metric)} | {_pair(r.planner_a, r.planner_b)} | " + " | ".join(ps) + " |"
        )
    per = tests.loc[tests["scope"] == "per_condition"]
    lines += [
        "",
        f"Per condition ({FAMILY_DESCRIPTION}; Holm-adjusted p < {HOLM_ALPHA} counted):",
        "",
    ]
    lines += [
        "| Metric | A vs B | conditions tested | significant (Holm) | A lower | A higher | "
        "smallest attainable p (largest over conditions) |",
        "|---|---|---|---|---|---|---|",
    ]
    if not per.empty:
        for (metric, a, b), group in per.groupby(["metric", "planner_a", "planner_b"], sort=False):
            sig = group.loc[group["p_holm"] < HOLM_ALPHA]
            tested = group.loc[group["n_matched"] > 0]
            lines.append(
                f"| {TABLE_METRICS.get(str(metric), metric)} | {planner_label(str(a))} vs "
                f"{planner_label(str(b))} | {len(tested)} | {len(sig)} | "
                f"{int((sig['direction'] == 'lower').sum())} | "
                f"{int((sig['direction'] == 'higher').sum())} | "
                f"{_fmt(tested['min_attainable_p'].max()) if len(tested) else ''} |"
            )
    lines += [
        "",
        "All rows (pooled, sensitivity, per condition with `p_holm`): "
        "[wilcoxon.csv](wilcoxon.csv).",
        "",
    ]
    return lines


def audit_section(inputs: ReportInputs) -> list[str]:
    """Audit totals per planner, the disagreements and the parameters used."""
    audit = inputs.audit
    summary = summary_frame(audit)
    threshold = (
        "each record's omega_max_judged" if audit.omega_max is None else f"{audit.omega_max:g}"
    )
    lines = [
        "## Safety audit",
        "",
        "Collisions recomputed from `trajectory.npz` (S8: sub-steps 1..S with ||pR - pH|| below "
        "the collision distance; Omega = (e+1)||vR - vH|| / (1/mR + 1/mH); unsafe if Omega > "
        f"Omega_max at any colliding sub-step). Listing threshold: {threshold}. "
        "Containment = share "
        "of steps whose true next position / mean velocity lay in E^1 (S7 d).",
        "",
        "| Planner | trials | steps | collisions | unsafe (listing) | unsafe at 0.6 | "
        "unsafe at 0.3 | "
        "trial-written collisions / unsafe | containment p / v | disagreements |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary.loc[summary["level"] != "condition"].itertuples():
        name = "all" if r.planner == "all" else planner_label(str(r.planner))
        lines.append(
            f"| {name} | {r.n_trials} | {r.n_steps} | {r.n_collisions} | {r.n_unsafe} | "
            f"{r.n_unsafe_at_06} | {r.n_unsafe_at_03} | {r.n_recorded_collisions} / "
            f"{r.n_recorded_unsafe} | {_fmt(r.containment_position_rate)} / "
            f"{_fmt(r.containment_velocity_rate)} | {r.n_disagreements} |"
        )
    disagreements = audit.disagreements
    lines.append("")
    if disagreements:
        lines += [
            f"**ERROR: {len(disagreements)} disagreement(s) between the recomputation and "
            "what the trials wrote:**",
            "",
            *_bullets([format_disagreement(d, inputs.collection.root) for d in disagreements]),
            "",
        ]
    else:
        lines += ["No disagreement between the recomputed collisions and the trials' counts.", ""]
    sources = Counter(tuple(sorted(a.params.sources.items())) for a in audit.audits)
    for items, count in sources.items():
        lines.append(
            f"Parameters for {count} trial(s): "
            + ", ".join(f"{k} from {v}" for k, v in items)
            + "."
        )
    lines += [
        "",
        "Per event: [audit_collisions.csv](audit_collisions.csv); per condition and planner: "
        "[audit_summary.csv](audit_summary.csv).",
        "",
    ]
    return lines


def impact_section(inputs: ReportInputs) -> list[str]:
    """The impact potential of every collision against both thresholds (figure + numbers)."""
    events = inputs.audit.events
    lines = ["## Impact potential of the collisions", ""]
    if not events:
        return [*lines, "No collision in these records.", ""]
    omegas = np.array([e.max_impact_potential for e in events], dtype=float)
    largest = max(events, key=lambda e: e.max_impact_potential)
    lines += [
        f"{len(events)} collisions (S8), recomputed from the sub-steps. Their largest impact "
        f"potential Omega (S5): median {np.median(omegas):.3g}, largest "
        f"{largest.max_impact_potential:.3g} ({largest.key}, step {largest.step}); "
        f"{int((omegas > 0.3).sum())} above 0.3, {int((omegas > 0.6).sum())} above 0.6. "
        "Per planner:",
        "",
        "| Planner | collisions | median Omega | largest Omega | above 0.3 | above 0.6 |",
        "|---|---|---|---|---|---|",
    ]
    for planner in inputs.figure_planners:
        mine = np.array(
            [e.max_impact_potential for e in events if e.key.planner == planner], dtype=float
        )
        if mine.size:
            lines.append(
                f"| {planner_label(planner)} | {mine.size} | {np.median(mine):.3g} | "
                f"{mine.max():.3g} | {int((mine > 0.3).sum())} | {int((mine > 0.6).sum())} |"
            )
    lines += [
        "",
        "The distribution with both thresholds drawn: "
        "[fig_impact_potential.png](fig_impact_potential.png).",
        "",
    ]
    return lines


def containment_section(inputs: ReportInputs) -> list[str]:
    """Share of steps whose true next state lay in the one-step prediction, per planner (S7.2 d)."""
    summary = summary_frame(inputs.audit)
    rows = summary.loc[summary["level"] != "condition"]
    cond = summary.loc[summary["level"] == "condition"]
    lines = [
        "## Containment of the one-step prediction",
        "",
        "Share of planning steps whose true human position at the end of the step lay inside "
        "the predicted `E_p^1`, and whose true average velocity over the step lay inside "
        "`E_v^1` (S4, S7.2 d). The paper's guarantee assumes both hold with high probability.",
        "",
        "| Planner | steps | in E_p^1 | in E_v^1 | E_p^1 range over conditions |",
        "|---|---|---|---|---|",
    ]
    for r in rows.itertuples():
        name = "all" if r.planner == "all" else planner_label(str(r.planner))
        mine = cond if r.planner == "all" else cond.loc[cond["planner"] == r.planner]
        rates = mine["containment_position_rate"].to_numpy(dtype=float)
        rates = rates[np.isfinite(rates)]
        spread = f"{rates.min():.3g} - {rates.max():.3g}" if rates.size else ""
        lines.append(
            f"| {name} | {r.n_steps} | {_fmt(r.containment_position_rate)} | "
            f"{_fmt(r.containment_velocity_rate)} | {spread} |"
        )
    lines += ["", "Per condition: [audit_summary.csv](audit_summary.csv).", ""]
    return lines


def _analysis_commit() -> str:
    """Best-effort git commit of the analysis code (read-only ``git rev-parse``)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def provenance_section(inputs: ReportInputs) -> list[str]:
    """Git commits, packages, machines and times of the records (not of this analysis run)."""
    records = list(inputs.collection.records.values())
    lines = ["## Provenance", ""]
    commits = Counter(str(r.provenance.git_commit) for r in records)
    dirty = sum(1 for r in records if r.provenance.git_dirty)
    lines.append(
        "Git commit(s) of the records: "
        + ", ".join(f"`{c}` ({n})" for c, n in commits.most_common())
        + "."
    )
    manifest = inputs.collection.manifest
    if manifest is not None and manifest.git_commit and set(commits) != {manifest.git_commit}:
        lines.append(
            f"**The manifest was written by commit `{manifest.git_commit}`, which differs from "
            "the records' commit(s).**"
        )
    unknown = sum(1 for r in records if r.provenance.git_commit is None)
    if unknown:
        lines.append(
            f"**{unknown} record(s) name no git commit (git was missing or failed where they "
            "ran): the code version that produced them is unknown.**"
        )
    if dirty:
        lines.append(
            f"**{dirty} record(s) were produced from a working tree with uncommitted changes.**"
        )
    for label, attr in (("Python", "python"), ("Platform", "platform"), ("Machine", "hostname")):
        values = Counter(str(getattr(r.provenance, attr)) for r in records)
        lines.append(f"{label}: " + ", ".join(f"{v} ({n})" for v, n in values.most_common()) + ".")
    versions: dict[str, Counter[str]] = {}
    for r in records:
        for name, version in r.provenance.packages.items():
            versions.setdefault(name, Counter())[str(version)] += 1
    if versions:
        lines += ["", "| Package | version(s) in the records |", "|---|---|"]
        for name in sorted(versions):
            flag = " **(differs)**" if len(versions[name]) > 1 else ""
            lines.append(
                f"| {name} | "
                + ", ".join(f"{v} ({n})" for v, n in versions[name].most_common())
                + f"{flag} |"
            )
    starts = sorted(r.provenance.started_at for r in records if r.provenance.started_at)
    ends = sorted(r.provenance.finished_at for r in records if r.provenance.finished_at)
    walls = [r.provenance.wall_time_s for r in records if r.provenance.wall_time_s is not None]
    lines.append("")
    if starts and ends:
        span = datetime.fromisoformat(ends[-1]) - datetime.fromisoformat(starts[0])
        lines.append(
            f"Trials ran from {starts[0]} to {ends[-1]} ({span.total_seconds():.0f} s from the "
            f"first start to the last end); total trial wall time {sum(walls):.0f} s."
        )
    hashes = Counter(r.config_hash for r in records)
    lines.append(f"Config hashes: {len(hashes)} distinct over {len(records)} records.")
    lines += [
        "",
        "This report is a function of the records only; how it was built (command, options, "
        f"package versions) is in [{RUN_FILE}]({RUN_FILE}), and when, where and from which "
        f"commit of the analysis code in `{MACHINE_FILE}` (written beside it, not committed).",
        "",
    ]
    return lines


def analysis_run(inputs: ReportInputs) -> dict[str, Any]:
    """How this report was built (``analysis_run.json``): the same on every rebuild.

    Parameters
    ----------
    inputs
        Everything computed by the analysis.

    Returns
    -------
    dict
        ``command``, ``arguments`` (the options, without the directories, that rebuild this
        report: :mod:`analysis.check_report` uses them), ``records`` (the directory as given and
        its form, ``raw`` or ``compact``), ``packages`` (versions of the analysis packages).
    """
    return {
        "command": inputs.command,
        "arguments": list(inputs.arguments),
        "records": {
            "directory": inputs.collection.root.as_posix(),
            "form": "compact" if is_compact(inputs.collection.root) else "raw",
        },
        "packages": {p: _version(p) for p in ANALYSIS_PACKAGES},
    }


def analysis_machine() -> dict[str, Any]:
    """When, where and from which commit this analysis runs (``analysis_machine.json``).

    Returns
    -------
    dict
        ``generated_at`` (ISO 8601 UTC), ``git_commit`` of the analysis code, ``python``,
        ``hostname``.
    """
    return {
        "generated_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "git_commit": _analysis_commit(),
        "python": platform.python_version(),
        "hostname": platform.node(),
    }


def write_analysis_run(run: dict[str, Any], out_dir: Path) -> Path:
    """Write ``analysis_run.json`` and, beside it, ``analysis_machine.json``.

    Parameters
    ----------
    run
        Output of :func:`analysis_run`.
    out_dir
        Report directory.

    Returns
    -------
    Path
        The written ``analysis_run.json``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / MACHINE_FILE).write_text(
        json.dumps(analysis_machine(), indent=1, sort_keys=True) + "\n", encoding="utf-8"
    )
    path = out_dir / RUN_FILE
    path.write_text(json.dumps(run, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return path


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def mixed_section(inputs: ReportInputs) -> list[str]:
    """Warning section for mixed provenance (present only with --allow-mixed)."""
    mixed = inputs.collection.mixed
    if not mixed:
        return []
    lines = [
        "## WARNING: mixed provenance",
        "",
        "The records do not all come from one code version / config; the analysis was run "
        "with `--allow-mixed`. Every record's commit and config hash: "
        "[provenance.csv](provenance.csv).",
        "",
    ]
    for finding in mixed:
        lines.append(f"- **{finding.kind}**: {finding.message}")
        lines += [f"  - `{_name(p, inputs)}`" for p in finding.files[:10]]
        if len(finding.files) > 10:
            lines.append(f"  - ... and {len(finding.files) - 10} more")
    lines.append("")
    return lines


def protective_stop_section(inputs: ReportInputs) -> list[str]:
    """SSM's protective stops per planner (docs/method.md S13.5); empty when no record has them
    (the column ``n_protective_stops`` of trials.csv is absent)."""
    trials = inputs.trials
    if STOPS_COLUMN not in trials.columns:
        return []
    ok = trials.loc[(trials["status"] == "ok") & trials[STOPS_COLUMN].notna()]
    lines = [
        "## Protective stops (SSM)",
        "",
        "Steps at which speed and separation monitoring stopped the robot because the measured "
        "separation was below its protective separation distance `S_p` (S13.5); "
        "per trial: `n_protective_stops` of [trials.csv](trials.csv).",
        "",
        "| Planner | trials | steps | protective stops | share of steps | trials with one |",
        "|---|---|---|---|---|---|",
    ]
    for planner, sub in ok.groupby("planner", sort=True):
        stops, steps = float(sub[STOPS_COLUMN].sum()), float(sub["n_itr"].sum())
        share = stops / steps if steps else float("nan")
        lines.append(
            f"| {planner_label(str(planner))} | {len(sub)} | {steps:.0f} | {stops:.0f} | "
            f"{_fmt(share)} | {int((sub[STOPS_COLUMN] > 0).sum())} |"
        )
    return [*lines, ""]


def render_report(inputs: ReportInputs) -> str:
    """The text of REPORT.md.

    Parameters
    ----------
    inputs
        Everything computed by the analysis.

    Returns
    -------
    str
        Markdown.
    """
    note = inputs.collection.completeness.sentence()
    lines = [
        "# Reproduction report: Li et al., RSS 2021 (CA vs CASI)",
        "",
        f"Records: `{inputs.collection.root.name}/` (files are named relative to it). {note}",
        "",
    ]
    lines += mixed_section(inputs)
    if inputs.audit.disagreements:
        lines += [
            f"> **Audit ERROR**: {len(inputs.audit.disagreements)} disagreement(s) between "
            "recomputed collisions and the trial records (see Safety audit).",
            "",
        ]
    lines += [
        "## Table II",
        "",
        inputs.table_markdown,
        "Also: [table2.tex](table2.tex), "
        "[table2.csv](table2.csv) (with standard errors and n); one row per trial: "
        "[trials.csv](trials.csv).",
        "",
    ]
    lines += tests_section(inputs)
    lines += [
        "## The paper's claims (S10)",
        "",
        claims_markdown(inputs.claims),
        f"Data: {note} Details: [claims.csv](claims.csv).",
        "",
    ]
    if len(inputs.figure_planners) < 2:
        lines += [no_pairs_note(inputs.figure_planners), ""]
    lines += ["## Figures", ""]
    for path in inputs.figures:
        if path.suffix == ".png":
            rel = _relative(path, inputs.out_dir)
            lines += [f"![{path.stem}]({rel})", "", f"[{path.stem}.pdf]({rel[:-4]}.pdf)", ""]
    if inputs.snapshot is not None:
        s = inputs.snapshot
        lines.append(
            f"Fig. 4 shows {s.env}, {human_label(s.human)}, trial {s.trial}, step {s.step}: "
            f"{s.reason}. Drawn: human's box, obstacle and robot goal (from the record's config), "
            "the 4 stored predicted position ellipsoids, the executed robot plan, and the GP's "
            "training inputs: the initial dataset's human positions (when the records store "
            "them) and the human positions at the start of the trial's earlier steps."
        )
        lines += [f"- {n}" for n in inputs.snapshot_notes]
    else:
        lines.append(
            "Fig. 4 not drawn: no (env, behaviour, trial) has ok records for both planners."
        )
    lines.append("")
    lines += impact_section(inputs)
    lines += containment_section(inputs)
    lines += protective_stop_section(inputs)
    lines += list(inputs.motion_lines)
    lines += audit_section(inputs)
    lines += completeness_section(inputs)
    lines += provenance_section(inputs)
    return "\n".join(lines) + "\n"


def provenance_frame(collection: Collection) -> pd.DataFrame:
    """One row per record: key, git commit, dirty flag, config hash, hostname, path.

    Parameters
    ----------
    collection
        The records.

    Returns
    -------
    pandas.DataFrame
        Sorted by key.
    """
    rows = [
        {
            "env": k.env,
            "human": k.human,
            "planner": k.planner,
            "trial": k.trial,
            "experiment": r.experiment,
            "git_commit": r.provenance.git_commit,
            "git_dirty": r.provenance.git_dirty,
            "config_hash": r.config_hash,
            "hostname": r.provenance.hostname,
            "record_path": relative_path(r.path, collection.root),
        }
        for k, r in sorted(collection.records.items())
    ]
    return pd.DataFrame(rows)


def write_report(text: str, out_dir: Path) -> Path:
    """Write REPORT.md.

    Parameters
    ----------
    text
        Output of :func:`render_report`.
    out_dir
        Report directory.

    Returns
    -------
    Path
        The written file.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "REPORT.md"
    path.write_text(text, encoding="utf-8")
    return path
