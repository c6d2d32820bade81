"""How the simulated human moved, measured from the records (S2.3, S2.4): a physical check.

The human plans each second with its QP (S2.3) and the pymunk world executes the plan with
Brownian position noise (S2.4). Where the plan and the world agree, the realised 1-s displacement
``d`` is the planned one ``d_plan`` plus noise of standard deviation ``sigma`` per axis
(``world.noise_sigma`` over one step). Three measures follow, per trial step:

* **rebound**: ``d`` points against ``d_plan`` by more than the noise explains,
  ``d . d_plan / |d_plan| < -REBOUND_SIGMAS sigma``: the human went backwards. With pure noise
  this happens in about 0.1% of the steps or fewer; a human whose plan runs into a wall and whose
  remaining controls then throw it back does it far more often;
* **short**: the step fell short of its plan by as much, ``(d - d_plan) . d_plan / |d_plan|
  < -REBOUND_SIGMAS sigma`` (a blocked plan, whether or not it rebounded);
* **static contact**: the human touched a wall or the obstacle during the step (a pymunk
  contact, a stopped crossing or a projection of a noise jump out of the shape).

The residual ``d - d_plan`` is also summarised by its standard deviation per axis, separately for
steps that start near a static shape (clearance below :data:`NEAR_CLEARANCE`) and in open space:
in open space it is the noise alone.

A step's realised displacement is the next step's start minus its own, so a trial's last step
has none; records written before the fields were added (``human_plan_displacement``,
``static_substeps``, ``gp.initial_outputs``) give empty counts here, never a guessed value.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from analysis.records import LoadedRecord
from analysis.tables import human_label, order_envs, order_humans, order_planners

REBOUND_SIGMAS = 3.0
"""How many noise standard deviations a step must go against its plan to count as a rebound."""
NEAR_CLEARANCE = 0.05
"""Clearance (m) from a wall or the obstacle below which a step starts "near" a static shape:
about the noise's 1-s standard deviation, so the noise alone can carry the human into it."""

#: Columns of ``human_motion.csv``, one row per (env, behaviour, planner).
COLUMNS = (
    "env",
    "human",
    "planner",
    "n_trials",
    "n_steps",
    "n_rebound",
    "rebound_share",
    "n_short",
    "short_share",
    "n_static_contact",
    "static_contact_share",
    "n_near",
    "residual_std_x_near",
    "residual_std_y_near",
    "n_open",
    "residual_std_x_open",
    "residual_std_y_open",
    "dataset_std_dx",
    "dataset_std_dy",
)


def _grid(config: Mapping[str, Any]) -> tuple[float, float, float]:
    """(first centre, last centre, spacing) of the cell grid in ``config.world.grid`` (S1.1)."""
    grid = config["world"]["grid"]
    first, last, n = float(grid["first_centre"]), float(grid["last_centre"]), grid["n_cells"]
    return first, last, (last - first) / (int(n) - 1)


def obstacle_area(config: Mapping[str, Any]) -> tuple[float, float, float, float]:
    """The obstacle's area (x0, x1, y0, y1) in m from a record's resolved config: the outer
    edges of its cells ``env.obstacle.{ix, iy}`` on the grid of ``world.grid`` (S1.1, S1.2).

    Raises
    ------
    KeyError, TypeError
        If the config lacks the grid or the obstacle.
    """
    first, _, spacing = _grid(config)
    half = spacing / 2.0
    ix, iy = config["env"]["obstacle"]["ix"], config["env"]["obstacle"]["iy"]
    return (
        first + ix[0] * spacing - half,
        first + ix[1] * spacing + half,
        first + iy[0] * spacing - half,
        first + iy[1] * spacing + half,
    )


