"""The one compact-record reader (records.compact) on directories written here from the format.

The directories are built from docs/records.md by hand (not by ``analysis.compact``, whose
round trip is tested in tests/analysis/test_analysis_compact.py), so the reader is checked
against the documented format rather than against its own writer.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from records import TrialKey, TrialRecord
from records.codec import RecordError
from records.compact import (
    MARKER_FILE,
    SUBDIR,
    config_digest,
    is_compact,
    locate,
    read_compact,
    read_condition_file,
)
from tests.analysis import synthetic

KEYS = [("env1", "indep", "ca", 0), ("env1", "indep", "ca", 1)]
FAILED = ("env1", "indep", "ca", 2)
CONDITION = "env1/indep/ca.jsonl.gz"
TIME = [0.0, 0.5, 1.0]
CONTACTS: dict[str, Any] = {
    "margin": 0.1,
    "n_steps": 3,
    "step_min_distance": [0.3, 0.04, 0.2],
    "step": [1, 1],
    "substep": [1, 2],
    "human_position": [[0.1, 0.2], [0.11, 0.21]],
    "human_velocity": [[0.0, 0.1], [0.0, 0.1]],
    "robot_position": [[0.14, 0.2], [0.16, 0.21]],
    "robot_velocity": [[0.5, 0.0], [0.5, 0.0]],
}


def _sha256(config: dict[str, Any]) -> str:
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _documents() -> list[dict[str, Any]]:
    ok = [synthetic.make_trial(key)[0] for key in KEYS]
    return [*ok, synthetic.failed_record(FAILED)]


def _lines(documents: list[dict[str, Any]]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    configs = [d["config"] for d in documents]
    common = {k: v for k, v in configs[0].items() if all(c.get(k) == v for c in configs)}
    header = {
        "format": "casi-compact-records",
        "format_version": 1,
        "env": "env1",
        "human": "indep",
        "planner": "ca",
        "n_records": len(documents),
        "config_common": common,
        "time": TIME,
    }
    lines = []
    for number, document in enumerate(documents):
        key = document["key"]
        source = f"{key['env']}/{key['human']}/{key['planner']}/trial_{key['trial']:02d}"
        ok = document["status"] == "ok"
        own_time = {"time": [0.0, 0.25, 1.0]} if number else {}  # else the header's
        contacts = json.loads(json.dumps(CONTACTS | own_time)) if ok else None
        lines.append(
            {
                "source_path": f"{source}/record.json",
                "config_sha256": _sha256(document["config"]),
                "config_own": {k: v for k, v in document["config"].items() if k not in common},
                "record": {k: v for k, v in document.items() if k != "config"},
                "contacts": contacts,
                "trajectory_problem": "trajectory.npz: is missing" if number == 1 else None,
            }
        )
    return header, lines


def _write(root: Path, header: dict[str, Any], lines: list[dict[str, Any]]) -> Path:
    """A compact directory of one condition file, as docs/records.md describes it."""
    path = root / CONDITION
    path.parent.mkdir(parents=True)
    text = "\n".join(json.dumps(x) for x in [header, *lines]) + "\n"
    path.write_bytes(gzip.compress(text.encode()))
    marker = {
        "format": "casi-compact-records",
        "format_version": 1,
        "files": {CONDITION: len(lines)},
        "problems": [{"path": "env1/indep/ca/trial_03/record.json", "message": "torn"}],
    }
    (root / MARKER_FILE).write_text(json.dumps(marker))
    return path


@pytest.fixture
def written(tmp_path: Path) -> Path:
    root = tmp_path / "records"
    _write(root, *_lines(_documents()))
    return root


def test_each_trial_is_the_record_that_was_compacted(written: Path) -> None:
    found = read_compact(written)
    documents = _documents()
    assert [t.record.key for t in found.trials] == [TrialKey(*k) for k in [*KEYS, FAILED]]
    for trial, document in zip(found.trials, documents, strict=True):
        expected = TrialRecord.from_json(document, Path("x"))
        assert TrialRecord.to_json(trial.record) == TrialRecord.to_json(expected)
        assert trial.record.config == document["config"]
        assert trial.stored_in == written / CONDITION
    first, second, failed = found.trials
    assert first.path == written / "env1/indep/ca/trial_00/record.json"
    assert first.contacts is not None and second.contacts is not None
    np.testing.assert_array_equal(first.contacts.time, TIME)  # the header's
    np.testing.assert_array_equal(second.contacts.time, [0.0, 0.25, 1.0])  # its own
    assert first.contacts.step.dtype.kind == "i" and first.contacts.n_steps == 3
    assert first.contacts.robot_position.shape == (2, 2)
    np.testing.assert_array_equal(first.contacts.step_min_distance, [0.3, 0.04, 0.2])
    assert second.trajectory_problem == "trajectory.npz: is missing"
    assert failed.contacts is None and failed.trajectory_problem is None
    assert found.problems == ((written / "env1/indep/ca/trial_03/record.json", "torn"),)
    again = read_condition_file(written / CONDITION, written)
    assert [(t.path, t.record.key) for t in again] == [(t.path, t.record.key) for t in found.trials]


def test_the_digest_is_the_documented_one() -> None:
    config = {"b": [1, 2.5], "a": {"y": "z", "x": None}}
    assert config_digest(config) == _sha256(config)


def _refused(root: Path, edit: Any) -> str:
    header, lines = _lines(_documents())
    edit(header, lines)
    _write(root, header, lines)
    with pytest.raises(RecordError) as info:
        read_compact(root)
    return str(info.value)


@pytest.mark.parametrize(
    ("name", "edit", "reason"),
    [
        (
            "tampered config",
            lambda h, lines: lines[0]["config_own"].update(trial=7),
            "line 2 (env1/indep/ca/trial_00/record.json): the reassembled config does not match",
        ),
        ("count", lambda h, lines: lines.pop(), "header says 3 records, the file holds 2"),
        ("header", lambda h, lines: h.update(format="other"), "line 1 is not a"),
        (
            "contacts",
            lambda h, lines: lines[0]["contacts"].update(substep=[1]),
            "contacts.substep must have shape (2,), got (1,)",
        ),
        (
            "schema",
            lambda h, lines: lines[2]["record"].update(status="maybe"),
            "line 4 (env1/indep/ca/trial_02/record.json): key 'status'",
        ),
    ],
)
def test_a_malformed_condition_file_is_refused_naming_the_line(
    tmp_path: Path, name: str, edit: Any, reason: str
) -> None:
    message = _refused(tmp_path / name, edit)
    assert reason in message and CONDITION in message


def test_the_marker_lists_every_condition_file_and_only_those(written: Path) -> None:
    (written / "env1/indep/x.jsonl.gz").write_bytes((written / CONDITION).read_bytes())
    with pytest.raises(RecordError, match=r"does not list the condition files \['env1/indep/x"):
        read_compact(written)
    (written / "env1/indep/x.jsonl.gz").unlink()
    (written / CONDITION).unlink()
    with pytest.raises(RecordError, match=r"lists env1/indep/ca\.jsonl\.gz, which is missing"):
        read_compact(written)


def test_a_marker_of_another_version_is_refused(written: Path) -> None:
    marker = json.loads((written / MARKER_FILE).read_text())
    (written / MARKER_FILE).write_text(json.dumps(marker | {"format_version": 2}))
    with pytest.raises(RecordError, match="format_version 2; this code reads 1"):
        read_compact(written)


def test_a_run_folder_or_its_records_folder_is_located(written: Path, tmp_path: Path) -> None:
    assert SUBDIR == written.name
    assert is_compact(written) and not is_compact(tmp_path)
    assert locate(written) == written
    assert locate(tmp_path) == written  # the run's folder, holding records/
    assert locate(tmp_path / "elsewhere") is None
