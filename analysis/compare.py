"""Compare two runs trial by trial: per-cell means and paired signed-rank tests (S10).

A *run* is a sweep directory of records (full or compact, as :mod:`analysis` reads them) or a
``trials.csv`` (the per-trial table every report writes). Trials are paired explicitly by
(env, behaviour, planner, trial): the two runs share the seeds of S1.5, so the same key is the
same trial started from the same random stream under two sets of switches (the fidelity
profiles, or any two configs). For each (env, behaviour, planner) cell and for each planner
pooled over its cells, the table gives both means, their difference (B - A) and the two-sided
Wilcoxon signed-rank test of the paired differences (options as in :mod:`analysis.stats`).

Usage::

    python -m analysis.compare RUN_A RUN_B [--label-a A] [--label-b B] [--out DIR]
                                           [--metric n_itr --metric ...]

Prints the #Itr table (Markdown) and writes ``compare.csv`` and ``compare.md`` to ``--out`` if
given. Exit status 0; 2 on unusable input (unreadable run, no trial in common).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.collect import (
    KEY_COLUMNS,
    NLP_COLUMN,
    InputError,
    gather,
    ok_trials,
    read_csv,
    trials_frame,
    write_csv,
)
from analysis.labels import learn_beside
from analysis.stats import signed_rank_test
from analysis.tables import human_label, order_envs, order_humans, order_planners, planner_label

#: Metrics compared by default, with their display names.
METRICS = {
    "n_itr": "#Itr",
    "n_safe_collisions": "#SafeColl",
    "n_unsafe_collisions": "#UnsafeColl",
    "plan_time_mean": "PlanTime (s)",
    "iterations_mean": "IPOPT iterations per solve",
}
#: The "cell" label of a planner's row pooled over all its cells.
POOLED = "all"

__all__ = [
    "METRICS",
    "POOLED",
    "compare_markdown",
    "compare_runs",
    "evaluation_mismatch",
    "load_run",
    "main",
]


def load_run(path: Path) -> pd.DataFrame:
    """The ok trials of a run: a records directory or a ``trials.csv``.

    Raises
    ------
    InputError
        If the path is neither, or holds no ok trial.
    """
    if path.is_file():
        if path.suffix != ".csv":
            raise InputError(f"{path}: expected a records directory or a trials.csv")
        frame = read_csv(path)
        missing = [c for c in (*KEY_COLUMNS, "status") if c not in frame.columns]
        if missing:
            raise InputError(f"{path}: not a trials table (no column {', '.join(missing)})")
        try:
            learn_beside(path)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
    else:
        frame = trials_frame(gather(path, exclude=[path / "report"]))
    trials = ok_trials(frame)
    if trials.empty:
        raise InputError(f"{path}: no ok trial")
    return trials


def evaluation_mismatch(a: pd.DataFrame, b: pd.DataFrame) -> str | None:
    """A warning when PlanTime would pair compiled with interpreted solves, else None.

    An interpreted solve gives the same plan as a compiled one but takes several times its
    PlanTime (:mod:`pipeline.method.codegen`), so a PlanTime difference between such pairs measures
    the evaluation, not the method. Known only for runs whose records say how they solved
    (:data:`analysis.collect.NLP_COLUMN`).
    """
    if NLP_COLUMN not in a or NLP_COLUMN not in b:
        return None
    keys = list(KEY_COLUMNS)
    merged = a[[*keys, NLP_COLUMN]].merge(b[[*keys, NLP_COLUMN]], on=keys, suffixes=("_a", "_b"))
    merged = merged.dropna(subset=[f"{NLP_COLUMN}_a", f"{NLP_COLUMN}_b"])
    differ = merged[merged[f"{NLP_COLUMN}_a"] != merged[f"{NLP_COLUMN}_b"]]
    if differ.empty:
        return None
    kinds = ", ".join(
        f"{n} {x} in A vs {y} in B"
        for (x, y), n in differ.groupby([f"{NLP_COLUMN}_a", f"{NLP_COLUMN}_b"]).size().items()
    )
    return (
        f"warning: PlanTime pairs {len(differ)} of {len(merged)} trials whose NLP was evaluated "
        f"differently ({kinds}): an interpreted solve takes several times a compiled one's "
        "PlanTime, so those differences measure the evaluation, not the method (records' nlp, "
        "docs/records.md)"
    )


def _pairs(a: pd.DataFrame, b: pd.DataFrame, metric: str) -> pd.DataFrame:
    keys = list(KEY_COLUMNS)
    merged = a[[*keys, metric]].merge(b[[*keys, metric]], on=keys, suffixes=("_a", "_b"))
    return merged.dropna(subset=[f"{metric}_a", f"{metric}_b"])


def shared_metrics(a: pd.DataFrame, b: pd.DataFrame, metrics: Iterable[str]) -> list[str]:
    """The ``metrics`` that both trial tables have values of (a table written before a metric
    existed lacks its column, or has it empty)."""
    return [m for m in metrics if m in a and m in b and a[m].notna().any() and b[m].notna().any()]


def compare_runs(
    a: pd.DataFrame, b: pd.DataFrame, metrics: Sequence[str] = tuple(METRICS)
) -> pd.DataFrame:
    """Per (metric, env, behaviour, planner) and per (metric, planner) pooled: paired tests.

    Parameters
    ----------
    a, b
        Trial tables (:func:`load_run`).
    metrics
        Metric columns.

    Returns
    -------
    pandas.DataFrame
        Columns ``metric, env, human, planner, n_pairs, mean_a, mean_b, difference,
        p_value, rank_biserial, method, n_nonzero``; ``env = human =`` :data:`POOLED` for the
        pooled rows. Only keys present (and ok) in both runs are paired.
    """
    rows = []
    for metric in metrics:
        pairs = _pairs(a, b, metric)
        groups: list[tuple[str, str, str, pd.DataFrame]] = []
        for planner in order_planners(pairs["planner"].unique()):
            of_planner = pairs[pairs["planner"] == planner]
            for env in order_envs(of_planner["env"].unique()):
                for human in order_humans(of_planner[of_planner["env"] == env]["human"].unique()):
                    cell = of_planner[(of_planner["env"] == env) & (of_planner["human"] == human)]
                    groups.append((env, human, planner, cell))
            groups.append((POOLED, POOLED, planner, of_planner))
        for env, human, planner, group in groups:
            x, y = group[f"{metric}_a"].to_numpy(), group[f"{metric}_b"].to_numpy()
            test = signed_rank_test(y, x)
            rows.append(
                {
                    "metric": metric,
                    "env": env,
                    "human": human,
                    "planner": planner,
                    "n_pairs": len(group),
                    "mean_a": float(np.mean(x)),
                    "mean_b": float(np.mean(y)),
                    "difference": float(np.mean(y) - np.mean(x)),
                    "p_value": test.p_value,
                    "rank_biserial": test.rank_biserial,
                    "method": test.method,
                    "n_nonzero": test.n_nonzero,
                }
            )
    return pd.DataFrame(rows)


def _p_text(p: float) -> str:
    if not np.isfinite(p):
        return "-"
    return f"{p:.1e}" if p < 0.001 else f"{p:.3f}"


def compare_markdown(table: pd.DataFrame, metric: str, label_a: str, label_b: str) -> str:
    """One metric of :func:`compare_runs` as a Markdown table (cells as rows)."""
    rows = table[table["metric"] == metric]
    name = METRICS.get(metric, metric)
    digits = 3 if metric == "plan_time_mean" else 2
    lines = [
        f"| cell | planner | n | {name} {label_a} | {name} {label_b} | difference | p |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows.itertuples():
        cell = "pooled" if row.env == POOLED else f"{row.env} {human_label(str(row.human))}"
        lines.append(
            f"| {cell} | {planner_label(str(row.planner))} | {row.n_pairs} | "
            f"{row.mean_a:.{digits}f} | {row.mean_b:.{digits}f} | {row.difference:+.{digits}f} | "
            f"{_p_text(float(row.p_value))} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.compare RUN_A RUN_B``."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.compare", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("run_a", type=Path, help="records directory or trials.csv (reference)")
    parser.add_argument("run_b", type=Path, help="records directory or trials.csv (compared)")
    parser.add_argument("--label-a", default="A")
    parser.add_argument("--label-b", default="B")
    parser.add_argument("--metric", action="append", choices=sorted(METRICS), default=None)
    parser.add_argument("--out", type=Path, default=None, help="write compare.csv/.md here")
    args = parser.parse_args(argv)
    try:
        a, b = load_run(args.run_a), load_run(args.run_b)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    # By default every metric both runs have; a metric asked for by name must be there.
    metrics = args.metric or shared_metrics(a, b, METRICS)
    mismatch = evaluation_mismatch(a, b) if "plan_time_mean" in metrics else None
    if mismatch is not None:
        print(mismatch, file=sys.stderr)
    table = compare_runs(a, b, metrics)
    if table.empty or int(table["n_pairs"].max()) == 0:
        print(f"error: {args.run_a} and {args.run_b} have no trial in common", file=sys.stderr)
        return 2
    only_a = len(a) - len(_pairs(a, b, metrics[0]))
    only_b = len(b) - len(_pairs(a, b, metrics[0]))
    text = [
        f"{args.label_a} = {args.run_a}, {args.label_b} = {args.run_b}; paired by "
        f"(env, behaviour, planner, trial); unpaired trials: {only_a} in A, {only_b} in B.\n"
    ]
    for metric in metrics:
        text.append(compare_markdown(table, metric, args.label_a, args.label_b))
    print("\n".join(text))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_csv(table, args.out / "compare.csv")
        (args.out / "compare.md").write_text("\n".join(text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
