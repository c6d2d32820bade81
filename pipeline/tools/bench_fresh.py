"""Benchmark of ``make reproduce`` on a fresh machine, in its parts (``make bench-fresh``).

A new user clones the repository and runs ``make reproduce``: a virtual environment is built
from ``requirements.lock``, the planners' NLP libraries are compiled into an empty cache, the
1350-trial sweep runs, its records are compacted and every committed report is checked (its
rebuild replaces the paper's). This command does exactly that, once:

1. ``git clone`` of the committed HEAD into a temporary folder (uncommitted changes are not
   measured: the clone is what a user gets);
2. ``make reproduce JOBS=N`` there, with ``CASI_NLP_CACHE`` pointing at an empty folder (the
   machine's own cache is left alone) and every recipe line run through a timing shell
   (``SHELL=...``, which make passes down to its sub-makes): each line's start, end, exit status
   and ``MAKELEVEL`` are logged;
3. the top-level lines are summed into parts: **venv** (``make venv``: pip), **compile**
   (``pipeline.tools.nlp_cache build``), **sweep** (``pipeline.run -m``), **compaction**
   (``analysis.compact``), **reports** (the ``make report`` that follows) and **other**, and
   printed with the total wall time, the machine and its load average before and after.

What it cannot make fresh: pip reads the registries this machine reaches (their download
time is in "venv", a local mirror's is shorter than the internet's), and the operating system's
page cache may hold the compiler. It measures; it asserts nothing (docs/performance.md).
``--warm-cache DIR`` uses an existing NLP cache instead (the parts without the compile);
``--keep`` keeps the clone and the log.

Usage::

    python -m pipeline.tools.bench_fresh [--jobs N] [--warm-cache DIR] [--keep]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pipeline.tools.machine import cpu_description, load_average

REPO = Path(__file__).resolve().parents[2]
#: The timing shell: runs the recipe line with bash and appends one tab-separated log line.
TIMING_SHELL = """#!/bin/bash
start=$(date +%s.%N)
/bin/bash "$@"
status=$?
end=$(date +%s.%N)
command="${@: -1}"
printf '%s\\t%s\\t%s\\t%s\\t%s\\n' "${MAKELEVEL:-0}" "$start" "$end" "$status" \\
  "${command//$'\\n'/ }" >> "$BENCH_FRESH_LOG"
exit $status
"""
#: The parts of a reproduce, each with the substrings that name its recipe lines (first match).
PARTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("venv", ("-m venv", "pip install", "touch .venv", "make venv", "test -x", '-c "import ')),
    ("compile", ("pipeline.tools.nlp_cache",)),
    ("sweep", ("pipeline.run",)),
    ("compaction", ("analysis.compact",)),
    ("reports", (" report", "check_report")),
)


@dataclass(frozen=True)
class Line:
    """One timed recipe line."""

    level: int
    start: float
    end: float
    status: int
    command: str

    @property
    def seconds(self) -> float:
        return self.end - self.start


def part_of(command: str) -> str:
    """The part a recipe line belongs to (:data:`PARTS`), else ``other``."""
    for name, needles in PARTS:
        if any(n in command for n in needles):
            return name
    return "other"


def read_log(path: Path) -> list[Line]:
    """The timing shell's log (:data:`TIMING_SHELL`)."""
    lines = []
    for text in path.read_text(encoding="utf-8").splitlines():
        level, start, end, status, command = text.split("\t", 4)
        lines.append(Line(int(level), float(start), float(end), int(status), command))
    return lines


def parts(lines: Sequence[Line]) -> dict[str, float]:
    """Seconds per part, over the top-level lines (a sub-make's lines are inside its parent's)."""
    totals = {name: 0.0 for name, _ in PARTS} | {"other": 0.0}
    top = min((line.level for line in lines), default=0)
    for line in lines:
        if line.level == top:
            totals[part_of(line.command)] += line.seconds
    return totals


def write_timing_shell(path: Path) -> Path:
    """Write the executable timing shell (:data:`TIMING_SHELL`) at ``path``."""
    path.write_text(TIMING_SHELL)
    path.chmod(0o755)
    return path


def _format(seconds: float) -> str:
    minutes, rest = divmod(seconds, 60)
    return f"{seconds:7.1f} s  ({int(minutes)} min {rest:04.1f} s)"


def run(jobs: int, warm_cache: Path | None, keep: bool) -> int:
    """Clone, run ``make reproduce`` with timing, print the parts. Returns make's exit status."""
    work = Path(tempfile.mkdtemp(prefix="bench-fresh-"))
    clone, log, shell = work / "repo", work / "timing.tsv", work / "timing-shell"
    write_timing_shell(shell)
    cache = warm_cache if warm_cache is not None else work / "nlp-cache"
    print(f"bench-fresh: machine {cpu_description()}; load average {load_average()}")
    print(f"bench-fresh: cloning {REPO} (HEAD) into {clone}", flush=True)
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=clone, capture_output=True, text=True
    ).stdout.strip()
    env = {**os.environ, "CASI_NLP_CACHE": str(cache), "BENCH_FRESH_LOG": str(log)}
    env.pop("VIRTUAL_ENV", None)
    command = ["make", "--no-print-directory", "reproduce", f"JOBS={jobs}", f"SHELL={shell}"]
    what = "a warm NLP cache " + str(cache) if warm_cache is not None else "an empty NLP cache"
    print(f"bench-fresh: {' '.join(command[:4])} at {head}, {what}; output in {work}/make.log")
    began = time.perf_counter()
    with (work / "make.log").open("w") as out:
        status = subprocess.run(command, cwd=clone, env=env, stdout=out, stderr=subprocess.STDOUT)
    total = time.perf_counter() - began
    print(f"bench-fresh: make reproduce exited {status.returncode}; load average {load_average()}")
    lines = read_log(log) if log.is_file() else []
    for name, seconds in parts(lines).items():
        print(f"  {name:<11}{_format(seconds)}")
    print(f"  {'total':<11}{_format(total)}")
    if status.returncode != 0:
        print(f"bench-fresh: make failed; the last lines of {work}/make.log:", file=sys.stderr)
        print("\n".join((work / "make.log").read_text().splitlines()[-20:]), file=sys.stderr)
    if keep or status.returncode != 0:
        print(f"bench-fresh: kept {work}")
    else:
        shutil.rmtree(work, ignore_errors=True)
    return status.returncode


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.tools.bench_fresh", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 2, help="make's JOBS")
    parser.add_argument("--warm-cache", type=Path, default=None, help="an existing NLP cache")
    parser.add_argument("--keep", action="store_true", help="keep the clone and the log")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs: {args.jobs} is not a number of workers >= 1")
    if args.warm_cache is not None and not args.warm_cache.is_dir():
        parser.error(f"--warm-cache: {args.warm_cache} is not a directory")
    return run(args.jobs, args.warm_cache, args.keep)


if __name__ == "__main__":
    raise SystemExit(main())
