"""CASI's #Itr and collisions against Omega_max: the whole curve (docs/extensions.md, S13.4).

Two steps, like :mod:`analysis.ablation`:

* ``summarise RUN SUMMARIES [--baseline RECORDS --baseline-planners ca,casi_03,casi_06]``: the
  per-trial table of the curve's sweep (``SUMMARIES/curve.csv``, the columns of a report's
  ``trials.csv``, written exactly as ``analysis.ablation summarise`` writes its summaries) and,
  with ``--baseline``, the same table of the baseline's planners (``SUMMARIES/baseline.csv``):
  the points the sweep did not rerun (CA, CASI (0.3), CASI (0.6), taken from
  ``results/paper/records``). A baseline trial is kept only if it is the same trial as the
  curve's trials of its (env, behaviour, trial): the same seed (S1.5) and the same config apart
  from the planner block and the bookkeeping keys; anything else is refused, naming the trial
  and the differing keys. ``SUMMARIES/planners.csv`` and ``behaviours.csv`` hold each planner's
  ``safety``, ``Omega_max`` and label, and each behaviour's label, from the records' configs;
  ``SUMMARIES/provenance.csv`` each swept trial's commit and dirty flag.
* ``report SUMMARIES [--out DIR]``: from the summaries alone, writes ``omega_curve.csv`` (per
  planner and behaviour, pooled over the environments and per environment: n, mean #Itr,
  #UnsafeColl and #SafeColl with 95% confidence intervals), ``advantage.csv`` (every CASI point
  against CA, paired), ``OMEGA_CURVE.md`` and ``fig_omega_curve.{png,pdf}``.

Confidence intervals: Student's t-interval over trials, ``mean +- t_{0.975, n-1} s / sqrt(n)``
(``s`` the sample standard deviation), its lower bound clipped at the metric's smallest value
(:data:`LOWEST`: 0 collisions, 1 step). Pooled over environments it treats the 150 trials of a
behaviour as one sample; an interval of a metric with no spread (every #UnsafeColl 0) is the
point itself.

Where the safe-impact advantage begins: for each behaviour and CASI point, the two-sided Wilcoxon
signed-rank test of #Itr (CASI - CA) over the trials paired by (env, trial)
(:func:`analysis.stats.match_pairs`, :func:`analysis.stats.signed_rank_test`), Holm-adjusted over
the CASI points of the behaviour (:func:`analysis.stats.holm`). A point is *significantly below
CA* when its adjusted p is below ``--alpha`` (0.05) and its rank-biserial correlation is
negative. The report names, per behaviour, the smallest such Omega_max, whether every larger
point is also below, and the smallest Omega_max with an unsafe collision (judged at the point's
own Omega_max, ``planner.omega_max_judged``).

CA is the curve's limit of no admissible impact: as Omega_max -> 0 the safe-impact bound
``||vR - vH|| <= rho`` (S5) admits no impact and CASI's feasible set becomes CA's. The figure
draws CA at Omega_max = 0; the unconstrained baseline ``none`` (the stress grid), if present, is
a horizontal dotted reference.

Usage::

    python -m analysis.omega_curve summarise results/omega_curve/run \\
        results/omega_curve/summaries --baseline results/paper/records
    python -m analysis.omega_curve report results/omega_curve/summaries \\
        --out results/omega_curve/report
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

import records
from analysis.collect import Collection, InputError, gather, read_csv, trials_frame, write_csv
from analysis.compare import load_run
from analysis.figures import save_figure
from analysis.report import provenance_frame
from analysis.stats import holm, match_pairs, signed_rank_test
from analysis.summaries import (
    BEHAVIOURS_FILE,
    PLANNERS_FILE,
    PROVENANCE_FILE,
    behaviour_rows,
    planner_rows,
)
from analysis.tables import order_envs, order_humans
from records.checks import canonical_json, flatten

#: Level of the confidence intervals.
CONFIDENCE = 0.95
#: Level of "significantly below CA" (Holm-adjusted over the CASI points of a behaviour).
ALPHA = 0.05
#: The baseline planners of the paper's grid that the curve reuses (docs/extensions.md).
BASELINE_PLANNERS = ("ca", "casi_03", "casi_06")
#: The metrics of the curve, with their names.
METRICS: Mapping[str, str] = {
    "n_itr": "#Itr",
    "n_unsafe_collisions": "#UnsafeColl",
    "n_safe_collisions": "#SafeColl",
}
#: The smallest value of each metric: a t-interval's lower bound is clipped there (a count
#: cannot be negative, nor #Itr below one step).
LOWEST: Mapping[str, float] = {"n_itr": 1.0, "n_unsafe_collisions": 0.0, "n_safe_collisions": 0.0}
#: The ``env`` of rows pooled over the environments.
POOLED = "all"
#: File names of the summaries.
CURVE_FILE, BASELINE_FILE = "curve.csv", "baseline.csv"
#: The config block that differs between a baseline trial and the curve's trials.
PLANNER_BLOCK = "planner"

__all__ = [
    "ALPHA",
    "CONFIDENCE",
    "advantage",
    "curve_table",
    "main",
    "onset",
    "summarise",
    "t_interval",
]


# ------------------------------------------------------------------------------ statistics


def t_interval(
    values: np.ndarray, confidence: float = CONFIDENCE
) -> tuple[float, float, float, int]:
    """Mean and Student's t confidence interval of the finite values.

    Parameters
    ----------
    values
        1-D sample; NaNs are ignored.
    confidence
        Two-sided level.

    Returns
    -------
    tuple of (float, float, float, int)
        ``(mean, low, high, n)``: ``mean +- t_{(1+confidence)/2, n-1} s / sqrt(n)``; NaN bounds
        for n < 2, NaN mean for n = 0.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    mean = float(np.mean(x))
    if n < 2:
        return mean, float("nan"), float("nan"), n
    half = float(stats.t.ppf((1 + confidence) / 2, n - 1)) * float(np.std(x, ddof=1)) / np.sqrt(n)
    return mean, mean - half, mean + half, n


