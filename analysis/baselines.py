"""ISO/TS 15066's baselines against the paper's planners, trial by trial (docs/extensions.md).

The baselines ``ssm`` (speed and separation monitoring) and ``pfl`` (power and force limiting)
of docs/method.md S13.5 run in sweeps of their own (``experiment=baselines``,
``experiment=baselines_stress``) with the seeds of the paper's and the stress test's runs (S1.5),
so every baseline trial pairs with the trial of each reference planner (CA, CASI (0.6),
CASI (0.3), and the unconstrained ``none`` of the stress run) of the same (env, behaviour,
trial). Unlike :mod:`analysis.variants`, where a variant stands for one standard planner, each
baseline is compared with several reference planners and each reference planner with several
baselines: every ``--pair REFERENCE=BASELINE`` is paired on its own
(:func:`analysis.variants.paired_runs`).

For each pair and behaviour, pooled over the environments (and over all behaviours, when there are
several): the pairs,
mean #Itr of both and the two-sided Wilcoxon signed-rank test of the paired #Itr
(:func:`analysis.stats.signed_rank_test`, ``zero_method='wilcox'``), the trials reaching the
goal, #UnsafeColl (and the trials with one) and #SafeColl of both, each side's collisions
judged at its records' own ``omega_max_judged`` (S8), which the table states. ``--equal-safety
REFERENCE=BASELINE`` marks a pair whose planners admit the same impact (the caller says which;
the two sides must then be judged at the same Omega_max).

Usage::

    python -m analysis.baselines REFERENCE BASELINES --pair ca=ssm [--pair ...]
        [--equal-safety ca=ssm ...] --out DIR

REFERENCE and BASELINES are records directories (full or compact) or ``trials.csv`` files.
Writes ``DIR/baselines.csv`` and ``DIR/BASELINES.md``. Exit status 0; 2 on unusable input (a
run unreadable, a pair without trials, paired trials whose seeds differ, a planner judged at
several thresholds, an equal-safety pair that is not a pair or is judged at two thresholds).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.collect import KEY_COLUMNS, InputError, write_csv
from analysis.compare import POOLED, load_run
from analysis.stats import signed_rank_test
from analysis.tables import human_label, order_humans, planner_label
from analysis.variants import paired_runs, parse_pair

__all__ = ["baseline_table", "baselines_markdown", "main"]

#: Columns of ``baselines.csv``.
COLUMNS = (
    "reference",
    "baseline",
    "human",
    "equal_safety",
    "n_pairs",
    "omega_judged_reference",
    "omega_judged_baseline",
    "itr_reference",
    "itr_baseline",
    "itr_difference",
    "p_value",
    "rank_biserial",
    "method",
    "reached_reference",
    "reached_baseline",
    "unsafe_reference",
    "unsafe_baseline",
    "unsafe_trials_reference",
    "unsafe_trials_baseline",
    "safe_reference",
    "safe_baseline",
)


def judged_at(trials: pd.DataFrame, planner: str) -> float:
    """The one ``omega_max_judged`` of a planner's trials (S8).

    Raises
    ------
    InputError
        If its trials are judged at several thresholds (or at none).
    """
    values = trials["omega_max_judged"].dropna().unique()
    if len(values) != 1:
        raise InputError(
            f"{planner}: its trials are judged at omega_max_judged {sorted(values)}, "
            "expected one value"
        )
    return float(values[0])


def _side(frame: pd.DataFrame, side: str) -> dict[str, float]:
    """Trials reaching the goal and collision counts of one side of a pair."""
    return {
        f"reached_{side}": int(frame["reached_goal"].astype(bool).sum()),
        f"unsafe_{side}": int(frame["n_unsafe_collisions"].sum()),
        f"unsafe_trials_{side}": int((frame["n_unsafe_collisions"] > 0).sum()),
        f"safe_{side}": int(frame["n_safe_collisions"].sum()),
    }


def _of(frame: pd.DataFrame, human: str) -> pd.DataFrame:
    """The trials of one behaviour, or all of them for :data:`POOLED`."""
    return frame if human == POOLED else frame.loc[frame["human"] == human]


def _rows(
    reference: pd.DataFrame, baseline: pd.DataFrame, pair: tuple[str, str], equal: bool
) -> list[dict[str, object]]:
    """One row per behaviour and, with several, one pooled over them (``human = all``); the
    environments pooled in each."""
    keys = list(KEY_COLUMNS)
    merged = reference[[*keys, "n_itr"]].merge(
        baseline[[*keys, "n_itr"]], on=keys, suffixes=("_reference", "_baseline")
    )
    judged = (judged_at(reference, pair[0]), judged_at(baseline, pair[1]))
    if equal and judged[0] != judged[1]:
        raise InputError(
            f"--equal-safety {pair[0]}={pair[1]}: judged at omega_max_judged {judged[0]:g} "
            f"and {judged[1]:g}, not at one threshold"
        )
    humans = order_humans(merged["human"].unique())
    rows = []
    # A grid of one behaviour (the stress test's) has no pooled row: it would repeat the row.
    for human in [*humans, POOLED] if len(humans) > 1 else humans:
        group = _of(merged, human)
        a, b = group["n_itr_reference"].to_numpy(), group["n_itr_baseline"].to_numpy()
        test = signed_rank_test(b, a)
        rows.append(
            {
                "reference": pair[0],
                "baseline": pair[1],
                "human": human,
                "equal_safety": equal,
                "n_pairs": len(group),
                "omega_judged_reference": judged[0],
                "omega_judged_baseline": judged[1],
                "itr_reference": float(np.mean(a)),
                "itr_baseline": float(np.mean(b)),
                "itr_difference": float(np.mean(b) - np.mean(a)),
                "p_value": test.p_value,
                "rank_biserial": test.rank_biserial,
                "method": test.method,
                **_side(_of(reference, human), "reference"),
                **_side(_of(baseline, human), "baseline"),
            }
        )
    return rows


def baseline_table(
    reference: pd.DataFrame,
    baselines: pd.DataFrame,
    pairs: Sequence[tuple[str, str]],
    equal: Sequence[tuple[str, str]] = (),
) -> pd.DataFrame:
    """Every pair (reference, baseline) per behaviour and pooled (:data:`COLUMNS`).

    Parameters
    ----------
    reference, baselines
        Ok trials (:func:`analysis.compare.load_run`).
    pairs
        (reference planner, baseline planner) names; a planner may be in several pairs.
    equal
        The pairs whose planners admit the same impact (each must be one of ``pairs``).

    Raises
    ------
    InputError
        As :func:`analysis.variants.paired_runs` for each pair; an ``equal`` pair not in
        ``pairs`` or judged at two thresholds; a planner judged at several thresholds.
    """
    for pair in equal:
        if pair not in pairs:
            raise InputError(f"--equal-safety {pair[0]}={pair[1]}: not one of the --pair pairs")
    rows = []
    for pair in pairs:
        standard, mine = paired_runs(reference, baselines, [pair])
        rows += _rows(standard, mine, pair, pair in equal)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "-"
    return f"{p:.1e}" if p < 0.001 else f"{p:.3f}"


def baselines_markdown(table: pd.DataFrame, sources: tuple[str, str]) -> str:
    """BASELINES.md: the table of :func:`baseline_table`, one row per pair and behaviour."""
    equal = table.loc[table["equal_safety"], ["reference", "baseline"]].drop_duplicates()
    names = ", ".join(
        f"{planner_label(r)} and {planner_label(b)}" for r, b in equal.itertuples(index=False)
    )
    lines = [
        "# ISO/TS 15066's baselines against the paper's planners",
        "",
        f"Reference planners: `{sources[0]}`; baselines: `{sources[1]}`. Each baseline trial is "
        "paired with the reference planner's trial of the same (env, behaviour, trial): same "
        "seed, same initial dataset (S1.5). Per behaviour, pooled over the environments; `all` "
        "pools the behaviours too (on a grid of several). #Itr: mean steps (S8); difference = "
        "baseline - reference; p is the two-sided Wilcoxon signed-rank test of the paired #Itr "
        "(`zero_method='wilcox'`), "
        "r_rb the matched-pairs rank-biserial correlation (S10). Reached: trials that reached "
        "the goal. #UnsafeColl (trials with one) and #SafeColl: sums over the trials, each "
        "side's collisions judged at its records' `omega_max_judged` (column Omega_judged, S8).",
        "",
        "At equal safety (`=` in the table: pairs whose planners admit the same impact): "
        f"{names or 'none of the pairs'}.",
        "",
        "| reference | baseline | = | behaviour | n | Omega_judged | #Itr | #Itr baseline | "
        "difference | p | r_rb | reached | reached baseline | #UnsafeColl (trials) | "
        "#UnsafeColl baseline (trials) | #SafeColl | #SafeColl baseline |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        rb = "-" if not np.isfinite(r.rank_biserial) else f"{r.rank_biserial:+.2f}"
        human = "all" if r.human == POOLED else human_label(str(r.human))
        lines.append(
            f"| {planner_label(str(r.reference))} | {planner_label(str(r.baseline))} | "
            f"{'=' if r.equal_safety else ''} | {human} | {r.n_pairs} | "
            f"{r.omega_judged_reference:g} / {r.omega_judged_baseline:g} | "
            f"{r.itr_reference:.2f} | {r.itr_baseline:.2f} | {r.itr_difference:+.2f} | "
            f"{_p(float(r.p_value))} | {rb} | {r.reached_reference} | {r.reached_baseline} | "
            f"{r.unsafe_reference} ({r.unsafe_trials_reference}) | "
            f"{r.unsafe_baseline} ({r.unsafe_trials_baseline}) | {r.safe_reference} | "
            f"{r.safe_baseline} |"
        )
    lines += ["", "Every row: [baselines.csv](baselines.csv).", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.baselines REFERENCE BASELINES --pair R=B ... --out``."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.baselines", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("reference", type=Path, help="records directory or trials.csv")
    parser.add_argument("baselines", type=Path, help="records directory or trials.csv")
    parser.add_argument("--pair", type=parse_pair, action="append", required=True)
    parser.add_argument("--equal-safety", type=parse_pair, action="append", default=[])
    parser.add_argument("--out", type=Path, required=True, help="writes baselines.csv/.md here")
    args = parser.parse_args(argv)
    try:
        table = baseline_table(
            load_run(args.reference), load_run(args.baselines), args.pair, args.equal_safety
        )
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(table, args.out / "baselines.csv")
    text = baselines_markdown(table, (str(args.reference), str(args.baselines)))
    (args.out / "BASELINES.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
