"""Benchmark of a whole sweep on 1 and on 2 workers (``make bench-sweep``).

Runs the fixed 90-trial sweep ``experiment=bench`` (every environment, behaviour and planner,
2 trials each) as a user would, ``python -m pipeline.run -m``, once per worker count, each into a
fresh results folder, and prints per run:

* wall time of the command and trials per second;
* worker time (workers x wall) and how much of it the trials themselves took (the sum of the
  records' ``summary.wall_time_s``); the rest is the *overhead share*: process start, Hydra,
  pre-flight, job dispatch, record writing, idle workers at batch boundaries;
* median and p90 trial wall time inside the sweep;
* peak resident memory (``VmHWM``) of the sweep's main process and of its largest worker;
* the CPU time of all the sweep's processes (less sensitive than wall time to other work on
  a shared machine) and the load average before and after;

and at the end the speed-up of the largest worker count over one worker, and how many trials
agree with a committed run's ``trials.csv`` (``results/paper/report/trials.csv`` by default) in
every column that is not a timing or a provenance: a check that the speed-ups changed no
result (floats exactly against a results folder of records, at the 12 significant digits a
``trials.csv`` holds against one: records/text.py). It measures; it asserts nothing. The
sweep's progress lines are passed through as they come.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import records
from pipeline.tools.machine import load_average, platform_description
from pipeline.tools.sweep_time import read_sweep, report_lines

EXPERIMENT = "bench"
REPO = Path(__file__).resolve().parents[2]
COMMITTED_TRIALS = REPO / "results" / "paper" / "report" / "trials.csv"
#: Columns of trials.csv that say what a trial computed (not timings, not where or when).
RESULT_COLUMNS = (
    "seed",
    "status",
    "n_itr",
    "reached_goal",
    "n_collisions",
    "n_safe_collisions",
    "n_unsafe_collisions",
    "feasible_share",
    "min_distance",
    "containment_position_rate",
    "containment_velocity_rate",
    "omega_max_judged",
    "iterations_mean",
)
#: Differing trials listed one by one.
SHOWN_DIFFERENCES = 10
WORKER_COUNTS = (1, 2)
#: Seconds between two looks at the memory of the sweep's processes.
POLL_S = 0.2
PERCENTILE = 90.0
KIB_PER_MIB = 1024


@dataclass(frozen=True)
class SweepMeasurement:
    """What one benchmark sweep took."""

    workers: int
    n_trials: int
    n_ok: int
    wall_s: float
    """Wall time of the whole command (process start to exit)."""
    trial_walls: tuple[float, ...]
    """``summary.wall_time_s`` of every ``ok`` record."""
    cpu_s: float
    """User + system time of the command and every process it waited for."""
    peak_main_mib: float
    peak_worker_mib: float
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float]
    results: tuple[dict[str, Any], ...] = ()
    """Per ok record: its key and the :data:`RESULT_COLUMNS` values."""
    division: tuple[str, ...] = ()
    """Where the sweep's worker time went (:mod:`pipeline.tools.sweep_time`), line by line."""

    @property
    def trials_per_s(self) -> float:
        return self.n_trials / self.wall_s

    @property
    def worker_s(self) -> float:
        return self.workers * self.wall_s

    @property
    def overhead_share(self) -> float:
        """Share of the worker time not spent inside a trial."""
        return 1.0 - sum(self.trial_walls) / self.worker_s


def process_stats() -> Iterator[tuple[int, str, list[str]]]:
    """Every live process of this machine as (pid, command name, the fields of
    ``/proc/PID/stat`` after the name: state, ppid, pgrp, session, ...); Linux only. A process
    that ends during the scan is left out."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # "pid (comm) state ppid ...": the name may hold spaces and ")", so split at the last.
        name, _, rest = stat[stat.index("(") + 1 :].rpartition(")")
        yield int(entry.name), name, rest.split()


def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (a scan of /proc; Linux only)."""
    parents = {child: int(fields[1]) for child, _, fields in process_stats()}
    out, frontier = [], [pid]
    while frontier:
        parent = frontier.pop()
        kids = [p for p, pp in parents.items() if pp == parent]
        out += kids
        frontier += kids
    return out


