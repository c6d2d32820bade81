"""Planner variants against the planners they vary, trial by trial (docs/extensions.md).

A *variant* is a planner that changes one thing of a standard planner, run in another sweep with
the same seeds (S1.5): the noise-aware ``ca_pn``, ``casi_06_pn``, ``casi_03_pn`` of
``results/noise_aware`` are CA, CASI (0.6) and CASI (0.3) with ellipsoids built from the GP's
predictive standard deviation. Each variant trial is paired with the standard planner's trial of
the same (env, behaviour, trial), which started from the same seed and initial dataset; the
pairs are tested with the two-sided Wilcoxon signed-rank test of :mod:`analysis.stats`, per cell
and pooled (:func:`analysis.compare.compare_runs`).

Usage::

    python -m analysis.variants BASE VARIANTS --pair ca=ca_pn [--pair ...] --out DIR

BASE and VARIANTS are records directories (full or compact) or ``trials.csv`` files. Only the
cells (env, behaviour) the variants ran are compared. Writes ``DIR/variants.csv`` (every test),
``DIR/VARIANTS.md`` and ``DIR/fig_variants.{png,pdf}``. Exit status 0; 2 on unusable input (a run
unreadable, a pair without trials, or paired trials whose seeds differ).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from analysis.collect import KEY_COLUMNS, InputError, write_csv
from analysis.compare import POOLED, compare_runs, load_run
from analysis.figures import planner_colour, save_figure
from analysis.tables import TABLE_METRICS, human_label, planner_label

#: Compared metrics (trial level) and their names. PlanTime is left out: it is a wall time of
#: the machine and its load at the time (S6.1), and a variant's sweep may evaluate its NLP
#: interpreted where the standard run used compiled code (docs/performance.md, "Compiled NLPs").
METRICS: Mapping[str, str] = {
    "containment_position_rate": "in E_p^1",
    "containment_velocity_rate": "in E_v^1",
    **{k: v for k, v in TABLE_METRICS.items() if k != "plan_time_mean"},
}
#: Nominal coverage of the one-step ellipsoid ``E(c, diag(2 (beta s_j)^2))`` when the 1-s
#: displacement is Gaussian with per-axis standard deviation ``s_j`` (S4 step 1): the sum of the
#: two squared standardised errors is chi-square with 2 degrees of freedom and must stay below
#: ``2 beta^2``, so the coverage is ``1 - exp(-beta^2)`` (0.982 for beta = 2).
BETA = 2.0
#: The nominal coverage for :data:`BETA`.
NOMINAL_COVERAGE = 1.0 - float(np.exp(-(BETA**2)))
#: The per-axis box ``mu +- beta s_j`` the ellipsoid circumscribes covers ``erf(beta/sqrt 2)^2``.
NOMINAL_BOX_COVERAGE = 0.9544997361036416**2


def parse_pair(text: str) -> tuple[str, str]:
    """``STANDARD=VARIANT`` -> (standard, variant)."""
    standard, sep, variant = text.partition("=")
    if not sep or not standard or not variant:
        raise argparse.ArgumentTypeError("expected STANDARD=VARIANT, e.g. ca=ca_pn")
    return standard, variant


def paired_runs(
    base: pd.DataFrame, variants: pd.DataFrame, pairs: Sequence[tuple[str, str]]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The standard and the variant trials of the paired planners, keyed by the standard's name.

    Parameters
    ----------
    base, variants
        Ok trials (:func:`analysis.compare.load_run`).
    pairs
        (standard, variant) planner names.

    Returns
    -------
    tuple of pandas.DataFrame
        The base trials of the standard planners that a variant trial pairs with, and those
        variant trials renamed to their standard planner, so that (env, human, planner, trial)
        pairs them: a variant run of a few trials is compared with the same few trials.

    Raises
    ------
    InputError
        A pair with no trial in common, or paired trials whose seeds differ (not the same trial).
    """
    rename = {variant: standard for standard, variant in pairs}
    mine = variants.loc[variants["planner"].isin(list(rename))].copy()
    mine["planner"] = mine["planner"].map(rename)
    cells = set(zip(mine["env"], mine["human"], strict=True))
    in_cells = np.array([(e, h) in cells for e, h in zip(base["env"], base["human"], strict=True)])
    keep = base["planner"].isin([s for s, _ in pairs]).to_numpy() & in_cells
    keys = list(KEY_COLUMNS)
    common = base.loc[keep, keys].merge(mine[keys], on=keys)
    standard = base.loc[keep].merge(common, on=keys)
    mine = mine.merge(common, on=keys)
    merged = standard[[*keys, "seed"]].merge(mine[[*keys, "seed"]], on=keys, suffixes=("", "_v"))
    for name, variant in pairs:
        if not (merged["planner"] == name).any():
            raise InputError(f"no trial of {variant} pairs with a trial of {name}")
    differing = merged.loc[merged["seed"] != merged["seed_v"]]
    if len(differing):
        first = differing.iloc[0]
        raise InputError(
            f"{len(differing)} paired trial(s) differ in seed (not the same trial, S1.5), e.g. "
            f"{first['env']}/{first['human']}/{first['planner']}/trial {first['trial']}"
        )
    return standard, mine