@dataclass(frozen=True)
class Geometry:
    """The static world of a record (S1.1, S1.2), from its config: walls, obstacle, radius."""

    low: float
    high: float
    obstacle: tuple[float, float, float, float]
    radius: float
    sigma: float
    """Noise standard deviation per axis over one environment step, in m."""

    @classmethod
    def of(cls, config: Mapping[str, Any]) -> Geometry:
        """Read it from a record's resolved config (``env``, ``world``)."""
        world = config["world"]
        first, last, spacing = _grid(config)
        half = spacing / 2.0
        duration = float(world["substep"]) * int(world["substeps_per_step"])
        return cls(
            low=first - half,
            high=last + half,
            obstacle=obstacle_area(config),
            radius=float(world["human_radius"]),
            sigma=float(world["noise_sigma"]) * math.sqrt(duration),
        )

    def clearance(self, positions: np.ndarray) -> np.ndarray:
        """Distance of the human's circle from the nearest wall or the obstacle, shape (n,)."""
        x, y = positions[:, 0], positions[:, 1]
        walls = np.minimum.reduce([x - self.low, self.high - x, y - self.low, self.high - y])
        x0, x1, y0, y1 = self.obstacle
        dx = np.maximum.reduce([x0 - x, np.zeros_like(x), x - x1])
        dy = np.maximum.reduce([y0 - y, np.zeros_like(y), y - y1])
        return np.minimum(walls, np.hypot(dx, dy)) - self.radius


@dataclass(frozen=True)
class TrialMotion:
    """The per-step measures of one trial (steps with a realised displacement and a plan)."""

    rebound: np.ndarray
    short: np.ndarray
    static_contact: np.ndarray
    near: np.ndarray
    residual: np.ndarray
    """``d - d_plan``, shape (n, 2)."""
    dataset_std: np.ndarray | None
    """Standard deviation of the initial dataset's 1-s displacements per axis, or None."""


def trial_motion(record: LoadedRecord) -> TrialMotion:
    """The measures of one ok record (see the module notes)."""
    steps = [s for s in record.steps if s.human_plan_displacement is not None]
    by_index = {s.i: s for s in record.steps}
    rows = [(s, by_index[s.i + 1]) for s in steps if s.i + 1 in by_index]
    gp = record.gp
    outputs = None if gp is None else gp.initial_outputs
    dataset_std = None if outputs is None else np.std(np.asarray(outputs, float), axis=0)
    if not rows:  # a record from before the fields (its config may not even hold a world)
        empty = np.zeros(0, dtype=bool)
        return TrialMotion(empty, empty, empty, empty, np.zeros((0, 2)), dataset_std)
    geometry = Geometry.of(record.config)
    starts = np.array([s.human_position for s, _ in rows], dtype=float).reshape(-1, 2)
    realised = np.array(
        [n.human_position - s.human_position for s, n in rows], dtype=float
    ).reshape(-1, 2)
    planned = np.array([s.human_plan_displacement for s, _ in rows], dtype=float).reshape(-1, 2)
    length = np.linalg.norm(planned, axis=1)
    direction = np.divide(
        planned, length[:, None], out=np.zeros_like(planned), where=length[:, None] > 0
    )
    residual = realised - planned
    limit = -REBOUND_SIGMAS * geometry.sigma
    along = np.einsum("ij,ij->i", realised, direction)
    shortfall = np.einsum("ij,ij->i", residual, direction)
    moving = length > 0
    return TrialMotion(
        rebound=moving & (along < limit),
        short=moving & (shortfall < limit),
        static_contact=np.array([(s.static_substeps or 0) > 0 for s, _ in rows], dtype=bool),
        near=geometry.clearance(starts) < NEAR_CLEARANCE,
        residual=residual,
        dataset_std=dataset_std,
    )


def _std(values: np.ndarray) -> float:
    return float(np.std(values)) if values.size > 1 else math.nan


def _row(cell: tuple[str, str, str], motions: list[TrialMotion]) -> dict[str, Any]:
    rebound = np.concatenate([m.rebound for m in motions])
    short = np.concatenate([m.short for m in motions])
    contact = np.concatenate([m.static_contact for m in motions])
    near = np.concatenate([m.near for m in motions])
    residual = np.concatenate([m.residual for m in motions]).reshape(-1, 2)
    datasets = [m.dataset_std for m in motions if m.dataset_std is not None]
    dataset = np.mean(datasets, axis=0) if datasets else np.full(2, math.nan)
    n = int(rebound.size)

    def share(k: int) -> float:
        return k / n if n else math.nan

    return {
        "env": cell[0],
        "human": cell[1],
        "planner": cell[2],
        "n_trials": len(motions),
        "n_steps": n,
        "n_rebound": int(rebound.sum()),
        "rebound_share": share(int(rebound.sum())),
        "n_short": int(short.sum()),
        "short_share": share(int(short.sum())),
        "n_static_contact": int(contact.sum()),
        "static_contact_share": share(int(contact.sum())),
        "n_near": int(near.sum()),
        "residual_std_x_near": _std(residual[near, 0]),
        "residual_std_y_near": _std(residual[near, 1]),
        "n_open": int((~near).sum()),
        "residual_std_x_open": _std(residual[~near, 0]),
        "residual_std_y_open": _std(residual[~near, 1]),
        "dataset_std_dx": float(dataset[0]),
        "dataset_std_dy": float(dataset[1]),
    }