def _peak_mib(pid: int) -> float:
    """Peak resident memory (``VmHWM``) of a live process in MiB; 0 if it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / KIB_PER_MIB
    except OSError:
        pass
    return 0.0


class _MemoryWatch(threading.Thread):
    """Polls the peak memory of a process and of its descendants until stopped."""

    def __init__(self, pid: int) -> None:
        super().__init__(daemon=True)
        self.pid = pid
        self.peaks: dict[int, float] = {}
        self._stopped = threading.Event()

    def run(self) -> None:
        while not self._stopped.is_set():
            for pid in (self.pid, *_children(self.pid)):
                self.peaks[pid] = max(self.peaks.get(pid, 0.0), _peak_mib(pid))
            self._stopped.wait(POLL_S)

    def stop(self) -> None:
        self._stopped.set()
        self.join()


def run_sweep(results_dir: Path, workers: int, extra: Sequence[str] = ()) -> SweepMeasurement:
    """Run ``experiment=bench`` on ``workers`` local workers into ``results_dir``; measure it."""
    command = [
        sys.executable,
        "-m",
        "pipeline.run",
        "-m",
        f"experiment={EXPERIMENT}",
        f"results_dir={results_dir}",
        f"hydra.launcher.n_jobs={workers}",
        *extra,
    ]
    load_before = os.getloadavg()
    cpu_before = _children_cpu()
    started = time.perf_counter()
    with subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    ) as proc:
        watch = _MemoryWatch(proc.pid)
        watch.start()
        assert proc.stdout is not None
        for line in proc.stdout:
            print(f"  [{workers} worker{'s' if workers > 1 else ''}] {line.rstrip()}", flush=True)
        code = proc.wait()
        watch.stop()
    wall = time.perf_counter() - started
    cpu = _children_cpu() - cpu_before
    if code != 0:
        raise SystemExit(f"the benchmark sweep exited with {code}: {' '.join(command)}")
    written = [records.read_record(p) for p in records.record_paths(results_dir)]
    ok = [r for r in written if r.status == records.STATUS_OK]
    peaks = dict(watch.peaks)
    main_peak = peaks.pop(proc.pid, 0.0)
    return SweepMeasurement(
        workers=workers,
        n_trials=len(written),
        n_ok=len(ok),
        wall_s=wall,
        trial_walls=tuple(r.summary.wall_time_s for r in ok if r.summary is not None),
        cpu_s=cpu,
        peak_main_mib=main_peak,
        peak_worker_mib=max(peaks.values(), default=0.0),
        load_before=load_before,
        load_after=os.getloadavg(),
        results=tuple(_result_row(r) for r in ok),
        division=tuple(report_lines(read_sweep(results_dir))),
    )


def _result_row(record: records.TrialRecord) -> dict[str, Any]:
    assert record.summary is not None
    summary = dataclasses.asdict(record.summary)
    row = {f.name: getattr(record.key, f.name) for f in dataclasses.fields(record.key)}
    row.update(seed=record.seed, status=record.status, omega_max_judged=record.omega_max_judged)
    row.update({c: summary[c] for c in RESULT_COLUMNS if c in summary})
    # trials.csv's mean IPOPT iterations per solve (empty there, NaN here, without a solve).
    iterations = records.iterations_mean(record.steps)
    row["iterations_mean"] = math.nan if iterations is None else iterations
    return row


def _same(ours: Any, theirs: str) -> bool:
    """A record's value against trials.csv's text: numbers exactly, the rest as text.

    A float matches exactly or as trials.csv writes it (``records.format_float``, 12 significant
    digits: records/text.py): a committed table holds no more digits than that.
    """
    if isinstance(ours, bool) or not isinstance(ours, int | float):
        return str(ours) == theirs
    try:
        if isinstance(ours, int):  # seeds need all 64 bits; counts may be written as 14.0
            return ours == (int(theirs) if theirs.lstrip("-").isdigit() else float(theirs))
        if math.isnan(ours):
            return theirs in ("", "nan")
        return ours == float(theirs) or records.format_float(ours) == theirs
    except ValueError:
        return False


def _reference(path: Path) -> dict[tuple[str, str, str, int], dict[str, str]]:
    """Rows of a ``trials.csv``, or of the records under a results folder, by trial, as text."""
    if path.is_dir():
        rows = [_result_row(records.read_record(p)) for p in records.record_paths(path)]
        texts = [{k: str(v) for k, v in row.items()} for row in rows]
    else:
        with path.open(newline="") as handle:
            texts = list(csv.DictReader(handle))
    return {(r["env"], r["human"], r["planner"], int(r["trial"])): r for r in texts}


def compare(rows: Sequence[dict[str, Any]], reference: Path) -> list[str]:
    """How many trials equal a reference run in :data:`RESULT_COLUMNS`, and which do not.

    ``reference`` is a ``trials.csv`` (a committed report) or a results folder of records
    (for example a run of the code before a change).
    """
    table = _reference(reference)
    differing, missing = [], 0
    for row in rows:
        theirs = table.get((row["env"], row["human"], row["planner"], int(row["trial"])))
        if theirs is None:
            missing += 1
            continue
        changed = [c for c in RESULT_COLUMNS if not _same(row[c], theirs[c])]
        if changed:
            label = f"{row['env']}/{row['human']}/{row['planner']}/trial_{int(row['trial']):02d}"
            differing.append(
                f"  {label}: " + ", ".join(f"{c} {theirs[c]} -> {row[c]}" for c in changed)
            )
    compared = len(rows) - missing
    lines = [
        f"results against {reference}: {compared - len(differing)} of {compared} trials identical "
        f"in {', '.join(RESULT_COLUMNS)}" + (f"; {missing} not in it" if missing else "")
    ]
    lines += differing[:SHOWN_DIFFERENCES]
    if len(differing) > SHOWN_DIFFERENCES:
        lines.append(f"  ... and {len(differing) - SHOWN_DIFFERENCES} more")
    return lines


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def report(m: SweepMeasurement) -> str:
    """The figures of one benchmark sweep, one line each."""
    walls = np.asarray(m.trial_walls)
    return "\n".join(
        [
            f"{m.workers} worker(s): {m.n_trials} trials ({m.n_ok} ok) in {m.wall_s:.1f} s, "
            f"{m.trials_per_s:.2f} trials/s",
            f"  worker time {m.worker_s:.1f} s, inside trials {walls.sum():.1f} s, "
            f"overhead share {m.overhead_share:.1%}; CPU time of all processes {m.cpu_s:.1f} s",
            f"  trial wall time s: median {np.median(walls):.3f} mean {walls.mean():.3f} "
            f"p{PERCENTILE:.0f} {np.percentile(walls, PERCENTILE):.3f} max {walls.max():.3f}",
            f"  peak resident memory: main process {m.peak_main_mib:.0f} MiB, "
            f"largest worker {m.peak_worker_mib:.0f} MiB",
            f"  load average before {load_average(m.load_before)}, "
            f"after {load_average(m.load_after)}",
            "  the sweep's own wall time (its summary), divided:",
            *(f"  {line}" for line in m.division),
        ]
    )


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark sweeps and print their figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--workers", type=int, nargs="+", default=list(WORKER_COUNTS), help="worker counts"
    )
    parser.add_argument(
        "--keep", type=Path, default=None, help="keep the results under this (new) folder"
    )
    parser.add_argument(
        "--compare",
        type=Path,
        action="append",
        default=None,
        help="a trials.csv or a results folder to check the results against (repeatable; "
        "default: results/paper/report/trials.csv)",
    )
    parser.add_argument("overrides", nargs="*", help="extra overrides for every sweep")
    args = parser.parse_args(argv)
    if args.keep is not None and args.keep.exists():
        parser.error(f"--keep {args.keep}: exists already; name a new folder")
    root = args.keep or Path(tempfile.mkdtemp(prefix="casi-bench-sweep-"))
    print(f"machine: {platform_description()}")
    measured = []
    try:
        for workers in args.workers:
            m = run_sweep(root / f"workers_{workers}", workers, args.overrides)
            print(report(m), flush=True)
            measured.append(m)
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    print("summary:")
    for m in measured:
        print(report(m))
    one = next((m for m in measured if m.workers == 1), None)
    if one is not None:
        for m in measured:
            if m.workers > 1:
                print(f"speed-up {m.workers} workers vs 1: {one.wall_s / m.wall_s:.2f}x")
    for reference in args.compare or [COMMITTED_TRIALS]:
        if measured and reference.exists():
            print("\n".join(compare(measured[-1].results, reference)))


if __name__ == "__main__":
    main()
