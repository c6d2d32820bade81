"""Table II of the paper (S10): per-condition means, in the paper's order, lowest in bold.

Columns are (env, behaviour) in the order env1..env5 x (H-Indep-R, H-To-R, H-Away-R); names not
in the paper (user-added envs or behaviours, S9) follow, sorted. Rows are metric x planner in the
order CASI (0.6), CASI (0.3), CA, the extensions' planners (noise-aware variants, the
unconstrained baseline), then other planners sorted. Bold: within each column and metric,
every planner whose mean equals the lowest (to :data:`TIE_RTOL`) is bold; cells without data are
not compared.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.collect import mean_and_se, write_csv
from analysis.labels import HUMAN_LABELS, PLANNER_LABELS, human_label, planner_label

PAPER_ENVS = ("env1", "env2", "env3", "env4", "env5")
TABLE_METRICS: Mapping[str, str] = {
    "n_itr": "#Itr",
    "n_safe_collisions": "#SafeColl",
    "n_unsafe_collisions": "#UnsafeColl",
    "plan_time_mean": "PlanTime (s)",
}
METRIC_DECIMALS: Mapping[str, int] = {
    "n_itr": 1,
    "n_safe_collisions": 2,
    "n_unsafe_collisions": 2,
    "plan_time_mean": 3,
}
TIE_RTOL = 1e-9
"""Relative tolerance under which two means count as tied for the bold mark."""
MISSING_CELL = "—"
SHORT_MARK = "†"
"""Marks a cell computed from fewer trials than expected."""


def _natural(name: str) -> tuple[object, ...]:
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name))


def order_names(names: Iterable[str], known: Sequence[str]) -> list[str]:
    """Known names in their canonical order, then the others in natural sort order.

    Parameters
    ----------
    names
        The names present.
    known
        The canonical order (paper order).

    Returns
    -------
    list of str
        Ordered unique names.
    """
    present = set(names)
    head = [name for name in known if name in present]
    tail = sorted(present - set(known), key=_natural)
    return head + tail


def order_envs(names: Iterable[str]) -> list[str]:
    """Environments: env1..env5, then others (natural sort)."""
    return order_names(names, PAPER_ENVS)


def order_humans(names: Iterable[str]) -> list[str]:
    """Behaviours: indep, to_robot, away_robot, then others sorted."""
    return order_names(names, tuple(HUMAN_LABELS))


def order_planners(names: Iterable[str]) -> list[str]:
    """Planners: casi_06, casi_03, ca, the extensions' (:data:`PLANNER_LABELS`), others sorted."""
    return order_names(names, tuple(PLANNER_LABELS))


def condition_order(envs: Iterable[str], humans: Iterable[str]) -> list[tuple[str, str]]:
    """All (env, human) columns in paper order.

    Parameters
    ----------
    envs, humans
        Names present.

    Returns
    -------
    list of tuple
        Env-major order.
    """
    return [(e, h) for e in order_envs(envs) for h in order_humans(humans)]


@dataclass(frozen=True)
class TableLayout:
    """Row and column order of Table II."""

    conditions: tuple[tuple[str, str], ...]
    planners: tuple[str, ...]
    metrics: tuple[str, ...]


def layout_from(keys: pd.DataFrame) -> TableLayout:
    """The table layout for the (env, human, planner) values present in ``keys``.

    Parameters
    ----------
    keys
        Frame with columns env, human, planner (e.g. the trial table, missing rows included, so
        that a condition with no data still gets a column).

    Returns
    -------
    TableLayout
        Conditions, planners and metrics in display order.
    """
    envs = keys["env"].unique().tolist()
    humans = keys["human"].unique().tolist()
    present = set(zip(keys["env"], keys["human"], strict=True))
    conditions = tuple(c for c in condition_order(envs, humans) if c in present)
    return TableLayout(
        conditions=conditions,
        planners=tuple(order_planners(keys["planner"].unique().tolist())),
        metrics=tuple(TABLE_METRICS),
    )