# ------------------------------------------------------------------------------ summarise


def _reduced(config: Mapping[str, Any]) -> dict[str, Any]:
    """A trial's config without the planner block and the bookkeeping keys."""
    return {
        k: v for k, v in config.items() if k not in records.BOOKKEEPING_KEYS and k != PLANNER_BLOCK
    }


def check_same_trials(curve: Collection, base: Collection, planners: Sequence[str]) -> None:
    """Refuse baseline trials that are not the curve's trials of the same (env, human, trial).

    Raises
    ------
    InputError
        A planner of ``planners`` without trials in the curve's cells, or a paired trial whose
        seed or config (planner block and bookkeeping aside) differs.
    """
    reference: dict[tuple[str, str, int], Any] = {}
    for record in curve.ok_records:
        reference.setdefault((record.key.env, record.key.human, record.key.trial), record)
    for planner in planners:
        mine = [r for r in base.ok_records if r.key.planner == planner]
        paired = [r for r in mine if (r.key.env, r.key.human, r.key.trial) in reference]
        if not paired:
            raise InputError(f"{base.root}: no ok trial of {planner} in the curve's cells")
        for record in paired:
            other = reference[(record.key.env, record.key.human, record.key.trial)]
            key = record.key
            where = f"{base.root}: {key.env}/{key.human}/{planner}/trial {key.trial}"
            if record.seed != other.seed:
                raise InputError(f"{where}: seed {record.seed} != {other.seed} of {other.path}")
            a, b = _reduced(record.config), _reduced(other.config)
            if canonical_json(a) != canonical_json(b):
                flat_a, flat_b = flatten(a), flatten(b)
                keys = sorted(
                    k for k in set(flat_a) | set(flat_b) if flat_a.get(k) != flat_b.get(k)
                )
                raise InputError(
                    f"{where}: not the curve's trial (config differs from {other.path} in "
                    f"{', '.join(keys[:5])}{' ...' if len(keys) > 5 else ''})"
                )


