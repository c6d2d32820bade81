"""make bench says what it runs and shows its progress (done/total, ETA) on stderr."""

from __future__ import annotations

import pytest

from pipeline.tools import bench


def test_bench_announces_its_trials_and_reports_progress(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(bench, "CONDITIONS", (("env1", "to_robot"),))
    bench.main(["--trials", "1"])
    out, err = capsys.readouterr()
    assert out.startswith("bench: 3 real trials (1 conditions x 3 planners x 1 trials)")
    progress = [line.strip() for line in err.splitlines() if line.strip()]
    assert [line.split(" in ")[0] for line in progress] == ["1/3 (33%)", "2/3 (67%)", "3/3 (100%)"]
    assert ", ETA " in progress[0] and ", ETA " not in progress[-1]
    assert "env1 to_robot ca trial 0" in progress[0]
    assert "PlanTime ms" in out  # the figures still follow
