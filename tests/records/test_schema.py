"""The record schema (records.schema, records.codec): one definition read and written."""

from __future__ import annotations

import copy
import gzip
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import records
from records import Ellipsoid, RecordError, TrialKey, TrialRecord
from tests.analysis import synthetic

KEY = ("env1", "indep", "casi_06", 1)
PAPER_RECORDS = Path(__file__).resolve().parents[2] / "results" / "paper" / "records"


def test_parse_valid_record() -> None:
    data, _ = synthetic.make_trial(KEY)
    record = TrialRecord.from_json(data, Path("x/record.json"))
    assert record.key == TrialKey(*KEY)
    assert record.experiment == "synthetic"
    assert record.ok
    assert record.summary is not None
    assert record.summary.n_itr == synthetic.n_itr(*KEY) == len(record.steps)
    assert record.steps[3].collision is not None
    assert record.steps[3].collision.safe
    assert record.omega_max_judged == pytest.approx(0.6)
    assert len(record.steps[0].ellipsoids.position) == 4
    assert record.horizon == 4


def test_writer_and_reader_round_trip_every_field() -> None:
    data, _ = synthetic.make_trial(KEY)
    record = TrialRecord.from_json(data, Path("r.json"))
    again = TrialRecord.from_json(json.loads(records.json_text(record.to_json())), Path("r.json"))
    assert records.json_text(again.to_json()) == records.json_text(record.to_json())
    assert record.to_json()["key"] == data["key"]  # the experiment stays inside "key"


def test_failed_record_has_no_summary() -> None:
    record = TrialRecord.from_json(synthetic.failed_record(KEY), Path("r.json"))
    assert not record.ok
    assert record.error is not None
    assert record.error.type == "RuntimeError"
    assert record.steps == () and record.summary is None and record.gp is None
    assert set(record.to_json()) == set(synthetic.failed_record(KEY))


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda d: d.pop("summary"), "'summary' is missing"),
        (lambda d: d["summary"].pop("n_itr"), "'summary.n_itr' is missing"),
        (lambda d: d["key"].update(trial="3"), "'key.trial' must be an integer"),
        (lambda d: d["steps"][2].pop("contained_position"), "'steps[2].contained_position'"),
        (lambda d: d["steps"][1].update(plan_tim=0.1), "'steps[1].plan_tim' is not a field"),
        (lambda d: d.update(schema_version=2), "'schema_version' is 2"),
        (lambda d: d.update(status="done"), "'status' must be one of"),
        (lambda d: d["summary"].update(reached_goal=1), "must be true or false"),
        (
            lambda d: d["steps"][3]["plan"].update(robot_position=[[0, 0]]),
            "'steps[3].plan.robot_position' has T = 1, but T = 4 at 'steps[0].plan.robot_position'",
        ),
        (lambda d: d["steps"][0].update(control=[0.0]), "must have shape (2,), got (1,)"),
    ],
)
def test_invalid_record_messages_name_the_key(
    mutate: Callable[[dict[str, Any]], object], expected: str
) -> None:
    data, _ = synthetic.make_trial(KEY)
    mutate(data)
    with pytest.raises(RecordError) as info:
        TrialRecord.from_json(data, Path("some/record.json"))
    assert expected in str(info.value)
    assert str(info.value).startswith("some/record.json: ")


def test_horizon_comes_from_the_record() -> None:
    """A run with another robot.horizon loads: the plan length is the record's own T."""
    data, _ = synthetic.make_trial(KEY)
    for step in data["steps"]:
        for block in (step["plan"], step["ellipsoids"]):
            for name, value in block.items():
                block[name] = [*value, *value[:2]]  # T = 6
    record = TrialRecord.from_json(data, Path("r.json"))
    assert record.horizon == 6
    assert record.steps[2].plan.robot_position.shape == (6, 2)


def test_optional_fields_are_left_out_at_their_default() -> None:
    """A field added later with a default (and the fields a compact copy drops) stays optional:
    older records without it load, and writing it at its default leaves it out."""
    data, _ = synthetic.make_trial(KEY)
    trimmed = copy.deepcopy(data)
    for step in trimmed["steps"]:
        del step["plan"]["control"], step["ellipsoids"]["velocity"]
    del trimmed["gp"]  # optional in a failed record, required in an ok one
    with pytest.raises(RecordError, match="'gp' is missing in an ok record"):
        TrialRecord.from_json(trimmed, Path("r.json"))
    trimmed["gp"] = data["gp"]
    record = TrialRecord.from_json(trimmed, Path("r.json"))
    assert record.steps[0].plan.control is None
    assert record.steps[0].ellipsoids.velocity == ()
    assert record.gp is not None and record.gp.dataset_sha256 is None
    assert "control" not in record.to_json()["steps"][0]["plan"]


