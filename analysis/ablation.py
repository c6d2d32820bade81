"""The fidelity ablation's summaries and report (docs/fidelity.md).

Three steps, all pure functions of their inputs plus file I/O:

* ``summarise RUNS SUMMARIES``: one per-trial table (the columns of a report's ``trials.csv``)
  per run directory under ``RUNS`` (one per switch, written by ``python -m
  pipeline.campaign.ablation``).
  Only these summaries are committed; the runs' full records are not (docs/fidelity.md gives
  their size).
* ``baseline RECORDS SUMMARIES/NAME.csv``: the same table of a baseline, ``corrected``
  (``results/paper/records``) or ``original`` (``results/paper_original/records``), restricted
  to the ablation grid's environments. The ablation keeps its own copy of both baselines, so
  that its report is a function of ``results/ablation/`` alone: a rerun of ``results/paper``
  (whose PlanTime changes with every run, and whose code may have changed since) leaves the
  ablation's report as it was and still reproducible.
* ``report DIR [--out DIR/report]``: compares every run with the corrected baseline and the
  original (``DIR/summaries/corrected.csv``, ``original.csv``), trial by trial (paired by env,
  behaviour, planner, trial), on the cells of the ablation grid (env1, env2); writes
  ``REPORT.md``, ``itr_by_profile.csv`` (mean #Itr of every profile per cell and planner),
  ``attribution.csv`` (each profile against corrected: per cell and pooled, with paired
  signed-rank tests), ``claims.csv`` (the paper's claims under every profile) and
  ``fig_ablation.png``.

Usage::

    python -m analysis.ablation summarise results/ablation/runs results/ablation/summaries
    python -m analysis.ablation baseline results/paper/records \\
        results/ablation/summaries/corrected.csv
    python -m analysis.ablation baseline results/paper_original/records \\
        results/ablation/summaries/original.csv
    python -m analysis.ablation report results/ablation
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from analysis.claims import evaluate_claims
from analysis.collect import InputError, gather, gather_cell, trials_frame, write_csv
from analysis.compare import POOLED, compare_runs, load_run, shared_metrics
from analysis.figure_files import write_figure
from analysis.human_motion import obstacle_area
from analysis.stats import pooled_tests
from analysis.tables import human_label, order_planners, planner_label

#: The names of the two baselines in every table.
CORRECTED, ORIGINAL = "corrected", "original"
#: Metrics of the attribution table.
METRICS = ("n_itr", "n_safe_collisions", "plan_time_mean", "iterations_mean")
#: The cells where the original and the corrected reproduction disagreed (the issue's question).
AWAY = "away_robot"

__all__ = ["CORRECTED", "ORIGINAL", "baseline", "build_report", "main", "summarise"]


def summarise(runs: Path, summaries: Path) -> list[Path]:
    """Write ``summaries/<run>.csv`` for every run directory under ``runs`` (I/O)."""
    if not runs.is_dir():
        raise InputError(f"{runs} is not a directory")
    written = []
    for run in sorted(p for p in runs.iterdir() if p.is_dir()):
        frame = trials_frame(gather(run, exclude=[run / "report"]))
        summaries.mkdir(parents=True, exist_ok=True)
        # Exact: the summaries are the report's input, its tests must see the records' values.
        written.append(write_csv(frame, summaries / f"{run.name}.csv", exact=True))
    if not written:
        raise InputError(f"{runs} holds no run directory")
    return written


def _subset(trials: pd.DataFrame, envs: Sequence[str]) -> pd.DataFrame:
    return trials[trials["env"].isin(list(envs))].reset_index(drop=True)


def baseline(records: Path, path: Path, envs: Sequence[str]) -> Path:
    """Write a baseline's per-trial table on the ablation grid's environments (I/O).

    Parameters
    ----------
    records
        The baseline's records (raw or compact), e.g. ``results/paper/records``.
    path
        Target ``SUMMARIES/<corrected|original>.csv``.
    envs
        The ablation grid's environments.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        If ``records`` holds no trial in ``envs``.
    """
    frame = trials_frame(gather(records, exclude=[records / "report"]))
    subset = _subset(frame, envs)
    if subset.empty:
        raise InputError(f"{records}: no trial in {', '.join(envs)}")
    return write_csv(subset, path, exact=True)


def _commits(trials: pd.DataFrame) -> list[str]:
    if "git_commit" not in trials:
        return []
    return sorted({str(c)[:7] for c in trials["git_commit"].dropna()})


def build_report(
    profiles: dict[str, pd.DataFrame], expected_trials: int
) -> dict[str, pd.DataFrame]:
    """All tables of the report (pure).

    Parameters
    ----------
    profiles
        Name -> ok trials of that profile on the ablation grid; must contain
        :data:`CORRECTED`.
    expected_trials
        Trials a complete run has (540).

    Returns
    -------
    dict
        ``itr`` (mean #Itr per cell, planner and profile), ``attribution`` (every profile vs
        corrected, :func:`analysis.compare.compare_runs` rows with a ``profile`` column),
        ``claims`` (claim checks per profile), ``completeness`` (trials and commits per profile).
    """
    corrected = profiles[CORRECTED]
    means = []
    for name, trials in profiles.items():
        cell = trials.groupby(["env", "human", "planner"])["n_itr"].mean().rename(name)
        means.append(cell)
    itr = pd.concat(means, axis=1).reset_index()
    attribution = []
    for name, trials in profiles.items():
        if name == CORRECTED:
            continue
        table = compare_runs(corrected, trials, shared_metrics(corrected, trials, METRICS))
        table.insert(0, "profile", name)
        attribution.append(table)
    claims = []
    for name, trials in profiles.items():
        planners = order_planners(trials["planner"].unique())
        pooled = pooled_tests(trials, planners)
        for check in evaluate_claims(pooled, trials, planners):
            row = {"profile": name, **check.__dict__}
            claims.append(row)
    completeness = pd.DataFrame(
        [
            {
                "profile": name,
                "ok_trials": len(trials),
                "expected": expected_trials,
                "commits": " ".join(_commits(trials)),
            }
            for name, trials in profiles.items()
        ]
    )
    return {
        "itr": itr,
        "attribution": pd.concat(attribution, ignore_index=True) if attribution else pd.DataFrame(),
        "claims": pd.DataFrame(claims),
        "completeness": completeness,
    }


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "-"
    return f"{p:.0e}" if p < 0.001 else f"{p:.3f}"


def _itr_markdown(itr: pd.DataFrame, names: Sequence[str]) -> str:
    header = "| cell | planner | " + " | ".join(names) + " |"
    lines = [header, "|" + "---|" * (len(names) + 2)]
    for row in itr.itertuples(index=False):
        values = [getattr(row, n) if hasattr(row, n) else np.nan for n in names]
        cells = " | ".join("-" if not np.isfinite(v) else f"{v:.1f}" for v in values)
        lines.append(
            f"| {row.env} {human_label(str(row.human))} | {planner_label(str(row.planner))} "
            f"| {cells} |"
        )
    return "\n".join(lines) + "\n"


def _attribution_markdown(attribution: pd.DataFrame, names: Sequence[str]) -> str:
    """Per profile: the change of mean #Itr in the H-Away-R cells and pooled, with p."""
    itr = attribution[attribution["metric"] == "n_itr"]
    planners = order_planners(itr["planner"].unique())
    columns = [(env, planner) for env in ("env1", "env2", POOLED) for planner in planners]
    away = human_label("away_robot")
    head = ["profile"] + [
        f"{'all cells' if env == POOLED else f'{env} {away}'} {planner_label(planner)}"
        for env, planner in columns
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in names:
        rows = itr[itr["profile"] == name]
        cells = []
        for env, planner in columns:
            human = POOLED if env == POOLED else AWAY
            match = rows[
                (rows["env"] == env) & (rows["human"] == human) & (rows["planner"] == planner)
            ]
            if match.empty:
                cells.append("-")
                continue
            r = match.iloc[0]
            cells.append(f"{r['difference']:+.1f} (p {_p(float(r['p_value']))})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _iterations_markdown(attribution: pd.DataFrame, names: Sequence[str]) -> str:
    """Per profile and planner, pooled over the cells: mean IPOPT iterations per solve."""
    its = attribution[(attribution["metric"] == "iterations_mean") & (attribution["env"] == POOLED)]
    if its.empty:
        return "(no run has IPOPT iterations in its summary)\n"
    planners = order_planners(its["planner"].unique())
    head = ["profile", *[planner_label(p) for p in planners]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    corrected = its.groupby("planner")["mean_a"].first()
    lines.append(
        f"| {CORRECTED} | " + " | ".join(f"{corrected.get(p, np.nan):.1f}" for p in planners) + " |"
    )
    for name in names:
        rows = its[its["profile"] == name].set_index("planner")
        cells = [
            f"{rows.loc[p, 'mean_b']:.1f} (p {_p(float(rows.loc[p, 'p_value']))})"
            if p in rows.index
            else "-"
            for p in planners
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _claims_markdown(claims: pd.DataFrame, names: Sequence[str]) -> str:
    ids = sorted(claims["claim_id"].unique())
    verdicts = claims.groupby(["profile", "claim_id"])["claim_verdict"].first()
    head = ["profile", *[f"claim ({i})" for i in ids]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    base = {i: verdicts.get((CORRECTED, i)) for i in ids}
    for name in names:
        cells = []
        for i in ids:
            verdict = verdicts.get((name, i), "-")
            mark = " **(changed)**" if name != CORRECTED and verdict != base[i] else ""
            cells.append(f"{verdict}{mark}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    legend = "; ".join(f"({i}) {claims[claims['claim_id'] == i]['claim'].iloc[0]}" for i in ids)
    return "\n".join(lines) + f"\n\nClaims: {legend}.\n"


def _figure(attribution: pd.DataFrame, names: Sequence[str], path: Path) -> Path:
    itr = attribution[(attribution["metric"] == "n_itr") & (attribution["human"] == AWAY)]
    planners = order_planners(itr["planner"].unique())
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.35 * len(names) + 2.2), sharey=True)
    for ax, env in zip(axes, ("env1", "env2"), strict=True):
        width = 0.8 / max(len(planners), 1)
        for k, planner in enumerate(planners):
            values = []
            for name in names:
                row = itr[
                    (itr["profile"] == name) & (itr["env"] == env) & (itr["planner"] == planner)
                ]
                values.append(float(row["difference"].iloc[0]) if not row.empty else np.nan)
            y = np.arange(len(names)) + (k - (len(planners) - 1) / 2) * width
            ax.barh(y, values, height=width, label=planner_label(planner))
        ax.axvline(0.0, color="0.3", lw=0.8)
        labels = [f"{n} (all switches)" if n == ORIGINAL else n for n in names]
        ax.set_yticks(np.arange(len(names)), labels)
        ax.invert_yaxis()
        ax.set_title(f"{env} {human_label('away_robot')}: change of mean #Itr against corrected")
        ax.set_xlabel("mean #Itr (profile) - mean #Itr (corrected), 30 paired trials")
        ax.grid(axis="x", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
    write_figure(fig, [path], dpi=110)  # drawn only in a check's rebuild
    plt.close(fig)
    return path


def write_report(
    out: Path, tables: dict[str, pd.DataFrame], sources: dict[str, str], envs: Sequence[str]
) -> Path:
    """Write the report's files (I/O); returns the path of ``REPORT.md``."""
    out.mkdir(parents=True, exist_ok=True)
    names = list(sources)
    write_csv(tables["itr"], out / "itr_by_profile.csv")
    write_csv(tables["attribution"], out / "attribution.csv")
    write_csv(tables["claims"], out / "claims.csv")
    write_csv(tables["completeness"], out / "completeness.csv")
    _figure(tables["attribution"], [n for n in names if n != CORRECTED], out / "fig_ablation.png")
    complete = tables["completeness"]
    lines = [
        "# Fidelity ablation",
        "",
        f"Grid: {', '.join(envs)} x 3 behaviours x 3 planners x 30 trials per profile; every "
        "profile is the corrected one with one switch flipped to the original's behaviour "
        "(docs/fidelity.md), except `original` (every switch). Trials are paired by (env, "
        "behaviour, planner, trial): the same seed under both profiles. Tests: two-sided "
        "Wilcoxon signed-rank, zero_method='wilcox' (analysis.stats); with 30 pairs per cell.",
        "",
        "## Sources",
        "",
        "| profile | source | ok trials | code commit |",
        "|---|---|---|---|",
    ]
    for row in complete.itertuples(index=False):
        lines.append(
            f"| {row.profile} | `{sources[row.profile]}` | {row.ok_trials} / {row.expected} "
            f"| {row.commits} |"
        )
    lines += [
        "",
        "## Change of mean #Itr against corrected (H-Away-R cells and all cells pooled)",
        "",
        "Each entry: mean #Itr under the profile minus under corrected, and the p-value of the "
        "paired test.",
        "",
        _attribution_markdown(tables["attribution"], [n for n in names if n != CORRECTED]),
        "![change of #Itr per switch](fig_ablation.png)",
        "",
        "## IPOPT iterations per solve (all cells pooled)",
        "",
        "PlanTime is wall-clock time and depends on the machine's load while a run ran; the "
        "iterations per solve do not. Each entry: the mean over trials of a trial's mean "
        "iterations per solve, and the p-value of the paired test against corrected.",
        "",
        _iterations_markdown(tables["attribution"], [n for n in names if n != CORRECTED]),
        "## Mean #Itr per cell and profile",
        "",
        _itr_markdown(tables["itr"], names),
        "## The paper's claims under every profile (ablation grid only)",
        "",
        _claims_markdown(tables["claims"], names),
        "All numbers per cell, metric (#Itr, #SafeColl, PlanTime, IPOPT iterations per solve) "
        "and profile, with every test, "
        "are in `attribution.csv`.",
        "",
    ]
    path = out / "REPORT.md"
    path.write_text("\n".join(lines))
    return path


def _obstacle(config: dict) -> tuple[float, float, float, float] | None:
    """The obstacle's area (x0, x1, y0, y1) from a record's config, or None without one."""
    try:
        return obstacle_area(config)
    except (KeyError, TypeError):
        return None


def run_label(name: str, config: Mapping[str, Any]) -> str:
    """A row's label: a run named after a fidelity switch shows the switch and the value its
    records ran with (``solid_obstacles: false``); other runs (profiles) keep their name."""
    fidelity = config.get("fidelity")
    if isinstance(fidelity, Mapping) and name in fidelity:
        return f"{name}: {json.dumps(fidelity[name]).strip(chr(34))}"
    return name


def paths_figure(
    runs: dict[str, Path], env: str, human: str, planner: str, trials: Sequence[int], path: Path
) -> Path:
    """Both agents' paths (1-s resolution, from the records' step states) of a few trials
    under several profiles: one row per profile, one column per trial (I/O)."""
    collections = {name: gather_cell(root, env, human, planner) for name, root in runs.items()}
    fig, axes = plt.subplots(
        len(runs), len(trials), figsize=(2.6 * len(trials), 2.7 * len(runs)), squeeze=False
    )
    for row, (name, collection) in enumerate(collections.items()):
        by_key = {(k.env, k.human, k.planner, k.trial): r for k, r in collection.records.items()}
        for col, trial in enumerate(trials):
            ax = axes[row][col]
            record = by_key.get((env, human, planner, trial))
            ax.set_xlim(-0.13, 0.63)
            ax.set_ylim(-0.13, 0.63)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=6)
            if record is None or record.summary is None:
                ax.set_title(f"{name}: trial {trial} missing", fontsize=7)
                continue
            label = run_label(name, record.config)
            box = _obstacle(dict(record.config))
            if box is not None:
                x0, x1, y0, y1 = box
                ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.85", lw=0))
            human_path = np.array([s.human_position for s in record.steps])
            robot_path = np.array([s.robot_position for s in record.steps])
            ax.plot(human_path[:, 0], human_path[:, 1], ".-", color="tab:orange", lw=0.8, ms=2)
            ax.plot(robot_path[:, 0], robot_path[:, 1], ".-", color="tab:blue", lw=1.2, ms=2)
            goal = record.config.get("robot", {}).get("goal", (0.2, 0.5))
            ax.plot(*goal, marker="*", color="tab:blue", ms=8)
            ax.plot(0.3, 0.5, marker="o", color="tab:orange", ms=4)
            n_itr = record.summary.n_itr
            ax.set_title(f"{label}, trial {trial}: #Itr {n_itr}", fontsize=7)
    fig.suptitle(
        f"{env} / {human_label(human)} / {planner_label(planner)}: robot (blue) and human "
        "(orange) at the start of every step; robot goal (star), human goal (dot), obstacle "
        "(grey)",
        fontsize=8,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_figure(fig, [path], dpi=110)  # drawn only in a check's rebuild
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m analysis.ablation", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("summarise", help="per-trial tables of the runs")
    s.add_argument("runs", type=Path)
    s.add_argument("summaries", type=Path)
    b = sub.add_parser("baseline", help="a baseline's per-trial table on the ablation grid")
    b.add_argument("records", type=Path, help="the baseline's records, raw or compact")
    b.add_argument("summary", type=Path, help=f"SUMMARIES/{CORRECTED}.csv or {ORIGINAL}.csv")
    b.add_argument("--envs", default="env1,env2")
    r = sub.add_parser("report", help="the ablation report")
    r.add_argument("directory", type=Path, help="holds summaries/; the report goes to report/")
    r.add_argument("--out", type=Path, default=None, help="report folder (default DIR/report)")
    r.add_argument("--envs", default="env1,env2")
    r.add_argument("--trials", type=int, default=540, help="trials of a complete run")
    f = sub.add_parser("paths", help="both agents' paths of some trials under several runs")
    f.add_argument("--run", action="append", required=True, help="NAME=RECORDS_DIR")
    f.add_argument("--cell", default="env2,away_robot,ca", help="ENV,HUMAN,PLANNER")
    f.add_argument("--trial", type=int, action="append", required=True)
    f.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        if args.command == "paths":
            runs = dict(item.split("=", 1) for item in args.run)
            env, human, planner = args.cell.split(",")
            out = paths_figure(
                {k: Path(v) for k, v in runs.items()}, env, human, planner, args.trial, args.out
            )
            print(f"wrote {out}")
            return 0
        if args.command == "summarise":
            for path in summarise(args.runs, args.summaries):
                print(f"wrote {path}")
            return 0
        if args.command == "baseline":
            print(f"wrote {baseline(args.records, args.summary, args.envs.split(','))}")
            return 0
        envs = args.envs.split(",")
        summaries = args.directory / "summaries"
        sources: dict[str, str] = {}
        for name in (CORRECTED, ORIGINAL):  # the baselines first, then the switches
            path = summaries / f"{name}.csv"
            if not path.is_file():
                raise InputError(
                    f"{path}: no {name} baseline (python -m analysis.ablation baseline RECORDS "
                    f"{path} writes it)"
                )
            sources[name] = str(path)
        for path in sorted(summaries.glob("*.csv")):
            sources.setdefault(path.stem, str(path))
        profiles = {name: _subset(load_run(Path(src)), envs) for name, src in sources.items()}
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    tables = build_report(profiles, args.trials)
    out = args.out if args.out is not None else args.directory / "report"
    path = write_report(out, tables, sources, envs)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