def summarise(
    run: Path, summaries: Path, base: Path | None, planners: Sequence[str] = BASELINE_PLANNERS
) -> list[Path]:
    """Write the curve's summaries (module docstring; I/O). Returns the files written.

    Everything is read and checked before the first file is written, so a refused baseline
    leaves ``summaries`` as it was.
    """
    curve = gather(run, exclude=[run / "report"])
    frame = trials_frame(curve)
    if frame.empty or not (frame["status"] == "ok").any():
        raise InputError(f"{run}: no ok trial")
    tables = {CURVE_FILE: frame}
    rows = planner_rows(curve, str(run), None)
    collections = [curve]
    if base is not None:
        baseline = gather(base, exclude=[base / "report"])
        check_same_trials(curve, baseline, planners)
        table = trials_frame(baseline)
        cells = set(zip(frame["env"], frame["human"], frame["trial"], strict=True))
        keep = [
            p in planners and (e, h, t) in cells
            for p, e, h, t in zip(
                table["planner"], table["env"], table["human"], table["trial"], strict=True
            )
        ]
        tables[BASELINE_FILE] = table.loc[keep]
        known = {row["planner"] for row in rows}
        rows += [
            r for r in planner_rows(baseline, str(base), planners) if r["planner"] not in known
        ]
        collections.append(baseline)
    tables[PLANNERS_FILE] = pd.DataFrame(rows)
    tables[BEHAVIOURS_FILE] = behaviour_rows(collections)
    # Each swept trial's commit and dirty flag: the summaries keep what the records said.
    tables[PROVENANCE_FILE] = provenance_frame(curve)
    if base is None:  # a baseline of an earlier summarise would pair with this run
        (summaries / BASELINE_FILE).unlink(missing_ok=True)
    # Exact: the summaries are the report's input, its tests must see the records' values.
    return [write_csv(t, summaries / name, exact=True) for name, t in tables.items()]


# ------------------------------------------------------------------------------ the report


@dataclass(frozen=True)
class CurveInput:
    """The summaries of a curve, read and checked."""

    trials: pd.DataFrame
    """Ok trials of every point (curve and baseline)."""
    planners: pd.DataFrame
    """One row per planner: ``planner, label, safety, omega_max, omega_max_judged, source``."""
    behaviours: Mapping[str, str]
    """Behaviour name -> label."""
    sources: tuple[str, ...]
    """The summary files read."""


def read_summaries(summaries: Path) -> CurveInput:
    """Read ``SUMMARIES`` and check that the baseline's trials pair with the curve's.

    Raises
    ------
    InputError
        A missing file, a planner without its row in ``planners.csv``, no CA, or a paired
        trial whose seed differs (S1.5).
    """
    for name in (CURVE_FILE, PLANNERS_FILE, BEHAVIOURS_FILE):
        if not (summaries / name).is_file():
            raise InputError(
                f"{summaries / name}: missing (python -m analysis.omega_curve summarise)"
            )
    curve = load_run(summaries / CURVE_FILE)
    sources = [str(summaries / CURVE_FILE)]
    frames = [curve]
    if (summaries / BASELINE_FILE).is_file():
        base = load_run(summaries / BASELINE_FILE)
        keys = ["env", "human", "trial"]
        merged = base[[*keys, "seed"]].merge(
            curve[[*keys, "seed"]].drop_duplicates(keys), on=keys, suffixes=("", "_curve")
        )
        differing = merged.loc[merged["seed"].astype(str) != merged["seed_curve"].astype(str)]
        if len(differing):
            first = differing.iloc[0]
            raise InputError(
                f"{summaries / BASELINE_FILE}: {len(differing)} trial(s) differ in seed from "
                f"{CURVE_FILE}, e.g. {first['env']}/{first['human']}/trial {first['trial']}"
            )
        frames.append(base)
        sources.append(str(summaries / BASELINE_FILE))
    trials = pd.concat(frames, ignore_index=True)
    planners = read_csv(summaries / PLANNERS_FILE)
    unknown = sorted(set(trials["planner"]) - set(planners["planner"]))
    if unknown:
        raise InputError(f"{summaries / PLANNERS_FILE}: no row for planner(s) {', '.join(unknown)}")
    if not (planners["safety"] == "ca").any():
        raise InputError(
            f"{summaries / PLANNERS_FILE}: no CA planner (safety: ca), the curve's limit"
        )
    behaviours = read_csv(summaries / BEHAVIOURS_FILE)
    labels = dict(zip(behaviours["human"], behaviours["label"], strict=True))
    return CurveInput(trials, planners, labels, tuple(sources))


def _axis_value(row: Mapping[str, Any]) -> float:
    """The planner's place on the Omega_max axis: its Omega_max; CA at 0; ``none`` NaN."""
    if row["safety"] == "ca":
        return 0.0
    if row["safety"] == "casi":
        return float(row["omega_max"])
    return float("nan")


def _ordered_planners(planners: pd.DataFrame) -> list[str]:
    """CA first, then CASI by Omega_max, then the rest by name."""
    values = {r["planner"]: _axis_value(r) for r in planners.to_dict("records")}
    return sorted(values, key=lambda p: (np.isnan(values[p]), values[p], p))