def step_containment(trials: pd.DataFrame) -> pd.DataFrame:
    """Per planner, the share of all its steps whose next state lay in ``E_p^1`` / ``E_v^1``.

    A trial's rate is over its ``n_itr`` steps (S7.2 d), so the pooled share weights each trial
    by its number of steps.
    """
    rows = []
    for planner, group in trials.groupby("planner", sort=False):
        steps = group["n_itr"].to_numpy(dtype=float)
        row: dict[str, object] = {"planner": planner, "n_steps": int(steps.sum())}
        for metric in ("containment_position_rate", "containment_velocity_rate"):
            rates = group[metric].to_numpy(dtype=float)
            row[metric] = float(np.sum(rates * steps) / np.sum(steps))
        rows.append(row)
    return pd.DataFrame(rows)


def outcome_counts(trials: pd.DataFrame) -> pd.DataFrame:
    """Per planner: trials, trials that reached the goal (S8), trials with an unsafe collision
    and the unsafe collisions in all (columns ``n_trials``, ``n_reached``, ``n_unsafe_trials``,
    ``n_unsafe_collisions``)."""
    frame = trials.assign(
        reached=trials["reached_goal"].astype(bool),
        unsafe_trial=trials["n_unsafe_collisions"] > 0,
    )
    return (
        frame.groupby("planner")
        .agg(
            n_trials=("trial", "size"),
            n_reached=("reached", "sum"),
            n_unsafe_trials=("unsafe_trial", "sum"),
            n_unsafe_collisions=("n_unsafe_collisions", "sum"),
        )
        .reset_index()
    )


