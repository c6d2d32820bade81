"""``python -m pipeline.campaign.status``: records counted against the manifest (S9)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import records
from pipeline.campaign.manifest import new_manifest
from pipeline.campaign.provenance import utc_now
from pipeline.campaign.status import format_status, main, sweep_status
from records import TrialKey
from tests.analysis import synthetic

KEYS = [TrialKey("env1", "indep", p, t) for p in ("ca", "casi_06") for t in range(3)]


def _write(root: Path, key: TrialKey, status: str, message: str = "") -> Path:
    as_tuple = (key.env, key.human, key.planner, key.trial)
    if status == records.STATUS_OK:
        return synthetic.write_trial(root, as_tuple)
    data = synthetic.failed_record(as_tuple)
    data["error"]["message"] = message
    directory = records.trial_dir(root, key)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / records.RECORD_FILE).write_text(json.dumps(data))
    return directory / records.RECORD_FILE


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    """A sweep in progress: 2 ok, 1 failed, 1 torn temporary file, 2 not started."""
    root = tmp_path / "results"
    records.write_manifest(root, new_manifest("demo", KEYS))
    _write(root, KEYS[0], records.STATUS_OK)
    _write(root, KEYS[3], records.STATUS_OK)
    _write(root, KEYS[4], records.STATUS_FAILED, "No such IPOPT option: x\nsecond line")
    # A write interrupted before its rename leaves only a temporary file: not a record.
    directory = records.trial_dir(root, KEYS[1])
    directory.mkdir(parents=True)
    (directory / ".record.json.abc.tmp").write_text('{"status": "ok", "ke')
    return root


def test_counts_while_running(sweep: Path) -> None:
    status = sweep_status(sweep)
    assert not status.finished
    assert status.counts() == {"ok": 2, "failed": 1, "pending": 3, "missing": 0, "unreadable": 0}
    assert status.counts("ca") == {
        "ok": 1,
        "failed": 0,
        "pending": 2,
        "missing": 0,
        "unreadable": 0,
    }
    assert [t.label for t in status.failures] == ["env1/indep/casi_06/trial_01"]
    assert status.failures[0].error == "RuntimeError: No such IPOPT option: x / second line"
    assert not status.complete


def test_missing_once_the_sweep_has_finished(sweep: Path) -> None:
    records.write_bytes_atomic(
        sweep / records.SUMMARY_FILE, json.dumps({"finished_at": utc_now()}).encode()
    )
    status = sweep_status(sweep)
    assert status.finished
    assert status.counts()["missing"] == 3 and status.counts()["pending"] == 0
    text = format_status(status)
    assert "3 missing" in text and "env1/indep/ca/trial_02" in text


def test_unreadable_and_unexpected_records(sweep: Path) -> None:
    (records.trial_dir(sweep, KEYS[2]) / records.RECORD_FILE).parent.mkdir(parents=True)
    (records.trial_dir(sweep, KEYS[2]) / records.RECORD_FILE).write_text("{not json")
    _write(sweep, TrialKey("env2", "indep", "ca", 0), records.STATUS_OK)
    status = sweep_status(sweep)
    assert status.counts()["unreadable"] == 1
    assert status.n_unexpected == 1


def test_command_line(sweep: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(sweep)]) == 0
    out = capsys.readouterr().out
    assert "demo: 6 trials" in out
    assert "env1/indep/casi_06/trial_01: RuntimeError: No such IPOPT option" in out
    assert main([str(sweep), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["total"]["ok"] == 2 and data["per_planner"]["casi_06"]["failed"] == 1


def test_command_line_without_manifest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path)]) == 2
    assert "no manifest" in capsys.readouterr().err


REPO = Path(__file__).resolve().parents[2]


def test_status_counts_compact_records_like_the_analysis(
    sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from analysis.compact import compact_directory

    (sweep / records.SUMMARY_FILE).write_text(json.dumps({"finished_at": utc_now()}))
    run = tmp_path / "run"
    compact_directory(sweep, run / "records", skip_unreadable=True)
    for where in (run, run / "records"):  # the folder holding records/, or records/ itself
        status = sweep_status(where)
        assert status.compact and status.finished
        assert status.counts() == {
            "ok": 2,
            "failed": 1,
            "pending": 0,
            "missing": 3,
            "unreadable": 0,
        }
        assert [t.error for t in status.failures] == [
            "RuntimeError: No such IPOPT option: x / second line"
        ]
    assert main([str(run)]) == 0
    assert "kept as compact records" in capsys.readouterr().out


def test_status_refuses_compact_records_the_analysis_refuses(
    sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One reader (records.compact): a trial line whose config was edited is refused by ``make
    status`` as by the analysis, naming the file, the line and the digest."""
    import gzip

    from analysis.compact import compact_directory

    run = tmp_path / "run"
    compact_directory(sweep, run / "records", skip_unreadable=True)
    path = run / "records" / "env1" / "indep" / "ca.jsonl.gz"
    lines = gzip.decompress(path.read_bytes()).decode().splitlines()
    line = json.loads(lines[1])
    line["config_own"]["trial"] = 7
    lines[1] = json.dumps(line)
    path.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))
    assert main([str(run)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: line 2 (env1/indep/ca/trial_00/record.json)" in err
    assert "does not match config_sha256" in err


@pytest.mark.skipif(
    not (REPO / "results" / "paper" / "records" / "compact.json").is_file(),
    reason="no committed paper run",
)
def test_status_of_the_committed_paper_run_is_1350_ok() -> None:
    status = sweep_status(REPO / "results" / "paper")
    assert status.counts()["ok"] == len(status.trials) == 1350
    assert status.complete


def test_unpaired_trials_and_leftovers_are_reported(sweep: Path) -> None:
    """Records of one (env, behaviour, trial) with other seeds (two sweeps into one folder)."""
    _write(sweep, KEYS[1], records.STATUS_OK)  # env1/indep/ca/trial_01: seed of trial 1
    path = records.trial_dir(sweep, KEYS[4]) / records.RECORD_FILE  # casi_06/trial_01, failed
    data = json.loads(path.read_text())
    data["seed"] = 99
    path.write_text(json.dumps(data))
    status = sweep_status(sweep)
    assert status.unpaired == ("env1/indep/trial_01: planners differ in seed (ca: 1, casi_06: 99)",)
    assert [p.name for p in status.leftovers] == [".record.json.abc.tmp"]
    text = format_status(status)
    assert "1 trial(s) whose planners are not paired (S1.5):" in text
    assert "1 temporary file(s) or running marker(s)" in text
    assert json.loads(json.dumps(status.to_dict()))["unpaired"] == list(status.unpaired)