def table2_frame(
    trials: pd.DataFrame, layout: TableLayout, expected: Mapping[tuple[str, str, str], int]
) -> pd.DataFrame:
    """Long-form Table II: mean, standard error and n per (env, human, planner, metric).

    Parameters
    ----------
    trials
        Trial table (only ok rows contribute).
    layout
        Row / column order.
    expected
        Expected trial count per (env, human, planner).

    Returns
    -------
    pandas.DataFrame
        Columns env, human, planner, metric, mean, se, n, n_expected, lowest (bold mark).
    """
    ok = trials.loc[trials["status"] == "ok"]
    groups = {key: frame for key, frame in ok.groupby(["env", "human", "planner"], sort=False)}
    rows = []
    for metric in layout.metrics:
        for env, human in layout.conditions:
            for planner in layout.planners:
                frame = groups.get((env, human, planner))
                values = np.array([]) if frame is None else frame[metric].to_numpy(dtype=float)
                mean, se, n = mean_and_se(values)
                rows.append(
                    {
                        "env": env,
                        "human": human,
                        "planner": planner,
                        "metric": metric,
                        "mean": mean,
                        "se": se,
                        "n": n,
                        "n_expected": int(expected.get((env, human, planner), 0)),
                    }
                )
    table = pd.DataFrame(rows)
    return table.assign(lowest=lowest_mask(table))


def lowest_mask(table: pd.DataFrame) -> np.ndarray:
    """Bold marks: per (metric, env, human), every planner tied with the lowest mean.

    Parameters
    ----------
    table
        Long-form table with columns metric, env, human, mean.

    Returns
    -------
    numpy.ndarray
        Boolean array aligned with ``table``; False where the mean is NaN.
    """
    means = table["mean"].to_numpy(dtype=float)
    mask = np.zeros(len(table), dtype=bool)
    for _, index in table.groupby(["metric", "env", "human"], sort=False).groups.items():
        positions = table.index.get_indexer(index)
        values = means[positions]
        finite = np.isfinite(values)
        if not finite.any():
            continue
        low = np.min(values[finite])
        tied = finite & np.isclose(values, low, rtol=TIE_RTOL, atol=0.0)
        mask[positions[tied]] = True
    return mask


def _cell_text(row: pd.Series, metric: str, bold: tuple[str, str]) -> str:
    if row["n"] == 0:
        return MISSING_CELL
    text = f"{row['mean']:.{METRIC_DECIMALS.get(metric, 2)}f}"
    if row["lowest"]:
        text = f"{bold[0]}{text}{bold[1]}"
    if row["n"] < row["n_expected"]:
        text += SHORT_MARK
    return text


def _grid(table: pd.DataFrame, layout: TableLayout, bold: tuple[str, str]) -> list[list[str]]:
    indexed = table.set_index(["metric", "planner", "env", "human"])
    lines = []
    for metric in layout.metrics:
        for planner in layout.planners:
            cells = [
                _cell_text(indexed.loc[(metric, planner, env, human)], metric, bold)
                for env, human in layout.conditions
            ]
            lines.append([TABLE_METRICS[metric], planner_label(planner), *cells])
    return lines


def table2_markdown(table: pd.DataFrame, layout: TableLayout, note: str) -> str:
    """Table II as Markdown (lowest in ``**bold**``).

    Parameters
    ----------
    table
        Output of :func:`table2_frame`.
    layout
        Row / column order.
    note
        Completeness sentence, printed under the table.

    Returns
    -------
    str
        Markdown text.
    """
    header = ["Metric", "Planner"] + [f"{e} {human_label(h)}" for e, h in layout.conditions]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in _grid(table, layout, ("**", "**"))]
    lines += [
        "",
        f"Means over trials; lowest of the planners in bold (ties: all bold). PlanTime in "
        f"seconds. {MISSING_CELL} = no data; {SHORT_MARK} = fewer trials than expected. {note}",
    ]
    return "\n".join(lines) + "\n"


