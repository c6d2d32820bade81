"""Figures (S10): Fig. 6 (#Itr per planner), Fig. 4 (one-step snapshot), #Itr distributions.

Each figure is built by a pure function returning a matplotlib ``Figure`` (Agg backend) and
saved as PNG and PDF by :func:`save_figure`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from analysis.collect import Collection, mean_and_se
from analysis.figure_files import write_figure
from analysis.records import LoadedRecord, TrialKey, config_value
from analysis.tables import human_label, order_envs, order_humans, planner_label

GRID_CENTRE_MIN = -0.1
"""S1.1: first cell centre per axis (m)."""
GRID_SPACING = 0.05
"""S1.1: cell spacing (m); a cell's edges are its centre +- half of this."""
GRID_CELLS = 15
"""S1.1: cells per axis."""
HUMAN_GOAL = (0.3, 0.5)
"""S1.1: the human's goal pH*."""
GOAL_RADIUS = 0.1
"""S2.5: the robot has reached its goal within this distance."""
VIEW_MARGIN = 0.075
"""Margin (m) around the human's box in the snapshot panels."""
ELLIPSE_POINTS = 200

DPI = 200
FONT_SIZE = 10
PLANNER_COLOURS: Mapping[str, str] = {"casi_06": "#1b7837", "casi_03": "#5aae61", "ca": "#762a83"}
FALLBACK_COLOURS = ("#e08214", "#2166ac", "#b2182b", "#4d4d4d")
MARKERS = ("o", "s", "^", "D", "v", "P")
"""One marker per planner (in display order), so the figures also read in grey print."""
PLAN_COLOUR = "#d6604d"
ELLIPSOID_COLOUR = "#2166ac"
GP_COLOUR = "#4d4d4d"

plt.rcParams.update(
    {
        "font.size": FONT_SIZE,
        "axes.titlesize": FONT_SIZE + 1,
        "axes.labelsize": FONT_SIZE,
        "legend.fontsize": FONT_SIZE - 1,
        "xtick.labelsize": FONT_SIZE - 1,
        "ytick.labelsize": FONT_SIZE - 1,
    }
)


def planner_colour(planner: str, index: int) -> str:
    """Fixed colour per paper planner; others cycle through a fallback palette."""
    return PLANNER_COLOURS.get(planner, FALLBACK_COLOURS[index % len(FALLBACK_COLOURS)])


