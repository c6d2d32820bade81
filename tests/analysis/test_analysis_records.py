"""Loading and validating records (analysis.records)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from analysis.records import (
    Ellipsoid,
    GridKey,
    RecordError,
    load_manifest,
    load_record,
    load_records,
    load_trajectory,
    parse_record,
)
from tests.analysis import synthetic

KEY = ("env1", "indep", "casi_06", 1)


def test_parse_valid_record() -> None:
    data, _ = synthetic.make_trial(KEY)
    record = parse_record(data, Path("x/record.json"))
    assert record.key == GridKey(*KEY)
    assert record.ok
    assert record.summary is not None
    assert record.summary.n_itr == synthetic.n_itr(*KEY) == len(record.steps)
    assert record.steps[3].collision is not None
    assert record.steps[3].collision.safe
    assert record.omega_max_judged == pytest.approx(0.6)
    assert len(record.steps[0].position_ellipsoids) == 4
    assert record.trajectory_path == Path("x/trajectory.npz")


def test_failed_record_has_no_summary() -> None:
    record = parse_record(synthetic.failed_record(KEY), Path("r.json"))
    assert not record.ok
    assert record.error is not None
    assert record.error.type == "RuntimeError"


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda d: d.pop("summary"), "'summary' is missing"),
        (lambda d: d["summary"].pop("n_itr"), "'summary.n_itr' is missing"),
        (lambda d: d["key"].update(trial="3"), "'key.trial' must be an integer"),
        (lambda d: d["steps"][2].pop("contained_position"), "'steps[2].contained_position'"),
        (lambda d: d.update(schema_version=2), "'schema_version' is 2"),
        (lambda d: d.update(status="done"), "'status' must be one of"),
        (lambda d: d["steps"][0]["plan"].update(robot_position=[[0, 0]]), "must have shape (4, 2)"),
    ],
)
def test_invalid_record_messages_name_the_key(
    mutate: Callable[[dict[str, Any]], object], expected: str
) -> None:
    data, _ = synthetic.make_trial(KEY)
    mutate(data)
    with pytest.raises(RecordError) as info:
        parse_record(data, Path("some/record.json"))
    assert expected in str(info.value)
    assert "some/record.json" in str(info.value)


def test_invalid_json_names_file(tmp_path: Path) -> None:
    path = tmp_path / "record.json"
    path.write_text("{not json", encoding="utf-8")
    with pytest.raises(RecordError, match="is not valid JSON") as info:
        load_record(path)
    assert str(path) in str(info.value)


def test_load_records_collects_problems(tmp_path: Path) -> None:
    synthetic.write_trial(tmp_path, KEY)
    bad = tmp_path / "env1" / "indep" / "ca" / "trial_00"
    bad.mkdir(parents=True)
    (bad / "record.json").write_text("[]", encoding="utf-8")
    loaded = load_records(tmp_path)
    assert len(loaded.records) == 1
    assert [p.path for p in loaded.problems] == [bad / "record.json"]
    assert "must be an object" in loaded.problems[0].message


def test_trajectory_roundtrip_and_validation(tmp_path: Path) -> None:
    path = synthetic.write_trial(tmp_path, KEY)
    traj = load_trajectory(path.parent / "trajectory.npz")
    assert traj.human_position.shape == (synthetic.n_itr(*KEY), synthetic.SUBSTEPS + 1, 2)
    np.savez(tmp_path / "bad.npz", human_position=np.zeros((2, 3)))
    with pytest.raises(RecordError, match="missing arrays"):
        load_trajectory(tmp_path / "bad.npz")
    with pytest.raises(RecordError, match="is missing"):
        load_trajectory(tmp_path / "absent.npz")


def test_manifest(tmp_path: Path) -> None:
    assert load_manifest(tmp_path) is None
    synthetic.write_sweep(tmp_path, keys=[KEY])
    manifest = load_manifest(tmp_path)
    assert manifest is not None
    assert manifest.trials == (GridKey(*KEY),)
    (tmp_path / "manifest.json").write_text(json.dumps({"schema_version": 1}), encoding="utf-8")
    with pytest.raises(RecordError, match="'trials' is missing"):
        load_manifest(tmp_path)


def test_ellipsoid_contains() -> None:
    ell = Ellipsoid(np.array([1.0, 0.0]), np.diag([4.0, 1.0]))
    assert ell.contains(np.array([2.9, 0.0]))
    assert not ell.contains(np.array([1.0, 1.1]))
