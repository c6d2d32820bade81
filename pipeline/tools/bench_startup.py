"""Benchmark of a single trial's start-up (``make bench-startup``).

Runs the README's single trial, ``python -m pipeline.run env=env1 human=indep planner=casi_06
trial=0``, as a user would, ``--runs`` times, each into a fresh results folder, and prints the
median (and range) of

* **start-up**: from the process's spawn to the start of the trial (the record's
  ``provenance.started_at``, taken when ``run_trial`` begins): Python, imports, Hydra's
  composition, validation, the results folder's lock;
* **trial**: the trial itself (``summary.wall_time_s``: the initial dataset and GP fit, the
  planner's build, the steps);
* **after**: writing the record and the process's exit;
* the wall time of the whole command and its CPU time (user + sys of the process and the
  processes it waited for, less sensitive than wall time to other work on a shared machine),

with the load average before and after. It measures; it asserts nothing (docs/performance.md).
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import records
from pipeline.tools.machine import load_average

#: The README's single trial.
TRIAL = ("env=env1", "human=indep", "planner=casi_06", "trial=0")
RUNS = 5


@dataclass(frozen=True)
class StartupMeasurement:
    """One run of the single-trial command (seconds)."""

    startup: float
    trial: float
    total: float
    cpu: float
    nlp: str
    """How the trial evaluated its NLP (the record's ``nlp``), e.g. ``compiled 6/6``."""

    @property
    def after(self) -> float:
        """From the trial's end to the process's exit."""
        return self.total - self.startup - self.trial


def _nlp(record: records.TrialRecord) -> str:
    nlp = record.nlp
    if nlp is None:
        return "unknown"
    steps = nlp.compiled_steps + nlp.interpreted_steps
    return f"compiled {nlp.compiled_steps}/{steps}" + (f" ({nlp.reason})" if nlp.reason else "")


def run_once(results_dir: Path, overrides: Sequence[str]) -> StartupMeasurement:
    """Run the single trial once into ``results_dir`` and time it from its spawn."""
    command = [sys.executable, "-m", "pipeline.run", *TRIAL, f"results_dir={results_dir}"]
    results_dir.mkdir(parents=True)
    errors = results_dir / "stderr.txt"  # a file, not a pipe: nothing reads it while it runs
    with errors.open("w") as stderr:
        spawned, tic = time.time(), time.perf_counter()
        process = subprocess.Popen([*command, *overrides], stdout=subprocess.DEVNULL, stderr=stderr)
        _, status, usage = os.wait4(process.pid, 0)  # its own CPU time, and its children's
        total = time.perf_counter() - tic
    process.returncode = os.waitstatus_to_exitcode(status)
    paths = records.record_paths(results_dir)
    record = records.read_record(paths[0]) if len(paths) == 1 else None
    if process.returncode != 0 or record is None or record.summary is None:
        raise SystemExit(f"the trial failed (exit {process.returncode}):\n{errors.read_text()}")
    started = dt.datetime.fromisoformat(str(record.provenance.started_at)).timestamp()
    return StartupMeasurement(
        startup=started - spawned,
        trial=record.summary.wall_time_s,
        total=total,
        cpu=usage.ru_utime + usage.ru_stime,
        nlp=_nlp(record),
    )


def _figure(label: str, values: Sequence[float]) -> str:
    return (
        f"  {label:<9} median {statistics.median(values):6.2f} s "
        f"(min {min(values):.2f}, max {max(values):.2f})"
    )


def report(runs: Sequence[StartupMeasurement], load: Sequence[str]) -> list[str]:
    """The printed lines: one per figure, the NLP evaluation and the load averages."""
    return [
        f"single trial ({' '.join(TRIAL)}), {len(runs)} runs:",
        _figure("start-up", [r.startup for r in runs]),
        _figure("trial", [r.trial for r in runs]),
        _figure("after", [r.after for r in runs]),
        _figure("total", [r.total for r in runs]),
        _figure("CPU", [r.cpu for r in runs]),
        f"  NLP: {', '.join(sorted({r.nlp for r in runs}))}",
        f"  load average (1, 5, 15 min) before: {load[0]}; after: {load[1]}",
    ]


def main(argv: list[str] | None = None) -> None:
    """``python -m pipeline.tools.bench_startup [--runs N] [OVERRIDES...]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=RUNS, help="runs of the command (median)")
    parser.add_argument("overrides", nargs="*", help="extra overrides, e.g. codegen.mode=off")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs: expected an integer >= 1 (got {args.runs})")
    before = load_average(separator=", ")
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        for i in range(args.runs):
            runs.append(run_once(Path(tmp) / f"run_{i}", args.overrides))
    print("\n".join(report(runs, [before, load_average(separator=", ")])), flush=True)


if __name__ == "__main__":
    main()