def save_figure(fig: Figure, out_dir: Path, stem: str) -> list[Path]:
    """Save ``fig`` as ``stem.png`` and ``stem.pdf`` (drawn only inside
    :func:`analysis.figure_files.drawing_only`) and close it.

    Parameters
    ----------
    fig
        The figure.
    out_dir
        Directory (created if needed).
    stem
        File name without extension.

    Returns
    -------
    list of Path
        The PNG and PDF paths.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.pdf"]
    write_figure(fig, paths, dpi=DPI, bbox_inches="tight")  # drawn only in a check's rebuild
    plt.close(fig)
    return paths


# --------------------------------------------------------------------------------------------
# Fig. 6


def fig6_itr(
    trials: pd.DataFrame,
    planners: Sequence[str],
    conditions: Sequence[tuple[str, str]],
    note: str,
) -> Figure:
    """Fig. 6: mean and standard error of #Itr per planner, pooled and per condition.

    Parameters
    ----------
    trials
        Trial table (ok rows used).
    planners
        Planners in display order.
    conditions
        (env, human) conditions in display order.
    note
        Completeness sentence (figure footer).

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: pooled (left), per condition (right).
    """
    return metric_by_planner(
        trials,
        planners,
        conditions,
        note,
        metric="n_itr",
        label="#Itr",
        title="Fig. 6: iterations to reach the goal (#Itr)",
    )


def metric_by_planner(
    trials: pd.DataFrame,
    planners: Sequence[str],
    conditions: Sequence[tuple[str, str]],
    note: str,
    metric: str,
    label: str,
    title: str,
) -> Figure:
    """Mean and standard error of one trial metric per planner, pooled and per condition.

    The layout of Fig. 6, for any column of the trial table (#SafeColl, PlanTime, ...).

    Parameters
    ----------
    trials
        Trial table (ok rows used).
    planners
        Planners in display order.
    conditions
        (env, human) conditions in display order.
    note
        Completeness sentence (figure footer).
    metric
        Column of ``trials``.
    label
        The metric's name on the y axis.
    title
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: pooled (left), per condition (right).
    """
    ok = trials.loc[trials["status"] == "ok"]
    counts: list[int] = []
    fig, (ax_pool, ax_cond) = plt.subplots(
        1, 2, figsize=(11.0, 4.2), gridspec_kw={"width_ratios": [1, 3.6]}
    )
    for index, planner in enumerate(planners):
        mean, se, n = mean_and_se(ok.loc[ok["planner"] == planner, metric].to_numpy(dtype=float))
        colour = planner_colour(planner, index)
        ax_pool.bar(
            index,
            mean,
            yerr=0.0 if np.isnan(se) else se,
            color=colour,
            capsize=4,
            hatch=("", "//", "..", "xx")[index % 4],
            edgecolor="white",
        )
        counts.append(n)
    ax_pool.set_xticks(
        range(len(planners)),
        [f"{planner_label(p)}\nn={n}" for p, n in zip(planners, counts, strict=True)],
    )
    ax_pool.set_ylabel(f"{label} (mean ± s.e.)")
    ax_pool.set_title("Pooled over conditions")
    width = 0.8 / max(len(planners), 1)
    for index, planner in enumerate(planners):
        means, ses = [], []
        for env, human in conditions:
            sel = ok.loc[(ok["planner"] == planner) & (ok["env"] == env) & (ok["human"] == human)]
            mean, se, _ = mean_and_se(sel[metric].to_numpy(dtype=float))
            means.append(mean)
            ses.append(0.0 if np.isnan(se) else se)
        x = np.arange(len(conditions)) + (index - (len(planners) - 1) / 2) * width
        ax_cond.errorbar(
            x,
            means,
            yerr=ses,
            fmt=MARKERS[index % len(MARKERS)],
            ms=5,
            capsize=2,
            color=planner_colour(planner, index),
            label=planner_label(planner),
        )
    _condition_axis(ax_cond, conditions)
    ax_cond.set_title("Per condition", loc="left")
    ax_cond.legend(
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncols=len(planners),
        frameon=False,
        borderaxespad=0.1,
    )
    ax_cond.set_ylim(bottom=0)
    ax_pool.set_ylim(bottom=0, top=max(ax_pool.get_ylim()[1], ax_cond.get_ylim()[1]))
    ax_cond.set_ylim(ax_pool.get_ylim())
    fig.suptitle(title)
    fig.text(0.5, -0.02, note, ha="center", va="top", fontsize=FONT_SIZE - 2, wrap=True)
    fig.tight_layout()
    return fig


def fig_safe_collisions(
    trials: pd.DataFrame,
    planners: Sequence[str],
    conditions: Sequence[tuple[str, str]],
    note: str,
) -> Figure:
    """#SafeColl per planner, pooled and per condition (the layout of Fig. 6)."""
    return metric_by_planner(
        trials,
        planners,
        conditions,
        note,
        metric="n_safe_collisions",
        label="#SafeColl",
        title="Safe collisions per trial (#SafeColl)",
    )


def fig_plan_time(
    trials: pd.DataFrame,
    planners: Sequence[str],
    conditions: Sequence[tuple[str, str]],
    note: str,
) -> Figure:
    """PlanTime per planner, pooled and per condition (the layout of Fig. 6)."""
    return metric_by_planner(
        trials,
        planners,
        conditions,
        note,
        metric="plan_time_mean",
        label="PlanTime (s)",
        title="IPOPT wall time per planning step, mean over each trial (PlanTime)",
    )


def _env_boundaries(conditions: Sequence[tuple[str, str]]) -> list[float]:
    return [i - 0.5 for i in range(1, len(conditions)) if conditions[i][0] != conditions[i - 1][0]]


def short_human_label(name: str) -> str:
    """A behaviour's tick label under each env: its label without the ``H-`` and ``-R`` of the
    paper's naming (H-Indep-R -> Indep, H-Lunge-R -> Lunge); other labels as they are."""
    label = human_label(name)
    return label.removeprefix("H-").removesuffix("-R") or label


ENV_LABEL_Y = -0.075
"""Axes-fraction height of the env names below the behaviour tick labels."""


def _condition_axis(ax: Axes, conditions: Sequence[tuple[str, str]]) -> None:
    """Behaviour tick labels, env names centred under their group, env separators."""
    ax.set_xticks(
        range(len(conditions)),
        [short_human_label(h) for _, h in conditions],
        fontsize=FONT_SIZE - 2,
    )
    ax.set_xlim(-0.6, len(conditions) - 0.4)
    edges = [-0.5, *_env_boundaries(conditions), len(conditions) - 0.5]
    for left, right in pairwise(edges):
        env = conditions[int(left + 0.5)][0]
        ax.text(
            (left + right) / 2,
            ENV_LABEL_Y,
            env,
            transform=ax.get_xaxis_transform(),
            ha="center",
            va="top",
            fontsize=FONT_SIZE - 1,
            fontweight="bold",
        )
    for boundary in edges[1:-1]:
        ax.axvline(boundary, color="0.8", lw=0.8)
    humans = order_humans({h for _, h in conditions})
    keys = [f"{short_human_label(h)} = {human_label(h)}" for h in humans]
    shortened = [
        k for k, h in zip(keys, humans, strict=True) if short_human_label(h) != human_label(h)
    ]
    ax.set_xlabel(
        f"behaviour ({', '.join(shortened)}) and env" if shortened else "behaviour and env",
        labelpad=28,
    )


# --------------------------------------------------------------------------------------------
# #Itr distributions


def fig_itr_distribution(
    trials: pd.DataFrame,
    planners: Sequence[str],
    conditions: Sequence[tuple[str, str]],
    note: str,
) -> Figure:
    """Box plots of #Itr per condition and planner with every trial drawn as a dot.

    Trials that did not reach the goal (counted with the step cap, S7.3) are drawn as black
    crosses on a dashed line at the cap, so they are told apart from trials that reached the
    goal in exactly that many steps.

    Parameters
    ----------
    trials
        Trial table (ok rows used).
    planners
        Planners in display order.
    conditions
        Conditions in display order.
    note
        Completeness sentence.

    Returns
    -------
    matplotlib.figure.Figure
        One panel.
    """
    ok = trials.loc[trials["status"] == "ok"]
    fig, ax = plt.subplots(figsize=(11.0, 4.2))
    width = 0.8 / max(len(planners), 1)
    rng = np.random.default_rng(0)  # jitter only; fixed so the figure is reproducible
    for index, planner in enumerate(planners):
        colour = planner_colour(planner, index)
        data, positions = [], []
        for c_index, (env, human) in enumerate(conditions):
            sel = ok.loc[(ok["planner"] == planner) & (ok["env"] == env) & (ok["human"] == human)]
            values = sel["n_itr"].to_numpy(dtype=float)
            capped = ~sel["reached_goal"].astype(bool).to_numpy()
            pos = c_index + (index - (len(planners) - 1) / 2) * width
            if values.size:
                data.append(values)
                positions.append(pos)
                jitter = rng.uniform(-width / 4, width / 4, size=values.size)
                marker = MARKERS[index % len(MARKERS)]
                ax.plot(
                    pos + jitter[~capped], values[~capped], marker, color=colour, ms=2.5, alpha=0.6
                )
                ax.plot(
                    pos + jitter[capped], values[capped], "x", color="k", ms=4, mew=1.0, zorder=4
                )
        if data:
            ax.boxplot(
                data,
                positions=positions,
                widths=width * 0.8,
                showfliers=False,
                patch_artist=True,
                boxprops={"facecolor": "none", "edgecolor": colour},
                medianprops={"color": colour},
                whiskerprops={"color": colour},
                capprops={"color": colour},
            )
        ax.plot([], [], MARKERS[index % len(MARKERS)], color=colour, label=planner_label(planner))
    not_reached = ok.loc[~ok["reached_goal"].astype(bool), "n_itr"]
    if len(not_reached):
        cap = float(not_reached.max())
        ax.axhline(cap, color="k", lw=0.8, ls="--", zorder=0)
        ax.plot(
            [],
            [],
            "x",
            color="k",
            label=f"goal not reached: {len(not_reached)} trials at the cap (#Itr = {cap:g})",
        )
    _condition_axis(ax, conditions)
    ax.set_ylabel("#Itr per trial")
    highest = float(ok["n_itr"].max()) if len(ok) else 0.0
    ax.set_ylim(bottom=0, top=max(ax.get_ylim()[1], highest + 3))  # room for the cap crosses
    ax.legend(
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncols=len(planners) + 1,
        frameon=False,
        borderaxespad=0.1,
    )
    ax.set_title(
        "#Itr per trial: box = quartiles, whiskers = 1.5 IQR, dots = trials", loc="left", pad=20
    )
    fig.text(0.5, -0.02, note, ha="center", va="top", fontsize=FONT_SIZE - 2, wrap=True)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------------------------
# Impact potential of the collisions


IMPACT_THRESHOLDS = (0.3, 0.6)
"""The two Omega_max of the study (S1.4): CASI (0.3) and CA are judged at 0.3, CASI (0.6) at 0.6."""
IMPACT_BINS = 40


def fig_impact_potential(
    omegas: Mapping[str, np.ndarray],
    planners: Sequence[str],
    note: str,
    thresholds: Sequence[float] = IMPACT_THRESHOLDS,
) -> Figure:
    """Histogram of the largest impact potential Omega of every collision, per planner (S5, S8).

    Parameters
    ----------
    omegas
        Planner -> (n,) the ``max_impact_potential`` of each of its collisions (recomputed by
        the audit from the sub-steps).
    planners
        Planners in display order.
    note
        Completeness sentence (figure footer).
    thresholds
        The ``Omega_max`` values drawn as vertical lines.

    Returns
    -------
    matplotlib.figure.Figure
        One panel; the x axis always reaches past the largest threshold, so the gap between the
        collisions and the thresholds is visible.
    """
    values = [np.asarray(omegas.get(p, ()), dtype=float) for p in planners]
    every = np.concatenate([v for v in values if v.size] or [np.zeros(0)])
    top = max([*thresholds, float(every.max()) if every.size else 0.0]) * 1.08
    bins = np.linspace(0.0, top, IMPACT_BINS + 1).tolist()
    fig, ax = plt.subplots(figsize=(8.0, 3.8))
    tallest = 0.0
    for index, (planner, v) in enumerate(zip(planners, values, strict=True)):
        counts, _, _ = ax.hist(
            v,
            bins=bins,
            histtype="step",
            lw=1.6,
            color=planner_colour(planner, index),
            ls=("-", "--", ":", "-.")[index % 4],
            label=f"{planner_label(planner)} ({v.size} collisions)",
        )
        tallest = max(tallest, float(np.max(counts)) if len(counts) else 0.0)
    labels = []

    def line_label(x: float, text: str, colour: str) -> None:
        # Written upwards beside its line, in the headroom above the bars (below): no other
        # line crosses it unless two lines are closer than a label's height.
        label = ax.annotate(
            text,
            xy=(x, 0.97),
            xycoords=ax.get_xaxis_transform(),
            xytext=(3, 0),
            textcoords="offset points",
            rotation=90,
            ha="left",
            va="top",
            color=colour,
            fontsize=FONT_SIZE - 1,
        )
        labels.append(label)

    for threshold in thresholds:
        ax.axvline(threshold, color="#b2182b", lw=1.2)
        line_label(threshold, f"Omega_max = {threshold:g}", "#b2182b")
    if every.size:
        largest = float(every.max())
        ax.axvline(largest, color="0.3", lw=0.8, ls="--")
        line_label(largest, f"largest {largest:.3g}", "0.3")
    ax.set_xlim(0.0, top)
    ax.set_xlabel("largest impact potential Omega = (2/3) ||vR - vH|| of a collision")
    ax.set_ylabel("collisions")
    ax.set_title(
        f"Impact potential of all {every.size} collisions (above Omega_max: unsafe)", loc="left"
    )
    # Beside the axes: inside, it covers bars or the labels of the lines whatever the data.
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.text(0.5, -0.02, note, ha="center", va="top", fontsize=FONT_SIZE - 2, wrap=True)
    fig.tight_layout()
    # The labels are placed in axes fractions: measure (in the final layout) where the lowest
    # one ends and lift the y range so that the tallest bar stays below it.
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    to_axes = ax.transAxes.inverted()
    lowest = min(
        (to_axes.transform(t.get_window_extent(renderer))[0, 1] for t in labels), default=1
    )
    ax.set_ylim(0.0, max(tallest, 1.0) / max(lowest - 0.04, 0.2))
    return fig


# --------------------------------------------------------------------------------------------
# Fig. 4


@dataclass(frozen=True)
class Snapshot:
    """Which step Fig. 4 shows and why."""

    env: str
    human: str
    trial: int
    step: int
    casi: str
    ca: str
    reason: str


def _intrusion(record: LoadedRecord, step: int) -> float:
    """Smallest ``(pR^t - c^t)^T Q^-1 (pR^t - c^t)`` of a feasible plan (< 1: it enters E_p^t)."""
    s = record.steps[step]
    if s.plan is None or s.plan_status != "feasible":
        return float("inf")
    return min(
        (
            ell.normalised_distance(point)
            for ell, point in zip(s.ellipsoids.position, s.plan.robot_position, strict=False)
        ),
        default=float("inf"),
    )


def _enters_ellipsoid(record: LoadedRecord, step: int) -> bool:
    return _intrusion(record, step) < 1.0


def choose_snapshot(
    collection: Collection,
    casi: str = "casi_06",
    ca: str = "ca",
    requested: tuple[str, str, int, int | None] | None = None,
) -> Snapshot | None:
    """Pick the (env, human, trial, step) of Fig. 4.

    Default: step 0 (where both planners face the very same state, S1.5 pairing) of the
    (env, human, trial) whose feasible CASI plan goes deepest into a predicted position
    ellipsoid (smallest normalised distance; ties in table order): the situation the paper's
    Fig. 4 illustrates. If no CASI plan enters one at step 0, the first step of the first trial
    where one does; else the first pair of ok records, step 0. With ``requested`` (env, human,
    trial) and no step, the first step of that trial where the CASI plan enters an ellipsoid.

    Parameters
    ----------
    collection
        The records.
    casi, ca
        The two planners to show.
    requested
        (env, human, trial, step or None) chosen by the user.

    Returns
    -------
    Snapshot or None
        None if no (env, human, trial) has ok records for both planners (or the request has
        none).
    """
    records = collection.records
    env_rank = {e: i for i, e in enumerate(order_envs({k.env for k in records}))}
    human_rank = {h: i for i, h in enumerate(order_humans({k.human for k in records}))}
    candidates = []
    for key in sorted(records, key=lambda k: (env_rank[k.env], human_rank[k.human], k.trial)):
        if key.planner != casi:
            continue
        other = TrialKey(key.env, key.human, ca, key.trial)
        both = (records[key], records.get(other))
        if all(r is not None and r.ok and r.steps for r in both):
            candidates.append((key, records[key], records[other]))
    if requested is not None:
        env, human, trial, step = requested
        candidates = [
            c for c in candidates if (c[0].env, c[0].human, c[0].trial) == (env, human, trial)
        ]
        if not candidates:
            return None
        key, rec, other_rec = candidates[0]
        n_steps = min(len(rec.steps), len(other_rec.steps))
        if step is not None:
            chosen = min(max(step, 0), max(n_steps - 1, 0))
            return Snapshot(env, human, trial, chosen, casi, ca, "the requested step")
        candidates = [candidates[0]]
    else:
        depth = [(_intrusion(rec, 0), i) for i, (_, rec, _) in enumerate(candidates)]
        deepest, index = min(depth, default=(float("inf"), -1))
        if deepest < 1.0:
            key = candidates[index][0]
            return Snapshot(
                key.env,
                key.human,
                key.trial,
                0,
                casi,
                ca,
                f"both planners face the same state; the {planner_label(casi)} plan goes "
                "deepest into a predicted ellipsoid here",
            )
    for key, rec, other_rec in candidates:
        n_steps = min(len(rec.steps), len(other_rec.steps))
        for step in range(n_steps):
            if _enters_ellipsoid(rec, step):
                return Snapshot(
                    key.env,
                    key.human,
                    key.trial,
                    step,
                    casi,
                    ca,
                    f"the first step where the {planner_label(casi)} plan enters a predicted "
                    "ellipsoid",
                )
    if not candidates:
        return None
    key = candidates[0][0]
    return Snapshot(
        key.env,
        key.human,
        key.trial,
        0,
        casi,
        ca,
        f"no {planner_label(casi)} plan enters a predicted ellipsoid; the first step",
    )


def cell_edges(index_range: Sequence[int]) -> tuple[float, float]:
    """Outer edges (m) of an inclusive cell-index range (S1.1, S1.2).

    Parameters
    ----------
    index_range
        ``[first, last]`` cell indices.

    Returns
    -------
    tuple of float
        (low edge, high edge).
    """
    first, last = int(index_range[0]), int(index_range[1])
    half = GRID_SPACING / 2
    return (
        GRID_CENTRE_MIN + first * GRID_SPACING - half,
        GRID_CENTRE_MIN + last * GRID_SPACING + half,
    )


def obstacle_box(config: Mapping[str, Any]) -> tuple[float, float, float, float] | None:
    """(x0, x1, y0, y1) of the obstacle from ``config.env.obstacle.{ix, iy}``; None if absent.

    Parameters
    ----------
    config
        A record's resolved config.

    Returns
    -------
    tuple or None
        The box, or None when the keys are missing or malformed.
    """
    ix = config_value(config, "env.obstacle.ix")
    iy = config_value(config, "env.obstacle.iy")
    if not (isinstance(ix, Sequence) and isinstance(iy, Sequence)):
        return None
    try:
        x0, x1 = cell_edges(ix)
        y0, y1 = cell_edges(iy)
    except (TypeError, ValueError, IndexError):
        return None
    return (x0, x1, y0, y1)


def robot_goal(config: Mapping[str, Any]) -> np.ndarray | None:
    """``config.robot.goal`` as a (2,) array; None if absent or malformed."""
    goal = config_value(config, "robot.goal")
    try:
        out = np.asarray(goal, dtype=float)
    except (TypeError, ValueError):
        return None
    return out if out.shape == (2,) else None


def ellipse_outline(centre: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """Boundary points (ELLIPSE_POINTS, 2) of ``E(c, Q)``.

    Parameters
    ----------
    centre
        (2,) centre.
    shape
        (2, 2) symmetric positive semi-definite shape matrix.

    Returns
    -------
    numpy.ndarray
        Closed outline.
    """
    values, vectors = np.linalg.eigh(0.5 * (shape + shape.T))
    radii = np.sqrt(np.clip(values, 0.0, None))
    angle = np.linspace(0.0, 2.0 * np.pi, ELLIPSE_POINTS)
    circle = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return centre + (circle * radii) @ vectors.T


ELLIPSOID_COLOURS = ("#56B4E9", "#0072B2", "#CC79A7", "#009E73")
"""Outline and fill colour of ``E_p^1 .. E_p^4`` (distinct hues, colour-blind safe)."""
LABEL_CANDIDATES = 24
"""Points on each ellipse outline where its step number may be written."""


def label_positions(outlines: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Where to write the step number of each ellipse: on its outline, clear of the others.

    The first label goes to the top of its outline; each later one to the point of its outline
    farthest from the labels already placed, so labels of nested ellipses with close centres do
    not overlap.

    Parameters
    ----------
    outlines
        Closed outlines ``(M, 2)`` (:func:`ellipse_outline`), in drawing order.

    Returns
    -------
    list of numpy.ndarray
        One (2,) position per outline.
    """
    placed: list[np.ndarray] = []
    for outline in outlines:
        stride = max(len(outline) // LABEL_CANDIDATES, 1)
        candidates = outline[:-1:stride]
        if not placed:
            best = candidates[int(np.argmax(candidates[:, 1]))]
        else:
            others = np.array(placed)
            gaps = np.linalg.norm(candidates[:, None, :] - others[None, :, :], axis=2).min(axis=1)
            best = candidates[int(np.argmax(gaps))]
        placed.append(np.asarray(best, dtype=float))
    return placed


def snapshot_extent(records: Sequence[LoadedRecord], steps: Sequence[int]) -> tuple[float, float]:
    """Square view (low, high) that shows the human's box and everything Fig. 4 draws.

    Parameters
    ----------
    records
        The records of the panels.
    steps
        The step drawn of each record.

    Returns
    -------
    tuple of float
        The same limits for both axes (the panels keep an equal aspect).
    """
    half = GRID_SPACING / 2
    points = [
        np.array(
            [
                [GRID_CENTRE_MIN - half] * 2,
                [GRID_CENTRE_MIN + (GRID_CELLS - 1) * GRID_SPACING + half] * 2,
            ]
        )
    ]
    for record, step in zip(records, steps, strict=True):
        s = record.steps[step]
        points += [ellipse_outline(e.centre, e.shape) for e in s.ellipsoids.position]
        if s.plan is not None:
            points.append(np.asarray(s.plan.robot_position, dtype=float).reshape(-1, 2))
        points.append(np.vstack([s.robot_position, s.human_position]))
        goal = robot_goal(record.config)
        if goal is not None:
            points.append(np.vstack([goal - GOAL_RADIUS, goal + GOAL_RADIUS]))
    every = np.vstack(points)
    every = every[np.all(np.isfinite(every), axis=1)]
    return (float(every.min()) - VIEW_MARGIN, float(every.max()) + VIEW_MARGIN)


def draw_workspace(ax: Axes, config: Mapping[str, Any]) -> list[str]:
    """The human's box, the obstacle (S1.2), the robot's goal region and the human's goal.

    Parameters
    ----------
    ax
        The axes.
    config
        A record's resolved config (obstacle and robot goal are read from it).

    Returns
    -------
    list of str
        Notes on what could not be drawn.
    """
    notes = []
    half = GRID_SPACING / 2
    low = GRID_CENTRE_MIN - half
    high = GRID_CENTRE_MIN + (GRID_CELLS - 1) * GRID_SPACING + half
    ax.add_patch(
        Rectangle(
            (low, low),
            high - low,
            high - low,
            fill=False,
            ec="0.5",
            lw=1,
            ls="--",
            label="human's box",
        )
    )
    box = obstacle_box(config)
    if box is None:
        notes.append("obstacle not drawn: config.env.obstacle.ix/iy missing")
    else:
        x0, x1, y0, y1 = box
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                color="0.6",
                alpha=0.6,
                label="obstacle (constrains only the human)",
            )
        )
    goal = robot_goal(config)
    if goal is None:
        notes.append("robot goal not drawn: config.robot.goal missing")
    else:
        ax.add_patch(plt.Circle(tuple(goal), GOAL_RADIUS, fill=False, ec="tab:orange", lw=1.2))
        ax.plot(*goal, "*", color="tab:orange", ms=12, label="robot goal (radius 0.1 m)")
    ax.plot(*HUMAN_GOAL, "P", color="k", ms=8, mfc="white", label="human goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return notes


def _draw_snapshot(
    ax: Axes, record: LoadedRecord, step: int, initial_inputs: np.ndarray | None = None
) -> list[str]:
    """Draw one planner's panel; returns notes on what could not be drawn."""
    notes = draw_workspace(ax, record.config)
    s = record.steps[step]
    outlines = [ellipse_outline(ell.centre, ell.shape) for ell in s.ellipsoids.position]
    for t, (ell, outline) in enumerate(zip(s.ellipsoids.position, outlines, strict=True)):
        colour = ELLIPSOID_COLOURS[min(t, len(ELLIPSOID_COLOURS) - 1)]
        ax.fill(outline[:, 0], outline[:, 1], color=colour, alpha=0.12)
        ax.plot(outline[:, 0], outline[:, 1], color=colour, lw=1.3, label=f"$E_p^{t + 1}$")
        ax.plot(*ell.centre, "s", color=colour, ms=3)
    for t, where in enumerate(label_positions(outlines)):
        ax.annotate(
            str(t + 1),
            (float(where[0]), float(where[1])),
            color=ELLIPSOID_COLOURS[min(t, len(ELLIPSOID_COLOURS) - 1)],
            fontsize=FONT_SIZE - 1,
            fontweight="bold",
            ha="center",
            va="center",
            bbox={"boxstyle": "circle,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8},
        )
    if not s.ellipsoids.position:
        notes.append("no ellipsoids recorded at this step")
    if initial_inputs is not None and len(initial_inputs):
        ax.plot(
            initial_inputs[:, 0],
            initial_inputs[:, 1],
            ".",
            color="0.55",
            ms=4,
            label=f"GP inputs $p_H$: initial dataset ({len(initial_inputs)}, robot parked)",
        )
    elif step == 0:
        notes.append("GP inputs of the initial dataset not drawn: these records do not store them")
    earlier = np.array([r.human_position for r in record.steps[:step]]).reshape(-1, 2)
    if earlier.size:
        ax.plot(
            earlier[:, 0],
            earlier[:, 1],
            "x",
            color=GP_COLOUR,
            ms=5,
            label="GP inputs $p_H$ added in this trial (steps 0..i-1)",
        )
    if s.plan is not None:
        path = np.vstack([s.robot_position, s.plan.robot_position])
        ax.plot(
            path[:, 0],
            path[:, 1],
            "-o",
            color=PLAN_COLOUR,
            ms=4,
            lw=1.5,
            label="robot plan $p_R^1..p_R^4$",
        )
    else:
        notes.append("no plan recorded at this step")
    ax.plot(*s.human_position, "o", color="k", ms=8, label="human $p_H$")
    ax.plot(*s.robot_position, "s", color=PLAN_COLOUR, mec="k", ms=8, label="robot $p_R$")
    # The centres of the ellipsoids, drawn as small squares in each one's colour, are named
    # once in the legend (a grey proxy: the colour is the ellipsoid's).
    ax.plot([], [], "s", color="0.45", ms=3, label="centre of each $E_p^t$ (in its colour)")
    ax.set_title(
        f"{planner_label(record.key.planner)}: {PLAN_STATUS_TEXT.get(s.plan_status, s.plan_status)}"
    )
    return notes


#: Fig. 4's panel titles: what the planner did at the step (S6.2), in words.
PLAN_STATUS_TEXT: Mapping[str, str] = {
    "feasible": "feasible plan (executed)",
    "shifted": "no feasible plan: stored plan shifted (S6.2)",
    "stop": "no feasible plan: safety stop, u = 0 (S6.2)",
}


def fig4_snapshot(
    casi_record: LoadedRecord,
    ca_record: LoadedRecord,
    snapshot: Snapshot,
    initial_inputs: np.ndarray | None = None,
) -> tuple[Figure, list[str]]:
    """Fig. 4: one step of CASI and CA side by side.

    Draws the human's box and the obstacle (from the record's config), the four predicted
    human-position ellipsoids stored at that step (one colour per step, numbered on their
    outline), the robot's executed plan, the GP training inputs (the initial dataset's human
    positions when given, and the human positions at the start of the trial's earlier steps),
    the human and robot positions, and the goals. The view is wide enough for every ellipsoid.

    Parameters
    ----------
    casi_record, ca_record
        Records of the same (env, human, trial) for the two planners.
    snapshot
        The step to draw.
    initial_inputs
        (n, 2) human positions of the initial dataset (the same for both planners, S1.5), or
        None when the records do not store them.

    Returns
    -------
    tuple
        The figure and notes on anything that could not be drawn.
    """
    records = (casi_record, ca_record)
    steps = [min(snapshot.step, len(r.steps) - 1) for r in records]
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 6.2), sharex=True, sharey=True)
    notes = []
    for ax, record, step in zip(axes, records, steps, strict=True):
        notes += [
            f"{planner_label(record.key.planner)}: {n}"
            for n in _draw_snapshot(ax, record, step, initial_inputs)
        ]
    low, high = snapshot_extent(records, steps)
    axes[0].set_xlim(low, high)
    axes[0].set_ylim(low, high)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="lower center", ncols=4, frameon=False, bbox_to_anchor=(0.5, 0.0)
    )
    fig.suptitle(
        f"Fig. 4: {snapshot.env}, {human_label(snapshot.human)}, trial {snapshot.trial}, "
        f"step {snapshot.step}: {snapshot.reason}\n"
        "$E_p^t$: predicted human-position ellipsoid t steps ahead (numbered on its outline)",
        fontsize=FONT_SIZE,
    )
    fig.tight_layout(rect=(0, 0.19, 1, 0.96))
    return fig, notes
