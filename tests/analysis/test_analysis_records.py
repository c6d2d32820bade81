"""Loading a sweep's records in the analysis (analysis.records): problems named, not skipped."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analysis.records import RecordError, TrialKey, load_manifest, load_record, load_records
from tests.analysis import synthetic

KEY = ("env1", "indep", "casi_06", 1)


def test_load_record_knows_its_file(tmp_path: Path) -> None:
    path = synthetic.write_trial(tmp_path, KEY)
    record = load_record(path)
    assert record.key == TrialKey(*KEY)
    assert record.path == path
    assert record.trajectory_path == path.parent / "trajectory.npz"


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
    as_dir = tmp_path / "env1" / "indep" / "ca" / "trial_01" / "record.json"
    as_dir.mkdir(parents=True)
    loaded = load_records(tmp_path)
    assert len(loaded.records) == 1
    assert [p.path for p in loaded.problems] == [bad / "record.json", as_dir]
    assert "must be an object" in loaded.problems[0].message
    assert "is a directory" in loaded.problems[1].message


def test_manifest(tmp_path: Path) -> None:
    assert load_manifest(tmp_path) is None
    synthetic.write_sweep(tmp_path, keys=[KEY])
    manifest = load_manifest(tmp_path)
    assert manifest is not None
    assert manifest.trials == (TrialKey(*KEY),)
    assert manifest.path == tmp_path / "manifest.json"
    (tmp_path / "manifest.json").write_text(json.dumps({"schema_version": 1}), encoding="utf-8")
    with pytest.raises(RecordError, match="'experiment' is missing"):
        load_manifest(tmp_path)