def curve_table(data: CurveInput, confidence: float = CONFIDENCE) -> pd.DataFrame:
    """Per planner, behaviour and environment (and pooled, ``env = all``): n, means and CIs."""
    info = data.planners.set_index("planner")
    rows = []
    trials = data.trials
    for planner in _ordered_planners(data.planners):
        of_planner = trials.loc[trials["planner"] == planner]
        for human in order_humans(of_planner["human"].unique()):
            of_human = of_planner.loc[of_planner["human"] == human]
            groups = [(POOLED, of_human)] + [
                (env, of_human.loc[of_human["env"] == env])
                for env in order_envs(of_human["env"].unique())
            ]
            for env, group in groups:
                row: dict[str, Any] = {
                    "env": env,
                    "human": human,
                    "planner": planner,
                    "safety": info.loc[planner, "safety"],
                    "omega_max": _axis_value({**info.loc[planner].to_dict(), "planner": planner}),
                    "omega_max_judged": float(info.loc[planner, "omega_max_judged"]),
                }
                for metric in METRICS:
                    mean, low, high, n = t_interval(group[metric].to_numpy(), confidence)
                    low = max(low, LOWEST[metric]) if np.isfinite(low) else low
                    row.update(
                        {
                            "n": n,
                            f"{metric}_mean": mean,
                            f"{metric}_low": low,
                            f"{metric}_high": high,
                        }
                    )
                row["trials_with_unsafe"] = int((group["n_unsafe_collisions"] > 0).sum())
                rows.append(row)
    return pd.DataFrame(rows)


def advantage(data: CurveInput, alpha: float = ALPHA) -> pd.DataFrame:
    """Every CASI point against CA per behaviour: #Itr paired by (env, trial) (module docstring)."""
    planners = data.planners
    ca = str(planners.loc[planners["safety"] == "ca", "planner"].iloc[0])
    casi = [
        p
        for p in _ordered_planners(planners)
        if p in set(planners.loc[planners["safety"] == "casi", "planner"])
    ]
    info = planners.set_index("planner")
    rows = []
    for human in order_humans(data.trials["human"].unique()):
        of_human = data.trials.loc[data.trials["human"] == human]
        block: list[dict[str, Any]] = []
        for planner in casi:
            pairs = match_pairs(of_human, "n_itr", planner, ca)
            test = signed_rank_test(pairs.x, pairs.y)
            mine = of_human.loc[of_human["planner"] == planner]
            block.append(
                {
                    "human": human,
                    "planner": planner,
                    "omega_max": float(info.loc[planner, "omega_max"]),
                    "n_pairs": pairs.n_matched,
                    "itr_mean_casi": float(np.mean(pairs.x)) if pairs.n_matched else np.nan,
                    "itr_mean_ca": float(np.mean(pairs.y)) if pairs.n_matched else np.nan,
                    "mean_difference": test.mean_difference,
                    "p_value": test.p_value,
                    "rank_biserial": test.rank_biserial,
                    "method": test.method,
                    "n_unsafe_collisions": int(mine["n_unsafe_collisions"].sum()),
                    "trials_with_unsafe": int((mine["n_unsafe_collisions"] > 0).sum()),
                }
            )
        adjusted = holm([r["p_value"] for r in block])
        for r, p in zip(block, adjusted, strict=True):
            r["p_holm"] = float(p)
            r["below_ca"] = bool(np.isfinite(p) and p < alpha and r["rank_biserial"] < 0)
        rows += block
    return pd.DataFrame(rows)


def onset(table: pd.DataFrame) -> pd.DataFrame:
    """Per behaviour: where the advantage begins (smallest Omega_max below CA), whether it holds
    at every larger point, and where unsafe impacts begin (smallest Omega_max with one)."""
    rows = []
    for human, group in table.groupby("human", sort=False):
        group = group.sort_values("omega_max")
        below = group.loc[group["below_ca"]]
        first = float(below["omega_max"].iloc[0]) if len(below) else np.nan
        after = group.loc[group["omega_max"] >= first] if len(below) else group.iloc[0:0]
        unsafe = group.loc[group["n_unsafe_collisions"] > 0]
        first_row = below.iloc[0] if len(below) else None
        rows.append(
            {
                "human": human,
                "smallest_omega_below_ca": first,
                "below_ca_at_every_larger": bool(len(below) and after["below_ca"].all()),
                "unsafe_at_smallest": int(first_row["n_unsafe_collisions"])
                if first_row is not None
                else np.nan,
                "smallest_omega_with_unsafe": float(unsafe["omega_max"].iloc[0])
                if len(unsafe)
                else np.nan,
            }
        )
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------ output


