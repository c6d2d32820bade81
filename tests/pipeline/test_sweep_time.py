"""Where a sweep's worker time went (pipeline.tools.sweep_time): an oracle on made-up trials,
then the real tiny sweep, whose parts must add up to its workers x wall."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import records
from pipeline.tools.sweep_time import JOB_GAP_S, Interval, divide, lanes, main, read_sweep


def test_two_workers_trials_are_divided_exactly() -> None:
    # Worker A: trials [1, 3] and [3.02, 5] (a 20-ms pause), then a job boundary of 0.5 s,
    # then [5.5, 9]. Worker B: [1.2, 4], [4.4, 8] (a 0.4-s job boundary). Sweep 0..10 s.
    a = [Interval(1.0, 3.0, 2.0), Interval(3.02, 5.0, 1.98), Interval(5.5, 9.0, 3.5)]
    b = [Interval(1.2, 4.0, 2.8), Interval(4.4, 8.0, 3.6)]
    laid = lanes(a + b, 2)
    assert sorted(laid, key=lambda lane: lane[0].start) == [a, b]
    t = divide(a + b, 2, 0.0, 10.0, "made-up", n_jobs=4)
    assert t.worker_s == 20.0
    assert t.trials_s == pytest.approx(2.0 + 1.98 + 3.5 + 2.8 + 3.6)
    assert t.lead_s == pytest.approx(1.0 + 1.2)
    assert t.within_job_s == pytest.approx(0.02)
    assert t.job_gaps_s == pytest.approx(0.5 + 0.4) and t.n_job_gaps == 2
    assert t.tail_s == pytest.approx(1.0 + 2.0)
    parts = t.trials_s + t.lead_s + t.within_job_s + t.job_gaps_s + t.tail_s
    assert parts == pytest.approx(t.worker_s)
    assert t.overhead_share == pytest.approx(1.0 - t.trials_s / 20.0)
    assert 0.02 < JOB_GAP_S < 0.4


def test_a_worker_that_ran_nothing_counts_whole_as_lead() -> None:
    t = divide([Interval(1.0, 2.0, 1.0)], 2, 0.0, 3.0)
    assert t.lead_s == pytest.approx(1.0 + 3.0) and t.tail_s == pytest.approx(1.0)


def test_the_tiny_sweep_adds_up_to_its_worker_time(
    tiny_sweep: tuple[Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    t = read_sweep(tiny_sweep[0])
    summary = json.loads((tiny_sweep[0] / records.SUMMARY_FILE).read_text())
    assert (t.workers, t.n_trials, t.n_jobs) == (2, summary["n_ok"], summary["n_jobs"])
    assert t.wall_s == pytest.approx(summary["wall_time_s"])
    parts = t.trials_s + t.lead_s + t.within_job_s + t.job_gaps_s + t.tail_s
    # a trial's stamps (milliseconds) and its wall time differ by a few ms at most
    assert parts == pytest.approx(t.worker_s, abs=0.005 * t.n_trials + 0.01)
    assert min(t.trials_s, t.lead_s, t.tail_s) > 0.0
    assert main([str(tiny_sweep[0])]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"tiny: {t.n_trials} trials on 2 workers in ")
    assert "inside the trials" in out and "between jobs" in out


def test_a_folder_with_another_sweeps_trials_is_refused(
    finished: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A later sweep's summary over this folder's trials: they started before it.
    path = finished / records.SUMMARY_FILE
    summary = json.loads(path.read_text())
    summary["finished_at"] = "2099-01-01T00:00:00.000+00:00"
    path.write_text(json.dumps(summary))
    with pytest.raises(ValueError, match="holds another sweep's trials"):
        read_sweep(finished)
    path.unlink()
    assert main([str(finished)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"error: {finished}: no finished sweep")