def test_nan_is_written_as_null_and_read_back() -> None:
    data, _ = synthetic.make_trial(KEY)
    data["summary"]["plan_time_mean"] = None
    record = TrialRecord.from_json(data, Path("r.json"))
    assert record.summary is not None and np.isnan(record.summary.plan_time_mean)
    assert record.to_json()["summary"]["plan_time_mean"] is None
    records.json_text(record.to_json())  # strict JSON: would raise on NaN


def test_trajectory_roundtrip_and_validation(tmp_path: Path) -> None:
    path = synthetic.write_trial(tmp_path, KEY)
    traj = records.read_trajectory(path.parent / "trajectory.npz")
    assert traj.human_position.shape == (synthetic.n_itr(*KEY), synthetic.SUBSTEPS + 1, 2)
    records.write_trajectory(tmp_path / "copy", traj)
    again = records.read_trajectory(tmp_path / "copy" / "trajectory.npz")
    for name, array in traj.arrays.items():
        np.testing.assert_array_equal(getattr(again, name), array)
    np.savez(tmp_path / "bad.npz", human_position=np.zeros((2, 3)))
    with pytest.raises(RecordError, match="missing arrays"):
        records.read_trajectory(tmp_path / "bad.npz")
    arrays = dict(traj.arrays, time=traj.time[:-1])
    np.savez(tmp_path / "short.npz", **arrays)  # type: ignore[arg-type]
    with pytest.raises(RecordError, match="'time' has S1 = 100, but S1 = 101"):
        records.read_trajectory(tmp_path / "short.npz")
    (tmp_path / "garbage.npz").write_bytes(b"PK\x03\x04 not a zip at all")
    with pytest.raises(RecordError, match=r"cannot be read as \.npz"):
        records.read_trajectory(tmp_path / "garbage.npz")
    with pytest.raises(RecordError, match="is missing"):
        records.read_trajectory(tmp_path / "absent.npz")


def test_manifest_round_trip(tmp_path: Path) -> None:
    manifest = records.Manifest(
        schema_version=records.SCHEMA_VERSION,
        experiment="demo",
        created_at="2026-01-01T00:00:00Z",
        git_commit=None,
        trials=(TrialKey("env1", "indep", "ca", 0), TrialKey("env1", "indep", "ca", 1)),
        config={"seed": 1, "loop": {"max_steps": 3}},
    )
    records.write_manifest(tmp_path, manifest)
    assert records.read_manifest(tmp_path) == manifest
    assert records.read_manifest(tmp_path / "absent") is None
    (tmp_path / "manifest.json").write_text('{"schema_version": 1, "trials": 3}')
    with pytest.raises(RecordError, match="'experiment' is missing"):
        records.read_manifest(tmp_path)


def test_ellipsoid_contains() -> None:
    ell = Ellipsoid(np.array([1.0, 0.0]), np.diag([4.0, 1.0]))
    assert ell.contains(np.array([2.9, 0.0]))
    assert not ell.contains(np.array([1.0, 1.1]))


@pytest.mark.skipif(not PAPER_RECORDS.is_dir(), reason="no committed records")
def test_committed_records_load_and_round_trip_losslessly() -> None:
    """Every record of results/paper/records parses under the schema, and writing it again
    gives back the document it was read from, key for key and bit for bit."""
    n = 0
    for path in sorted(PAPER_RECORDS.glob("*/*/*.jsonl.gz")):
        lines = gzip.open(path, "rt", encoding="utf-8").read().splitlines()
        header = json.loads(lines[0])
        for text in lines[1:]:
            line = json.loads(text)
            document = {
                **line["record"],
                "config": {**header["config_common"], **line["config_own"]},
            }
            record = TrialRecord.from_json(document, path)
            assert records.json_text(record.to_json()) == records.json_text(document)
            assert records.record_problems(record) == [], line["source_path"]
            n += 1
    assert n == 1350