def _number(value: float, digits: int = 2) -> str:
    return "-" if not np.isfinite(value) else f"{value:.{digits}f}"


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "-"
    return f"{p:.1e}" if p < 0.001 else f"{p:.3f}"


def _labels(data: CurveInput) -> dict[str, str]:
    return dict(zip(data.planners["planner"], data.planners["label"], strict=True))


def curve_markdown(
    data: CurveInput, table: pd.DataFrame, tests: pd.DataFrame, starts: pd.DataFrame, alpha: float
) -> str:
    """OMEGA_CURVE.md: the pooled curve, the tests against CA and where the advantage begins."""
    label = _labels(data)
    pooled = table.loc[table["env"] == POOLED]
    ci = f"{CONFIDENCE:.0%}"
    lines = [
        "# CASI over Omega_max",
        "",
        "Sources: " + ", ".join(f"`{s}`" for s in data.sources) + ". CA stands at Omega_max = 0 "
        "(no admissible impact, the curve's limit). Means over trials pooled over the "
        f"environments, with {ci} Student's t-intervals over trials. #UnsafeColl of a CASI point "
        "is judged at its own Omega_max, CA's at 0.3 (S8).",
        "",
        f"| behaviour | planner | Omega_max | n | #Itr ({ci} CI) | #UnsafeColl ({ci} CI) | "
        f"trials with an unsafe one | #SafeColl ({ci} CI) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in pooled.to_dict("records"):
        cells = [
            f"{_number(r[f'{m}_mean'])} [{_number(r[f'{m}_low'])}, {_number(r[f'{m}_high'])}]"
            for m in ("n_itr", "n_unsafe_collisions")
        ]
        low, high = r["n_safe_collisions_low"], r["n_safe_collisions_high"]
        safe = f"{_number(r['n_safe_collisions_mean'])} [{_number(low)}, {_number(high)}]"
        lines.append(
            f"| {data.behaviours.get(r['human'], r['human'])} | {label[r['planner']]} | "
            f"{_number(r['omega_max'])} | {r['n']} | {cells[0]} | {cells[1]} | "
            f"{r['trials_with_unsafe']} | {safe} |"
        )
    lines += [
        "",
        "## Each CASI point against CA (#Itr, paired by env and trial)",
        "",
        "Two-sided Wilcoxon signed-rank test of CASI - CA (`zero_method='wilcox'`, "
        "analysis.stats), Holm-adjusted over the CASI points of a behaviour; *below CA*: "
        f"adjusted p < {alpha:g} and r_rb < 0.",
        "",
        "| behaviour | planner | n | #Itr CASI | #Itr CA | difference | p | p (Holm) | r_rb "
        "| below CA | #UnsafeColl |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in tests.to_dict("records"):
        lines.append(
            f"| {data.behaviours.get(r['human'], r['human'])} | {label[r['planner']]} | "
            f"{r['n_pairs']} | {_number(r['itr_mean_casi'])} | {_number(r['itr_mean_ca'])} | "
            f"{r['mean_difference']:+.2f} | {_p(r['p_value'])} | {_p(r['p_holm'])} | "
            f"{_number(r['rank_biserial'])} | {'yes' if r['below_ca'] else 'no'} | "
            f"{r['n_unsafe_collisions']} |"
        )
    lines += ["", "## Where the safe-impact advantage begins", ""]
    for r in starts.to_dict("records"):
        name = data.behaviours.get(r["human"], r["human"])
        if not np.isfinite(r["smallest_omega_below_ca"]):
            text = "no CASI point has #Itr significantly below CA's"
        else:
            text = (
                f"#Itr below CA's from Omega_max = {r['smallest_omega_below_ca']:g} "
                f"({'and' if r['below_ca_at_every_larger'] else 'but not'} at every larger point; "
                f"{int(r['unsafe_at_smallest'])} unsafe collisions there)"
            )
        unsafe = (
            "no unsafe collision at any point"
            if not np.isfinite(r["smallest_omega_with_unsafe"])
            else f"unsafe collisions from Omega_max = {r['smallest_omega_with_unsafe']:g}"
        )
        lines.append(f"- {name}: {text}; {unsafe}.")
    lines += [
        "",
        "![#Itr and collisions against Omega_max](fig_omega_curve.png)",
        "",
        "Per environment: `omega_curve.csv` (rows with env != all); every test: `advantage.csv`.",
        "",
    ]
    return "\n".join(lines)


def fig_omega_curve(data: CurveInput, table: pd.DataFrame) -> plt.Figure:
    """#Itr, #UnsafeColl and #SafeColl against Omega_max, one line per behaviour, CI bands."""
    pooled = table.loc[table["env"] == POOLED]
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS), 3.6))
    humans = order_humans(pooled["human"].unique())
    colours = plt.get_cmap("tab10")
    for ax, (metric, name) in zip(axes, METRICS.items(), strict=True):
        for k, human in enumerate(humans):
            rows = pooled.loc[(pooled["human"] == human) & np.isfinite(pooled["omega_max"])]
            rows = rows.sort_values("omega_max")
            x = rows["omega_max"].to_numpy()
            colour = colours(k)
            ax.plot(
                x[1:],
                rows[f"{metric}_mean"].to_numpy()[1:],
                "o-",
                color=colour,
                label=data.behaviours.get(human, human),
            )
            ax.plot(x[:2], rows[f"{metric}_mean"].to_numpy()[:2], "--", color=colour)
            ax.plot(x[:1], rows[f"{metric}_mean"].to_numpy()[:1], "s", color=colour)
            ax.fill_between(
                x,
                rows[f"{metric}_low"].to_numpy(),
                rows[f"{metric}_high"].to_numpy(),
                color=colour,
                alpha=0.2,
                lw=0,
            )
            none = pooled.loc[(pooled["human"] == human) & (pooled["safety"] == "none")]
            if len(none):
                ax.axhline(float(none[f"{metric}_mean"].iloc[0]), color=colour, ls=":", lw=1)
        ax.set_xlabel("Omega_max (CA at 0: square, dashed)")
        ax.set_ylabel(f"{name} (mean, {CONFIDENCE:.0%} CI)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    note = "; dotted: unconstrained baseline" if (data.planners["safety"] == "none").any() else ""
    fig.suptitle(f"CASI over Omega_max, pooled over environments{note}", fontsize=10)
    fig.tight_layout()
    return fig


def write_report(out: Path, data: CurveInput, alpha: float = ALPHA) -> Path:
    """Write the report's files (I/O); returns the path of ``OMEGA_CURVE.md``."""
    table = curve_table(data)
    tests = advantage(data, alpha)
    starts = onset(tests)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(table, out / "omega_curve.csv")
    write_csv(tests, out / "advantage.csv")
    write_csv(starts, out / "onset.csv")
    save_figure(fig_omega_curve(data, table), out, "fig_omega_curve")
    path = out / "OMEGA_CURVE.md"
    path.write_text(curve_markdown(data, table, tests, starts, alpha))
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.omega_curve", description=__doc__.split("\n\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("summarise", help="per-trial summaries of the curve's run (and baseline)")
    s.add_argument("run", type=Path, help="the curve's sweep directory (records, raw or compact)")
    s.add_argument("summaries", type=Path)
    s.add_argument("--baseline", type=Path, default=None, help="records of the reused points")
    s.add_argument("--baseline-planners", default=",".join(BASELINE_PLANNERS))
    r = sub.add_parser("report", help="the curve's report from the summaries alone")
    r.add_argument("summaries", type=Path)
    r.add_argument("--out", type=Path, default=None, help="default: SUMMARIES/../report")
    r.add_argument("--alpha", type=float, default=ALPHA)
    args = parser.parse_args(argv)
    try:
        if args.command == "summarise":
            planners = [p for p in args.baseline_planners.split(",") if p]
            for path in summarise(args.run, args.summaries, args.baseline, planners):
                print(f"wrote {path}")
            return 0
        if not 0.0 < args.alpha < 1.0:
            raise InputError(f"--alpha {args.alpha}: expected a level between 0 and 1")
        data = read_summaries(args.summaries)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.out if args.out is not None else args.summaries.parent / "report"
    path = write_report(out, data, args.alpha)
    print(path.read_text())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
