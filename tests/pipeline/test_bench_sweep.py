"""make bench-sweep's check that the results did not change: exact, per column, named."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from typing import Any

import records
from pipeline.campaign.record import execute
from pipeline.settings.config import TrialSettings
from pipeline.tools.bench_sweep import COMMITTED_TRIALS, RESULT_COLUMNS, _result_row, compare

INTEGER = {"seed", "n_itr", "n_collisions", "n_safe_collisions", "n_unsafe_collisions", "trial"}
TEXT = {"env", "human", "planner", "status"}


def _typed(row: dict[str, str]) -> dict[str, Any]:
    """A trials.csv row as a record's values would be (ints, bools, floats)."""
    out: dict[str, Any] = {}
    for column in ("env", "human", "planner", "trial", *RESULT_COLUMNS):
        text = row[column]
        if column in TEXT:
            out[column] = text
        elif column == "reached_goal":
            out[column] = text == "True"
        elif column in INTEGER:
            out[column] = int(float(text)) if column != "seed" else int(text)
        else:
            out[column] = float(text) if text else math.nan
    return out


def _rows(n: int) -> list[dict[str, Any]]:
    with COMMITTED_TRIALS.open(newline="") as handle:
        return [_typed(r) for _, r in zip(range(n), csv.DictReader(handle), strict=False)]


def test_the_committed_trials_equal_themselves() -> None:
    lines = compare(_rows(20), COMMITTED_TRIALS)
    assert lines == [lines[0]] and " 20 of 20 trials identical" in lines[0]


def test_a_changed_value_is_named() -> None:
    rows = _rows(6)
    rows[2]["n_itr"] += 1
    rows[3]["min_distance"] *= 1 + 1e-10  # the 12th digit, the last that trials.csv holds
    rows[4]["seed"] += 1  # 64-bit seeds are compared exactly, not as floats
    rows[5]["iterations_mean"] += 0.5  # the solves' IPOPT iterations (analysis.collect)
    lines = compare(rows, COMMITTED_TRIALS)
    assert " 2 of 6 trials identical" in lines[0]
    assert "n_itr" in lines[1] and "min_distance" in lines[2] and "seed" in lines[3]
    assert "iterations_mean" in lines[4]


def test_a_results_folder_is_a_reference_too(settings_for: Callable[..., TrialSettings]) -> None:
    settings = settings_for("loop.max_steps=1", "trial=3")
    execute(settings)
    (path,) = records.record_paths(settings.results_dir)
    rows = [_result_row(records.read_record(path))]
    lines = compare(rows, settings.results_dir)
    assert lines == [lines[0]] and " 1 of 1 trials identical" in lines[0]
    rows[0]["feasible_share"] = 0.5 if rows[0]["feasible_share"] != 0.5 else 0.25
    assert " 0 of 1 trials identical" in compare(rows, settings.results_dir)[0]
    # Against records, floats are compared to the last bit.
    rows = [_result_row(records.read_record(path))]
    rows[0]["min_distance"] = math.nextafter(rows[0]["min_distance"], math.inf)
    assert " 0 of 1 trials identical" in compare(rows, settings.results_dir)[0]
