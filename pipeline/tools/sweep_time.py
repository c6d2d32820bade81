"""Where a finished sweep's worker time went, from its records alone.

``python -m pipeline.tools.sweep_time RESULTS_DIR`` reads the sweep's ``sweep_summary.json``
(its wall time, worker count and number of jobs) and every record's start and finish
(``provenance.started_at``, ``finished_at``: millisecond stamps), and prints how the
``workers x wall`` worker-seconds divide:

* inside the trials (the sum of the records' ``summary.wall_time_s``);
* before each worker's first trial: the pre-flight, during which no worker runs, and the
  workers' start;
* between two trials of one worker: writing the finished trial's files and building the next
  one's settings, and at a job boundary the launcher's set-up of the next job (the gaps above
  :data:`JOB_GAP_S` are counted apart, as job boundaries);
* after each worker's last trial, until the sweep ends.

A record names no worker, so the trials are laid on ``workers`` lanes by their start times: each
trial on the lane that became free last before it started (on a sweep whose workers run one
trial at a time this gives back the workers' own sequences). Only the trials this sweep ran
count: a rerun that skipped finished trials, or a folder holding several sweeps' records, is
refused. It measures; it asserts nothing (``make bench-sweep`` prints it for each of its runs).
"""

from __future__ import annotations

import argparse
import datetime as dt
import itertools
import statistics
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import records

#: A pause between two trials of one worker longer than this (s) is a job boundary: the
#: launcher sets the next chunk job up (about 0.4 s on the project's machine), where between two
#: trials of a job the worker only writes files and builds settings (about 20 ms).
JOB_GAP_S = 0.15
#: Slack (s) of the millisecond stamps when a trial is laid on a lane.
STAMP_SLACK_S = 2e-3


@dataclass(frozen=True)
class Interval:
    """One trial's run: start and finish (POSIX seconds) and its measured wall time."""

    start: float
    finish: float
    wall: float


@dataclass(frozen=True)
class SweepTime:
    """How a sweep's worker-seconds divide (module docstring)."""

    experiment: str
    workers: int
    wall_s: float
    n_jobs: int | None
    trials_s: float
    lead_s: float
    """Before each worker's first trial, summed over the workers."""
    within_job_s: float
    """Pauses between two trials of one worker up to :data:`JOB_GAP_S`."""
    job_gaps_s: float
    """Pauses above :data:`JOB_GAP_S` (job boundaries)."""
    n_job_gaps: int
    tail_s: float
    """After each worker's last trial, until the sweep ended."""
    n_trials: int
    median_gap_s: float

    @property
    def worker_s(self) -> float:
        return self.workers * self.wall_s

    @property
    def overhead_share(self) -> float:
        return 1.0 - self.trials_s / self.worker_s


def _instant(stamp: str | None, what: str) -> float:
    if stamp is None:
        raise ValueError(f"a record has no {what}")
    return dt.datetime.fromisoformat(stamp).timestamp()


def lanes(intervals: Sequence[Interval], workers: int) -> list[list[Interval]]:
    """``intervals`` laid on ``workers`` lanes by start time (module docstring)."""
    out: list[list[Interval]] = [[] for _ in range(workers)]
    free = [-float("inf")] * workers
    for interval in sorted(intervals, key=lambda i: (i.start, i.finish)):
        ready = [k for k in range(workers) if free[k] <= interval.start + STAMP_SLACK_S]
        if ready:
            k = max(ready, key=free.__getitem__)
        else:
            k = min(range(workers), key=free.__getitem__)
        out[k].append(interval)
        free[k] = interval.finish
    return out