def _outcome_lines(
    standard: pd.DataFrame, variants: pd.DataFrame, pairs: Sequence[tuple[str, str]]
) -> list[str]:
    """The table of trials reaching the goal and unsafe collisions, standard beside variant."""
    lines = [
        "## Trials reaching the goal and unsafe collisions",
        "",
        "| planner | trials | reached the goal | with an unsafe collision | unsafe collisions | "
        "variant | trials | reached the goal | with an unsafe collision | unsafe collisions |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    a, b = outcome_counts(standard), outcome_counts(variants)
    for name, variant in pairs:
        cells = []
        for frame, label in ((a, planner_label(name)), (b, planner_label(variant))):
            r = frame.loc[frame["planner"] == name].iloc[0]
            cells.append(
                f"{label} | {int(r['n_trials'])} | {int(r['n_reached'])} | "
                f"{int(r['n_unsafe_trials'])} | {int(r['n_unsafe_collisions'])}"
            )
        lines.append(f"| {cells[0]} | {cells[1]} |")
    return [*lines, ""]


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "-"
    return f"{p:.1e}" if p < 0.001 else f"{p:.3f}"


def variants_markdown(
    table: pd.DataFrame,
    standard: pd.DataFrame,
    variants: pd.DataFrame,
    pairs: Sequence[tuple[str, str]],
    sources: tuple[str, str],
) -> str:
    """VARIANTS.md: pooled paired comparisons, step containment, #Itr per cell."""
    label = {s: (planner_label(s), planner_label(v)) for s, v in pairs}
    lines = [
        "# Planner variants against their standard planners",
        "",
        f"Standard: `{sources[0]}`; variants: `{sources[1]}`. Each variant trial is paired with "
        "the standard planner's trial of the same (env, behaviour, trial): same seed, same "
        "initial dataset (S1.5). Differences are variant - standard; p is the two-sided Wilcoxon "
        "signed-rank test (`zero_method='wilcox'`), r_rb the matched-pairs rank-biserial "
        "correlation (S10).",
        "",
        "## One-step containment, pooled over steps",
        "",
        f"Nominal coverage for beta = {BETA:g}: the one-step ellipsoid "
        "`E(c, diag(2 (beta s_j)^2))` holds a Gaussian 1-s displacement with per-axis standard "
        f"deviation `s_j` with probability `1 - exp(-beta^2)` = {NOMINAL_COVERAGE:.3f} (the box "
        f"`mu +- beta s_j` it circumscribes: {NOMINAL_BOX_COVERAGE:.3f}). `E_v^1` is `E_p^1` "
        "shifted by the present position and divided by dt = 1 s, so both rates coincide.",
        "",
        "| planner | steps | in E_p^1 | in E_v^1 | variant | steps | in E_p^1 | in E_v^1 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    a, b = step_containment(standard), step_containment(variants)
    for name, _ in pairs:
        ra = a.loc[a["planner"] == name].iloc[0]
        rb = b.loc[b["planner"] == name].iloc[0]
        lines.append(
            f"| {label[name][0]} | {ra['n_steps']} | {ra['containment_position_rate']:.3f} | "
            f"{ra['containment_velocity_rate']:.3f} | {label[name][1]} | {rb['n_steps']} | "
            f"{rb['containment_position_rate']:.3f} | {rb['containment_velocity_rate']:.3f} |"
        )
    lines += ["", *_outcome_lines(standard, variants, pairs)]
    lines += [
        "## Pooled over the cells: trial means and paired tests",
        "",
        "| metric | standard | variant | n | mean standard | mean variant | difference | p | "
        "r_rb |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    pooled = table.loc[table["env"] == POOLED]
    for metric, name in METRICS.items():
        for s, _ in pairs:
            row = pooled.loc[(pooled["metric"] == metric) & (pooled["planner"] == s)]
            if row.empty:
                continue
            r = row.iloc[0]
            digits = 3 if "rate" in metric else 2
            rb = "-" if not np.isfinite(r["rank_biserial"]) else f"{r['rank_biserial']:+.2f}"
            lines.append(
                f"| {name} | {label[s][0]} | {label[s][1]} | {int(r['n_pairs'])} | "
                f"{r['mean_a']:.{digits}f} | {r['mean_b']:.{digits}f} | "
                f"{r['difference']:+.{digits}f} | {_p(float(r['p_value']))} | {rb} |"
            )
    lines += [
        "",
        "## #Itr and E_p^1 containment per cell",
        "",
        "| cell | standard | n | #Itr | #Itr variant | p | in E_p^1 | in E_p^1 variant | p |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    cells = table.loc[table["env"] != POOLED]
    itr = cells.loc[cells["metric"] == "n_itr"]
    cover = cells.loc[cells["metric"] == "containment_position_rate"]
    for r in itr.itertuples():
        c = cover.loc[
            (cover["env"] == r.env) & (cover["human"] == r.human) & (cover["planner"] == r.planner)
        ].iloc[0]
        lines.append(
            f"| {r.env} {human_label(str(r.human))} | {planner_label(str(r.planner))} | "
            f"{r.n_pairs} | {r.mean_a:.1f} | {r.mean_b:.1f} | {_p(float(r.p_value))} | "
            f"{c['mean_a']:.3f} | {c['mean_b']:.3f} | {_p(float(c['p_value']))} |"
        )
    lines += ["", "Every test: [variants.csv](variants.csv).", ""]
    return "\n".join(lines)


def fig_variants(
    standard: pd.DataFrame, variants: pd.DataFrame, pairs: Sequence[tuple[str, str]]
) -> plt.Figure:
    """Step containment of E_p^1 and mean #Itr, standard beside variant, per planner."""
    a, b = step_containment(standard), step_containment(variants)
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6))
    x = np.arange(len(pairs))
    width = 0.38
    for index, (name, _) in enumerate(pairs):
        colour = planner_colour(name, index)
        cover = [
            float(frame.loc[frame["planner"] == name, "containment_position_rate"].iloc[0])
            for frame in (a, b)
        ]
        itr = [
            float(frame.loc[frame["planner"] == name, "n_itr"].mean())
            for frame in (standard, variants)
        ]
        se = [
            float(frame.loc[frame["planner"] == name, "n_itr"].sem())
            for frame in (standard, variants)
        ]
        for offset, hatch, value in ((-width / 2, "", cover[0]), (width / 2, "//", cover[1])):
            axes[0].bar(x[index] + offset, value, width, color=colour, hatch=hatch, alpha=0.9)
        for offset, hatch, value, err in (
            (-width / 2, "", itr[0], se[0]),
            (width / 2, "//", itr[1], se[1]),
        ):
            axes[1].bar(
                x[index] + offset, value, width, yerr=err, color=colour, hatch=hatch, alpha=0.9
            )
    axes[0].axhline(NOMINAL_COVERAGE, color="black", linestyle="--", linewidth=1)
    axes[0].text(
        len(pairs) - 0.5, NOMINAL_COVERAGE + 0.01, f"nominal {NOMINAL_COVERAGE:.3f}", ha="right"
    )
    axes[0].set_ylim(0.0, 1.08)
    axes[0].set_ylabel("share of steps, next position in E_p^1")
    axes[1].set_ylabel("#Itr (mean, standard error)")
    for ax in axes:
        ax.set_xticks(x, [planner_label(s) for s, _ in pairs])
    handles = [
        plt.Rectangle((0, 0), 1, 1, facecolor="white", edgecolor="black", hatch=h)
        for h in ("", "//")
    ]
    fig.legend(
        handles,
        ["latent sigma (standard)", "predictive sigma (pn)"],
        loc="lower center",
        ncol=2,
        bbox_to_anchor=(0.5, 0.0),
    )
    counts = variants["planner"].value_counts()
    n = f"{counts.min()}" if counts.min() == counts.max() else f"{counts.min()}-{counts.max()}"
    fig.suptitle(f"Noise-aware ellipsoids against the standard planners, {n} pairs per planner")
    fig.tight_layout(rect=(0.0, 0.08, 1.0, 1.0))
    return fig


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.variants BASE VARIANTS --pair S=V ... --out DIR``."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.variants", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("base", type=Path, help="records directory or trials.csv (standard)")
    parser.add_argument("variants", type=Path, help="records directory or trials.csv (variants)")
    parser.add_argument("--pair", type=parse_pair, action="append", required=True)
    parser.add_argument("--out", type=Path, required=True, help="writes variants.csv/.md here")
    args = parser.parse_args(argv)
    pairs: list[tuple[str, str]] = args.pair
    try:
        standard, variants = paired_runs(load_run(args.base), load_run(args.variants), pairs)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table = compare_runs(standard, variants, tuple(METRICS))
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(table, args.out / "variants.csv")
    text = variants_markdown(table, standard, variants, pairs, (str(args.base), str(args.variants)))
    (args.out / "VARIANTS.md").write_text(text)
    save_figure(fig_variants(standard, variants, pairs), args.out, "fig_variants")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