Cells = dict[tuple[str, str, str], list[TrialMotion]]


def cell_motions(ok_records: Iterable[LoadedRecord]) -> Cells:
    """The measures of every ok record, by (env, behaviour, planner), in the tables' order."""
    cells: Cells = {}
    for record in ok_records:
        key = record.key
        cells.setdefault((key.env, key.human, key.planner), []).append(trial_motion(record))
    envs = order_envs({c[0] for c in cells})
    humans = order_humans({c[1] for c in cells})
    planners = order_planners({c[2] for c in cells})
    ordered = sorted(
        cells, key=lambda c: (envs.index(c[0]), humans.index(c[1]), planners.index(c[2]))
    )
    return {c: cells[c] for c in ordered}


def motion_frame(cells: Cells) -> pd.DataFrame:
    """``human_motion.csv``: one row per (env, behaviour, planner) (:data:`COLUMNS`)."""
    return pd.DataFrame([_row(c, m) for c, m in cells.items()], columns=list(COLUMNS))


def _pct(value: float) -> str:
    return "" if not math.isfinite(value) else f"{100 * value:.2f}%"


def _m(value: float) -> str:
    return "" if not math.isfinite(value) else f"{value:.3f}"


def motion_section(cells: Cells) -> list[str]:
    """The REPORT.md section: rebounds, contacts and displacement statistics per behaviour."""
    lines = [
        "## The simulated human's motion",
        "",
        "A physical check of the world (S2.3, S2.4), from the records: a *rebound* is a step "
        "whose realised 1-s displacement points against the human's planned one by more than "
        f"{REBOUND_SIGMAS:g} noise standard deviations; *short*, one that fell as far short of "
        "its plan; *static contact*, one in which the human touched a wall or the obstacle. "
        "The residual (realised minus planned displacement) is the noise alone in open space; "
        f"*near* steps start within {NEAR_CLEARANCE:g} m of a static shape. The initial "
        "datasets' spread is the standard deviation of their 1-s displacements per trial, "
        "averaged over the trials.",
        "",
    ]
    groups: dict[str, list[TrialMotion]] = {}
    for (_, human, _), motions in cells.items():
        groups.setdefault(human, []).extend(motions)
    rows = [_row(("all", h, "all"), m) for h, m in groups.items()]
    if not rows or sum(r["n_steps"] for r in rows) == 0:
        return [*lines, "No step of these records holds the human's plan.", ""]
    everything = _row(("all", "all", "all"), [m for ms in groups.values() for m in ms])
    lines += [
        "| Behaviour | steps | rebound | short | static contact | residual std x / y, near "
        "| residual std x / y, open | dataset std dx / dy |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in [*rows, everything]:
        name = "all" if r["human"] == "all" else human_label(str(r["human"]))
        lines.append(
            f"| {name} | {r['n_steps']} | {_pct(r['rebound_share'])} | "
            f"{_pct(r['short_share'])} | {_pct(r['static_contact_share'])} | "
            f"{_m(r['residual_std_x_near'])} / {_m(r['residual_std_y_near'])} m "
            f"({r['n_near']}) | {_m(r['residual_std_x_open'])} / "
            f"{_m(r['residual_std_y_open'])} m ({r['n_open']}) | "
            f"{_m(r['dataset_std_dx'])} / {_m(r['dataset_std_dy'])} m |"
        )
    lines += ["", "Per condition: [human_motion.csv](human_motion.csv).", ""]
    return lines
