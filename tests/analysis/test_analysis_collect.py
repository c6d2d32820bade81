"""Matching records against the manifest (analysis.collect)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.collect import (
    InputError,
    collect,
    config_differences,
    gather,
    trials_frame,
)
from analysis.records import TrialKey, load_manifest, load_records
from tests.analysis import synthetic

MISSING = ("env1", "indep", "ca", 4)
FAILED = ("env2", "away_robot", "casi_03", 0)


def test_complete_sweep(sweep: synthetic.Sweep) -> None:
    collection = gather(sweep.root)
    comp = collection.completeness
    assert comp.complete
    assert comp.n_ok == len(sweep.keys) == 90
    assert comp.sentence().startswith("Complete grid: 90 of 90")
    frame = trials_frame(collection)
    assert len(frame) == 90
    sel = (frame["env"] == "env1") & (frame["human"] == "indep") & (frame["trial"] == 1)
    row = frame.loc[sel & (frame["planner"] == "casi_06")]
    assert row["n_itr"].tolist() == [synthetic.n_itr("env1", "indep", "casi_06", 1)]
    assert set(frame["status"]) == {"ok"}


def test_missing_failed_duplicate_unexpected(tmp_path: Path) -> None:
    sweep = synthetic.write_sweep(tmp_path / "s", skip=[MISSING], failed=[FAILED])
    # a duplicate of one record in a second place, and a record the manifest does not list
    src = synthetic.trial_dir(sweep.root, ("env1", "to_robot", "ca", 2))
    shutil.copytree(src, sweep.root / "old_copy" / "trial_02")
    synthetic.write_trial(sweep.root, ("env1", "indep", "ca", 7))
    collection = gather(sweep.root)
    assert collection.missing == (TrialKey(*MISSING),)
    assert [r.key for r in collection.failed] == [TrialKey(*FAILED)]
    assert [d.key for d in collection.duplicates] == [TrialKey("env1", "to_robot", "ca", 2)]
    assert collection.duplicates[0].used == src / "record.json"
    assert collection.unexpected == (TrialKey("env1", "indep", "ca", 7),)
    assert any(m.path.parts[-3] == "old_copy" for m in collection.path_mismatches)
    sentence = collection.completeness.sentence()
    assert "PARTIAL grid: 88 of 90 expected trials ok, 1 missing, 1 failed" in sentence
    assert "1 key(s) with duplicate records" in sentence
    frame = trials_frame(collection)
    status = dict(
        zip(
            zip(frame["env"], frame["human"], frame["planner"], frame["trial"], strict=True),
            frame["status"],
            strict=True,
        )
    )
    assert status[MISSING] == "missing"
    assert status[FAILED] == "failed"
    assert frame.loc[frame["status"] == "failed", "n_itr"].isna().all()
    assert int(frame.loc[frame["n_record_files"] > 1].shape[0]) == 1


def test_no_manifest_analyses_what_is_there(tmp_path: Path) -> None:
    synthetic.write_sweep(tmp_path, keys=synthetic.all_keys(n_trials=2), manifest=False)
    collection = collect(load_records(tmp_path), load_manifest(tmp_path))
    assert collection.manifest is None
    assert collection.completeness.n_ok == 36
    assert collection.completeness.sentence().startswith("No manifest")


def test_mixed_commits_detected(sweep: synthetic.Sweep) -> None:
    path = synthetic.trial_dir(sweep.root, ("env1", "indep", "ca", 0)) / "record.json"
    data = json.loads(path.read_text())
    data["provenance"]["git_commit"] = "deadbeef"
    path.write_text(json.dumps(data))
    mixed = gather(sweep.root).mixed
    assert [m.kind for m in mixed] == ["git_commit"]
    assert path in mixed[0].files
    assert "deadbeef (1 records)" in mixed[0].message


def test_config_difference_within_cell_detected(sweep: synthetic.Sweep) -> None:
    path = synthetic.trial_dir(sweep.root, ("env2", "indep", "casi_06", 3)) / "record.json"
    data = json.loads(path.read_text())
    data["config"]["planner"]["omega_max"] = 0.5
    data["config_hash"] = "other"
    path.write_text(json.dumps(data))
    mixed = gather(sweep.root).mixed
    assert [m.kind for m in mixed] == ["config"]
    assert "planner.omega_max" in mixed[0].message
    assert path in mixed[0].files


def test_config_differences_ignore_per_trial_keys() -> None:
    a = {"trial": 1, "env": {"name": "env1"}, "seed": 3}
    b = {"trial": 2, "env": {"name": "env1"}, "seed": 4}
    assert config_differences(a, b) == []
    assert config_differences(a, {**b, "extra": 1}) == ["extra"]


@pytest.mark.parametrize("case", ["empty", "foreign", "absent", "manifest_only"])
def test_bad_directories(tmp_path: Path, case: str) -> None:
    root = tmp_path / "d"
    if case != "absent":
        root.mkdir()
    if case == "foreign":
        (root / "notes.txt").write_text("hello")
    if case == "manifest_only":
        synthetic.write_sweep(
            root, keys=[("env1", "indep", "ca", 0)], skip=[("env1", "indep", "ca", 0)]
        )
    expected = {
        "empty": "is empty",
        "foreign": "does not look like a sweep directory",
        "absent": "is not a directory",
        "manifest_only": "lists 1 trial(s) but no record",
    }[case]
    with pytest.raises(InputError, match=re.escape(expected)) as info:
        gather(root)
    assert str(root) in str(info.value)


def test_unreadable_records_fatal_unless_allowed(sweep: synthetic.Sweep) -> None:
    path = synthetic.trial_dir(sweep.root, ("env1", "indep", "ca", 0)) / "record.json"
    path.write_text("{")
    with pytest.raises(InputError) as info:
        gather(sweep.root)
    assert str(path) in str(info.value)
    collection = gather(sweep.root, allow_unreadable=True)
    assert [p.path for p in collection.problems] == [path]
    assert collection.missing == (TrialKey("env1", "indep", "ca", 0),)
    assert np.isclose(collection.completeness.n_unreadable, 1)


def test_read_csv_reads_back_what_write_csv_wrote_labels_named_none_included(
    tmp_path: Path,
) -> None:
    """The unconstrained baseline's label is "None": pandas' default reader makes it NaN (it
    did, in the stress curve's report); only an empty field is missing."""
    from analysis.collect import read_csv, write_csv

    frame = pd.DataFrame(
        {"planner": ["none", "ca"], "label": ["None", "CA"], "omega_max": [float("nan"), 0.3]}
    )
    for exact in (False, True):
        back = read_csv(write_csv(frame, tmp_path / f"t{exact}.csv", exact=exact))
        assert back["label"].tolist() == ["None", "CA"]
        assert np.isnan(back["omega_max"][0]) and back["omega_max"][1] == 0.3
    assert pd.read_csv(tmp_path / "tFalse.csv")["label"].isna()[0]  # what the fix is for