def divide(
    intervals: Sequence[Interval],
    workers: int,
    sweep_start: float,
    sweep_end: float,
    experiment: str = "",
    n_jobs: int | None = None,
) -> SweepTime:
    """Divide ``workers x (sweep_end - sweep_start)`` among the trials and the pauses between."""
    lead = within = between = tail = 0.0
    n_between = 0
    gaps: list[float] = []
    for lane in lanes(intervals, workers):
        if not lane:
            lead += sweep_end - sweep_start  # a worker that ran nothing
            continue
        lead += lane[0].start - sweep_start
        tail += sweep_end - lane[-1].finish
        for before, after in itertools.pairwise(lane):
            gap = max(0.0, after.start - before.finish)
            gaps.append(gap)
            if gap > JOB_GAP_S:
                between += gap
                n_between += 1
            else:
                within += gap
    return SweepTime(
        experiment=experiment,
        workers=workers,
        wall_s=sweep_end - sweep_start,
        n_jobs=n_jobs,
        trials_s=sum(i.wall for i in intervals),
        lead_s=lead,
        within_job_s=within,
        job_gaps_s=between,
        n_job_gaps=n_between,
        tail_s=tail,
        n_trials=len(intervals),
        median_gap_s=statistics.median(gaps) if gaps else 0.0,
    )


def read_sweep(results_dir: Path) -> SweepTime:
    """The :class:`SweepTime` of a finished sweep's folder.

    Raises
    ------
    ValueError
        The folder has no sweep summary, or its records are not the trials that sweep ran.
    """
    try:
        summary = records.read_json(results_dir / records.SUMMARY_FILE)
    except records.RecordError as error:
        raise ValueError(f"{results_dir}: no finished sweep ({error})") from None
    wall = float(summary["wall_time_s"])
    sweep_end = _instant(summary["finished_at"], "finished_at")
    sweep_start = sweep_end - wall
    intervals = []
    for path in records.record_paths(results_dir):
        record = records.read_record(path)
        p = record.provenance
        if record.status != records.STATUS_OK or p is None or p.wall_time_s is None:
            continue
        start = _instant(p.started_at, f"start ({path})")
        if start < sweep_start - STAMP_SLACK_S:
            raise ValueError(
                f"{path} started before the sweep of {summary['finished_at']} did: the folder "
                "holds another sweep's trials; time a sweep that ran every trial of its folder"
            )
        intervals.append(Interval(start, _instant(p.finished_at, "finish"), p.wall_time_s))
    if len(intervals) != summary["n_ok"]:
        raise ValueError(
            f"{results_dir}: {len(intervals)} ok records against the {summary['n_ok']} trials the "
            "sweep ran ok: time a sweep that ran every trial of its folder"
        )
    return divide(
        intervals,
        int(summary["workers"]),
        sweep_start,
        sweep_end,
        str(summary["experiment"]),
        summary.get("n_jobs"),
    )


def report_lines(t: SweepTime) -> list[str]:
    """What :func:`main` prints."""

    def row(label: str, seconds: float, note: str = "") -> str:
        return f"  {label:<34} {seconds:8.1f} worker-s {seconds / t.worker_s:6.1%}{note}"

    jobs = f"; {t.n_jobs} jobs" if t.n_jobs is not None else ""
    return [
        f"{t.experiment}: {t.n_trials} trials on {t.workers} worker{'s' * (t.workers != 1)} "
        f"in {t.wall_s:.1f} s "
        f"({t.worker_s:.1f} worker-s); outside the trials {t.overhead_share:.1%}",
        row("inside the trials", t.trials_s),
        row("before each worker's first trial", t.lead_s, " (pre-flight, workers' start)"),
        row(
            "between trials of a job",
            t.within_job_s,
            f" (files, settings; median pause {1000 * t.median_gap_s:.0f} ms)",
        ),
        row("between jobs", t.job_gaps_s, f" ({t.n_job_gaps} pauses over {JOB_GAP_S} s{jobs})"),
        row("after each worker's last trial", t.tail_s),
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.tools.sweep_time", description=__doc__.splitlines()[0]
    )
    parser.add_argument("results_dir", type=Path, help="a finished sweep's results folder")
    args = parser.parse_args(argv)
    try:
        timing = read_sweep(args.results_dir)
    except (ValueError, records.RecordError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print("\n".join(report_lines(timing)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
