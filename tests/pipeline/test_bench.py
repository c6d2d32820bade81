"""make bench says what it runs and shows its progress (done/total, ETA) on stderr."""

from __future__ import annotations

import pytest

from pipeline.tools import bench
from pipeline.tools.bench_startup import StartupMeasurement, report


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


def test_the_startup_benchmark_reports_medians_and_the_remainder() -> None:
    runs = [
        StartupMeasurement(startup=s, trial=t, total=s + t + 0.25, cpu=c, nlp="compiled 6/6")
        for s, t, c in ((0.5, 1.0, 1.5), (0.7, 1.2, 1.9), (0.6, 3.0, 1.6))
    ]
    lines = report(runs, ["1.00, 1.00, 1.00", "2.00, 2.00, 2.00"])
    figures = {line.split()[0]: line for line in lines[1:6]}
    assert "median   0.60 s (min 0.50, max 0.70)" in figures["start-up"]
    assert "median   1.20 s (min 1.00, max 3.00)" in figures["trial"]
    assert "median   0.25 s" in figures["after"]
    assert "median   1.60 s" in figures["CPU"]
    assert lines[6] == "  NLP: compiled 6/6"
