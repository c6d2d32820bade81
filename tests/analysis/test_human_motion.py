"""The human-motion check of the report (analysis.human_motion): rebounds, shortfalls, contacts,
clearance, and the section's handling of records without the fields."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from analysis.compact import read_condition_file
from analysis.human_motion import (
    NEAR_CLEARANCE,
    Geometry,
    cell_motions,
    motion_frame,
    motion_section,
    trial_motion,
)
from analysis.records import LoadedRecord
from analysis.tables import order_planners

RECORDS = Path(__file__).resolve().parents[2] / "results" / "paper" / "records"


@pytest.fixture(scope="module")
def record() -> LoadedRecord:
    """A real ok record (env1, H-Indep-R, CA, trial 0) from the committed compact records."""
    loaded = read_condition_file(RECORDS / "env1" / "indep" / "ca.jsonl.gz", RECORDS)
    return next(r for r in loaded if r.key.trial == 0 and r.ok)


def _planted(record: LoadedRecord, sigma: float) -> LoadedRecord:
    """Every step planned to walk 0.1 m up; realised: step 1 goes 0.2 m down (a rebound), step 2
    stands still (short by 0.1 m: short only if 0.1 > 3 sigma), the others walk the plan."""
    steps = list(record.steps)
    position = np.array([0.3, 0.0])
    realised = {1: np.array([0.0, -0.2]), 2: np.zeros(2)}
    planted = []
    for step in steps:
        planted.append(
            dataclasses.replace(
                step,
                human_position=position.copy(),
                human_plan_displacement=np.array([0.0, 0.1]),
                static_substeps=3 if step.i == 1 else 0,
            )
        )
        position = position + realised.get(step.i, np.array([0.0, 0.1]))
    config = {**record.config, "world": {**record.config["world"], "noise_sigma": sigma}}
    return dataclasses.replace(record, steps=tuple(planted), config=config)


def test_a_step_thrown_back_is_a_rebound_and_a_stopped_step_is_short(
    record: LoadedRecord,
) -> None:
    motion = trial_motion(_planted(record, sigma=0.02))  # 3 sigma = 0.06 m
    n = len(record.steps) - 1  # the last step has no realised displacement
    assert motion.rebound.shape == (n,)
    assert np.flatnonzero(motion.rebound).tolist() == [1]
    assert np.flatnonzero(motion.short).tolist() == [1, 2]
    assert np.flatnonzero(motion.static_contact).tolist() == [1]
    np.testing.assert_allclose(motion.residual[1], [0.0, -0.3])
    # With a noise that explains 0.1 m (3 sigma = 0.15), only the 0.3-m rebound stands out.
    wide = trial_motion(_planted(record, sigma=0.05))
    assert np.flatnonzero(wide.rebound).tolist() == [1]
    assert np.flatnonzero(wide.short).tolist() == [1]


def test_clearance_from_walls_and_obstacle() -> None:
    config = {
        "world": {
            "grid": {"n_cells": 15, "first_centre": -0.1, "last_centre": 0.6},
            "human_radius": 0.01,
            "noise_sigma": 0.05,
            "substep": 0.01,
            "substeps_per_step": 100,
        },
        "env": {
            "obstacle": {"ix": [2, 11], "iy": [6, 9]}
        },  # env1: [-0.025, 0.475] x [0.175, 0.375]
    }
    geometry = Geometry.of(config)
    assert geometry.low == pytest.approx(-0.125) and geometry.high == pytest.approx(0.625)
    assert geometry.obstacle == pytest.approx((-0.025, 0.475, 0.175, 0.375))
    assert geometry.sigma == pytest.approx(0.05)
    points = np.array([[0.3, 0.0], [0.3, 0.6], [0.5, 0.4], [0.25, 0.1]])
    expected = [0.115, 0.015, math.hypot(0.025, 0.025) - 0.01, 0.065]
    np.testing.assert_allclose(geometry.clearance(points), expected, atol=1e-12)
    assert (geometry.clearance(points) < NEAR_CLEARANCE).tolist() == [False, True, True, False]


def test_records_without_the_fields_give_empty_counts_not_guesses(record: LoadedRecord) -> None:
    """A record written before the fields (and without a world in its config): nothing is
    counted, and the section says so."""
    assert record.gp is not None
    old = dataclasses.replace(
        record,
        steps=tuple(
            dataclasses.replace(s, human_plan_displacement=None, static_substeps=None)
            for s in record.steps
        ),
        gp=dataclasses.replace(record.gp, initial_outputs=None),
        config={k: v for k, v in record.config.items() if k != "world"},
    )
    cells = cell_motions([old])
    frame = motion_frame(cells)
    assert frame.loc[0, "n_steps"] == 0 and math.isnan(frame.loc[0, "rebound_share"])
    assert math.isnan(frame.loc[0, "dataset_std_dy"])
    assert "No step of these records holds the human's plan." in motion_section(cells)


def test_section_pools_per_behaviour(record: LoadedRecord) -> None:
    planted = _planted(record, sigma=0.02)
    other = dataclasses.replace(planted, key=dataclasses.replace(planted.key, planner="casi_06"))
    cells = cell_motions([planted, other])
    frame = motion_frame(cells)
    assert frame["planner"].tolist() == order_planners(["ca", "casi_06"])  # the tables' order
    assert frame["n_rebound"].tolist() == [1, 1]
    lines = motion_section(cells)
    n = 2 * (len(record.steps) - 1)
    row = next(line for line in lines if line.startswith("| H-Indep-R |"))
    assert row.startswith(f"| H-Indep-R | {n} | {100 * 2 / n:.2f}% |")


def test_the_committed_grid_meets_the_physical_targets() -> None:
    """Issue 19's targets, on the committed corrected grid's report (which make test checks
    against its records): rebounds under 1% of the steps, env2 H-Away-R's initial datasets'
    1-s y spread at most 0.08 m, and the residual in open space the noise's (0.05 m)."""
    import pandas as pd

    frame = pd.read_csv(RECORDS.parent / "report" / "human_motion.csv")
    assert frame["n_steps"].sum() > 10000
    assert frame["n_rebound"].sum() / frame["n_steps"].sum() < 0.01
    away = frame[(frame["env"] == "env2") & (frame["human"] == "away_robot")]
    assert (away["dataset_std_dy"] <= 0.08).all()
    open_space = frame["residual_std_y_open"].to_numpy()
    assert np.all(np.abs(open_space - 0.05) < 0.01)
