"""Safety audit: recomputation, comparison with the records, CLI exit codes (analysis.audit)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from analysis.audit import (
    EXIT_DISAGREEMENT,
    EXIT_INPUT,
    EXIT_OK,
    audit_records,
    events_frame,
    main,
    safety_parameters,
    summary_frame,
)
from analysis.collect import gather
from tests.analysis import synthetic


def test_recomputes_every_planted_collision(sweep: synthetic.Sweep) -> None:
    result = audit_records(gather(sweep.root).ok_records)
    assert result.disagreements == []
    found = {
        ((e.key.env, e.key.human, e.key.planner, e.key.trial), e.step): e for e in result.events
    }
    assert set(found) == set(sweep.omegas)
    for (key, step), omega in sweep.omegas.items():
        event = found[(key, step)]
        assert event.max_impact_potential == pytest.approx(omega)
        assert event.n_substeps == len(synthetic.COLLISION_SUBSTEPS)
        assert event.first_time == pytest.approx(0.40)
        assert event.min_distance == pytest.approx(synthetic.GAP)
        assert event.safe == (omega <= synthetic.OMEGA_JUDGED[key[2]])


def test_counts_at_reference_thresholds_and_containment(sweep: synthetic.Sweep) -> None:
    summary = summary_frame(audit_records(gather(sweep.root).ok_records))
    per = summary.loc[summary["level"] == "planner"].set_index("planner")
    # 6 conditions: trial 2 (0.45) is unsafe at 0.3 for every planner; UNSAFE_KEY adds one 0.7
    assert per.loc["ca", "n_unsafe_at_03"] == 6
    assert per.loc["ca", "n_unsafe_at_06"] == 0
    assert per.loc["casi_06", "n_unsafe_at_03"] == 7
    assert per.loc["casi_06", "n_unsafe_at_06"] == 1
    assert per.loc["casi_06", "n_unsafe"] == 1  # judged at its own 0.6
    assert per.loc["casi_03", "n_unsafe"] == 6
    total = summary.iloc[-1]
    assert total["level"] == "total"
    assert total["n_collisions"] == len(sweep.omegas)
    record = gather(sweep.root).ok_records
    flags = [s.contained_position for r in record for s in r.steps]
    assert total["containment_position_rate"] == pytest.approx(np.mean(flags))


def test_listing_threshold_override(sweep: synthetic.Sweep) -> None:
    result = audit_records(gather(sweep.root).ok_records, omega_max=0.1)
    frame = events_frame(result)
    assert (frame["verdict"] == "unsafe").all()
    assert result.disagreements == []  # the comparison keeps each record's own threshold


def test_cli_consistent_sweep(sweep: synthetic.Sweep, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    assert main([str(sweep.root), "--out", str(out)]) == EXIT_OK
    collisions = pd.read_csv(out / "audit_collisions.csv")
    assert len(collisions) == len(sweep.omegas)
    assert {
        "env",
        "human",
        "planner",
        "trial",
        "step",
        "first_time",
        "min_distance",
        "max_relative_speed",
        "max_impact_potential",
        "threshold",
        "verdict",
    } <= set(collisions.columns)
    assert (out / "audit_summary.csv").stat().st_size > 0
    assert main([str(sweep.root), "--out", str(out), "--fail-on-unsafe"]) == EXIT_DISAGREEMENT


def _edit(path: Path, change: Callable[[dict[str, Any]], object]) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (
            lambda d: d["summary"].update(n_unsafe_collisions=0, n_safe_collisions=2),
            "summary.n_unsafe_collisions",
        ),
        (lambda d: d["summary"].update(n_collisions=5), "summary.n_collisions"),
        (lambda d: d["steps"][5]["collision"].update(safe=True), "collision.safe"),
        (
            lambda d: d["steps"][5]["collision"].update(max_impact_potential=0.2),
            "collision.max_impact_potential",
        ),
        (
            lambda d: d["steps"][6].update(collision=None) or d["steps"][5].update(collision=None),
            "collision",
        ),
    ],
)
def test_tampered_record_is_an_error(
    sweep: synthetic.Sweep,
    tmp_path: Path,
    change: Callable[[dict[str, Any]], object],
    field: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = synthetic.trial_dir(sweep.root, ("env1", "indep", "ca", 2)) / "record.json"
    _edit(path, change)
    assert main([str(sweep.root), "--out", str(tmp_path / "rep")]) == EXIT_DISAGREEMENT
    err = capsys.readouterr().err
    assert str(path) in err
    assert field in err
    table = pd.read_csv(tmp_path / "rep" / "audit_disagreements.csv")
    assert field in set(table["field"])


def test_tampered_trajectory_is_an_error(
    sweep: synthetic.Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    directory = synthetic.trial_dir(sweep.root, ("env2", "indep", "ca", 0))
    with np.load(directory / "trajectory.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["robot_position"][7, 50] = arrays["human_position"][7, 50]  # an unrecorded collision
    np.savez(directory / "trajectory.npz", **arrays)
    assert main([str(sweep.root), "--out", str(tmp_path / "rep")]) == EXIT_DISAGREEMENT
    assert "step 7 collision" in capsys.readouterr().err
    (directory / "trajectory.npz").unlink()
    assert main([str(sweep.root), "--out", str(tmp_path / "rep")]) == EXIT_DISAGREEMENT
    assert "trajectory.npz" in capsys.readouterr().err


def test_empty_directory_exit_code(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path)]) == EXIT_INPUT
    assert "is empty" in capsys.readouterr().err


def test_safety_parameters_from_config() -> None:
    params = safety_parameters(
        {"safety": {"collision_distance": 0.1, "restitution": 0.5}, "human": {"mass": 1.0}}
    )
    assert params.collision_distance == 0.1
    assert params.sources["robot_mass"].startswith("default")
    assert params.sources["human_mass"] == "config.human.mass"
    # Omega = (e + 1) v / (1/mR + 1/mH) = 1.5 * 2 / 2
    assert float(params.impact_potential(np.array(2.0))) == pytest.approx(1.5)
    assert float(safety_parameters({}).impact_potential(np.array(1.5))) == pytest.approx(1.0)
