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
from analysis.records import GridKey, TrialRecord, config_value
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
    """Save ``fig`` as ``stem.png`` and ``stem.pdf`` and close it.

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
    for path in paths:
        fig.savefig(path, dpi=DPI, bbox_inches="tight")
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
    ok = trials.loc[trials["status"] == "ok"]
    counts: list[int] = []
    fig, (ax_pool, ax_cond) = plt.subplots(
        1, 2, figsize=(11.0, 4.2), gridspec_kw={"width_ratios": [1, 3.6]}
    )
    for index, planner in enumerate(planners):
        mean, se, n = mean_and_se(ok.loc[ok["planner"] == planner, "n_itr"].to_numpy(dtype=float))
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
    ax_pool.set_ylabel("#Itr (mean ± s.e.)")
    ax_pool.set_title("Pooled over conditions")
    width = 0.8 / max(len(planners), 1)
    for index, planner in enumerate(planners):
        means, ses = [], []
        for env, human in conditions:
            sel = ok.loc[(ok["planner"] == planner) & (ok["env"] == env) & (ok["human"] == human)]
            mean, se, _ = mean_and_se(sel["n_itr"].to_numpy(dtype=float))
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
    fig.suptitle("Fig. 6: iterations to reach the goal (#Itr)")
    fig.text(0.5, -0.02, note, ha="center", va="top", fontsize=FONT_SIZE - 2, wrap=True)
    fig.tight_layout()
    return fig


def _env_boundaries(conditions: Sequence[tuple[str, str]]) -> list[float]:
    return [i - 0.5 for i in range(1, len(conditions)) if conditions[i][0] != conditions[i - 1][0]]


SHORT_HUMAN_LABELS: Mapping[str, str] = {"indep": "Indep", "to_robot": "To", "away_robot": "Away"}
"""Tick labels of the behaviours (H-Indep-R, H-To-R, H-Away-R) under each env."""
ENV_LABEL_Y = -0.075
"""Axes-fraction height of the env names below the behaviour tick labels."""


def _condition_axis(ax: Axes, conditions: Sequence[tuple[str, str]]) -> None:
    """Behaviour tick labels, env names centred under their group, env separators."""
    ax.set_xticks(
        range(len(conditions)),
        [SHORT_HUMAN_LABELS.get(h, h) for _, h in conditions],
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
    ax.set_xlabel(
        "behaviour (Indep = H-Indep-R, To = H-To-R, Away = H-Away-R) and env", labelpad=28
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
            pos = c_index + (index - (len(planners) - 1) / 2) * width
            if values.size:
                data.append(values)
                positions.append(pos)
                jitter = rng.uniform(-width / 4, width / 4, size=values.size)
                marker = MARKERS[index % len(MARKERS)]
                ax.plot(pos + jitter, values, marker, color=colour, ms=2.5, alpha=0.6)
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
    _condition_axis(ax, conditions)
    ax.set_ylabel("#Itr per trial")
    ax.set_ylim(bottom=0)
    ax.legend(
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncols=len(planners),
        frameon=False,
        borderaxespad=0.1,
    )
    ax.set_title("#Itr per trial: box = quartiles, whiskers = 1.5 IQR, dots = trials", loc="left")
    fig.text(0.5, -0.02, note, ha="center", va="top", fontsize=FONT_SIZE - 2, wrap=True)
    fig.tight_layout()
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


def _intrusion(record: TrialRecord, step: int) -> float:
    """Smallest ``(pR^t - c^t)^T Q^-1 (pR^t - c^t)`` of a feasible plan (< 1: it enters E_p^t)."""
    s = record.steps[step]
    if s.plan is None or s.plan_status != "feasible":
        return float("inf")
    return min(
        (
            ell.normalised_distance(point)
            for ell, point in zip(s.position_ellipsoids, s.plan.robot_position, strict=False)
        ),
        default=float("inf"),
    )


def _enters_ellipsoid(record: TrialRecord, step: int) -> bool:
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
        other = GridKey(key.env, key.human, ca, key.trial)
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
            return Snapshot(env, human, trial, chosen, casi, ca, f"requested step {step}")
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
                f"step 0 (same state for both planners) where the {planner_label(casi)} plan "
                "goes deepest into a predicted ellipsoid",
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
                    f"first step where the {planner_label(casi)} plan enters a predicted ellipsoid",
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
        f"no {planner_label(casi)} plan enters a predicted ellipsoid: step 0",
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


def _draw_snapshot(ax: Axes, record: TrialRecord, step: int) -> list[str]:
    """Draw one planner's panel; returns notes on what could not be drawn."""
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
    box = obstacle_box(record.config)
    if box is None:
        notes.append("obstacle not drawn: config.env.obstacle.ix/iy missing")
    else:
        x0, x1, y0, y1 = box
        ax.add_patch(
            Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.6", alpha=0.6, label="obstacle")
        )
    s = record.steps[step]
    for t, ell in enumerate(s.position_ellipsoids):
        outline = ellipse_outline(ell.centre, ell.shape)
        ax.fill(outline[:, 0], outline[:, 1], color=ELLIPSOID_COLOUR, alpha=0.10 + 0.05 * t)
        ax.plot(
            outline[:, 0],
            outline[:, 1],
            color=ELLIPSOID_COLOUR,
            lw=1,
            label="predicted human position $E_p^t$, t=1..4" if t == 0 else None,
        )
        ax.annotate(
            str(t + 1),
            (float(ell.centre[0]), float(ell.centre[1])),
            color=ELLIPSOID_COLOUR,
            fontsize=FONT_SIZE - 2,
            ha="center",
            va="center",
        )
    if not s.position_ellipsoids:
        notes.append("no ellipsoids recorded at this step")
    earlier = np.array([r.human_position for r in record.steps[:step]]).reshape(-1, 2)
    if earlier.size:
        ax.plot(
            earlier[:, 0],
            earlier[:, 1],
            "x",
            color=GP_COLOUR,
            ms=5,
            label="GP inputs added in this trial ($p_H$ of steps 0..i-1)",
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
    goal = robot_goal(record.config)
    if goal is None:
        notes.append("robot goal not drawn: config.robot.goal missing")
    else:
        ax.add_patch(plt.Circle(tuple(goal), GOAL_RADIUS, fill=False, ec="tab:orange", lw=1.2))
        ax.plot(*goal, "*", color="tab:orange", ms=12, label="robot goal (radius 0.1 m)")
    ax.plot(*HUMAN_GOAL, "P", color="k", ms=8, mfc="white", label="human goal")
    ax.set_xlim(low - VIEW_MARGIN, high + VIEW_MARGIN)
    ax.set_ylim(low - VIEW_MARGIN, high + VIEW_MARGIN)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    status = s.plan_status
    ax.set_title(f"{planner_label(record.key.planner)}: step {step} (plan {status})")
    return notes


def fig4_snapshot(
    casi_record: TrialRecord, ca_record: TrialRecord, snapshot: Snapshot
) -> tuple[Figure, list[str]]:
    """Fig. 4: one step of CASI and CA side by side.

    Draws the human's box and the obstacle (from the record's config), the four predicted
    human-position ellipsoids stored at that step, the robot's executed plan, the human
    positions at the start of the earlier steps of this trial (the GP inputs added during the
    trial; the 45 initial-dataset inputs are not stored in the record and are not drawn), the
    human and robot positions, and the goals.

    Parameters
    ----------
    casi_record, ca_record
        Records of the same (env, human, trial) for the two planners.
    snapshot
        The step to draw.

    Returns
    -------
    tuple
        The figure and notes on anything that could not be drawn.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 5.6), sharex=True, sharey=True)
    notes = []
    for ax, record in zip(axes, (casi_record, ca_record), strict=True):
        step = min(snapshot.step, len(record.steps) - 1)
        notes += [
            f"{planner_label(record.key.planner)}: {n}" for n in _draw_snapshot(ax, record, step)
        ]
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="lower center", ncols=3, frameon=False, bbox_to_anchor=(0.5, 0.0)
    )
    fig.suptitle(
        f"Fig. 4: {snapshot.env}, {human_label(snapshot.human)}, trial {snapshot.trial}, "
        f"step {snapshot.step} ({snapshot.reason})",
        fontsize=FONT_SIZE,
    )
    fig.tight_layout(rect=(0, 0.16, 1, 0.96))
    return fig, notes