def _latex_escape(text: str) -> str:
    return text.replace("_", r"\_").replace("#", r"\#").replace("%", r"\%").replace("&", r"\&")


def table2_latex(table: pd.DataFrame, layout: TableLayout, note: str) -> str:
    """Table II as a LaTeX ``tabular`` (booktabs), env names spanning their behaviours.

    Parameters
    ----------
    table
        Output of :func:`table2_frame`.
    layout
        Row / column order.
    note
        Completeness sentence, added as a comment and a table note.

    Returns
    -------
    str
        LaTeX source.
    """
    envs: list[tuple[str, int]] = []
    for env, _ in layout.conditions:
        if envs and envs[-1][0] == env:
            envs[-1] = (env, envs[-1][1] + 1)
        else:
            envs.append((env, 1))
    n_cols = len(layout.conditions)
    lines = [
        f"% {note}",
        r"\begin{tabular}{ll" + "r" * n_cols + "}",
        r"\toprule",
        " & & "
        + " & ".join(rf"\multicolumn{{{k}}}{{c}}{{{_latex_escape(e)}}}" for e, k in envs)
        + r" \\",
        "Metric & Planner & "
        + " & ".join(_latex_escape(human_label(h)) for _, h in layout.conditions)
        + r" \\",
        r"\midrule",
    ]
    grid = _grid(table, layout, (r"\textbf{", "}"))
    for index, row in enumerate(grid):
        if index and index % len(layout.planners) == 0:
            lines.append(r"\midrule")
        cells = [_latex_escape(row[0]), _latex_escape(row[1])]
        cells += [c.replace(SHORT_MARK, r"$^\dagger$").replace(MISSING_CELL, "--") for c in row[2:]]
        lines.append(" & ".join(cells) + r" \\")
    lines += [
        r"\bottomrule",
        r"\multicolumn{"
        + str(n_cols + 2)
        + r"}{l}{\footnotesize "
        + _latex_escape("Lowest of the planners in bold. PlanTime in seconds. -- no data; ")
        + r"$^\dagger$ fewer trials than expected. "
        + _latex_escape(note)
        + r"} \\",
        r"\end{tabular}",
    ]
    return "\n".join(lines) + "\n"


def table2_csv_frame(table: pd.DataFrame) -> pd.DataFrame:
    """Table II for CSV: labels added, standard errors and n kept.

    Parameters
    ----------
    table
        Output of :func:`table2_frame`.

    Returns
    -------
    pandas.DataFrame
        Columns env, human, human_label, planner, planner_label, metric, metric_label, mean,
        se, n, n_expected, lowest.
    """
    return table.assign(
        human_label=table["human"].map(human_label),
        planner_label=table["planner"].map(planner_label),
        metric_label=table["metric"].map(TABLE_METRICS),
    )[
        [
            "env",
            "human",
            "human_label",
            "planner",
            "planner_label",
            "metric",
            "metric_label",
            "mean",
            "se",
            "n",
            "n_expected",
            "lowest",
        ]
    ]


def write_table2(
    table: pd.DataFrame, layout: TableLayout, note: str, out_dir: Path
) -> dict[str, Path]:
    """Write table2.md, table2.tex and table2.csv.

    Parameters
    ----------
    table
        Output of :func:`table2_frame`.
    layout
        Row / column order.
    note
        Completeness sentence.
    out_dir
        Report directory.

    Returns
    -------
    dict
        Format name -> written path.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "md": out_dir / "table2.md",
        "tex": out_dir / "table2.tex",
        "csv": out_dir / "table2.csv",
    }
    paths["md"].write_text(table2_markdown(table, layout, note), encoding="utf-8")
    paths["tex"].write_text(table2_latex(table, layout, note), encoding="utf-8")
    write_csv(table2_csv_frame(table), paths["csv"])
    return paths
