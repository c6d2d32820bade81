"""Check that a committed report is what its records produce: rebuild it and compare.

Rebuilds the report from RECORDS (a raw or compact sweep directory) into a temporary directory
with ``python -m analysis``, using the options recorded in the committed report's
``analysis_run.json`` (if any), or, with ``--writer``, with the given commands (any
``python -m MODULE ...`` that writes into ``--out DIR``), and compares:

* every text file (``.csv``, ``.md``, ``.tex``, ``.txt``, ``.json``) line by line, except
  :data:`NOT_COMPARED` (the provenance of the analysis run: command, time, machine, versions):
  the text between numbers exactly, every number within the relative tolerance
  :data:`REL_TOL` (or the absolute :data:`ABS_TOL`); for a differing file it reports the first
  differing lines;
* every figure (``.png``, ``.pdf``) only for existing in both and being non-empty in the
  committed report (matplotlib's output may vary between versions and machines, so figures are
  not compared): the rebuild draws each figure once and writes no image
  (:mod:`analysis.figure_files`), except with ``--update``, which copies them;
* the file lists: a file the rebuild writes but the committed report lacks, or the reverse.

Why a tolerance: numpy (and OpenBLAS) choose their kernels by the CPU's features, so another
x86-64 CPU can round the last bit of a float differently. The writers print floats at 12
significant digits (``records.FLOAT_DIGITS``), which such a difference reaches only when a value
lies within a few ulps of a rounding boundary; the tolerance (1e-9, a thousand times the 12th
digit and ten million times the differences seen between CPUs) accepts that case and still
catches any change of a result (docs/records.md, "Committed reports").

The check writes nothing into REPORT_DIR. With ``--update`` a report that differs is replaced
by its rebuild (differing and new files written, figures and the run's provenance rewritten,
files the rebuild no longer writes removed); a report that checks is left untouched.

Usage::

    python -m analysis.check_report RECORDS REPORT_DIR [--update] [--max-lines N]
    python -m analysis.check_report REPORT_DIR --writer "MODULE ARG..." [--writer ...] [--update]

A writer's command gets ``--out TMP`` appended, unless it names ``{out}`` itself (then
``{out}`` stands for the temporary directory, for a writer whose ``--out`` is a file).

Exit status: 0 the report is reproduced (or updated); 1 a difference; 2 unusable input.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import math
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from analysis.figure_files import drawing_only, encoding
from analysis.run_files import MACHINE_FILE, RUN_FILE

TEXT_SUFFIXES = frozenset({".csv", ".md", ".tex", ".txt", ".json"})
FIGURE_SUFFIXES = frozenset({".png", ".pdf"})
NOT_COMPARED = frozenset({RUN_FILE, MACHINE_FILE})
"""Outputs that record the analysis run itself, not the records: never compared."""
MAX_LINES = 5
"""Differing lines reported per file by default."""
REL_TOL = 1e-9
"""Relative tolerance of a number in a compared text file (module docstring says why)."""
ABS_TOL = 1e-12
"""Absolute tolerance: a quantity that is 0 on one CPU may be 1e-17 on another."""
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
"""A decimal number as the writers print it."""
PROGRESS = "analysis: "
"""How the analysis' progress lines begin (``analysis/__main__.py``)."""
OUT = "{out}"
"""Stands for the temporary output directory in a ``--writer`` command."""

EXIT_OK = 0
EXIT_DIFFERENT = 1
EXIT_INPUT = 2


@dataclass(frozen=True)
class LineDifference:
    """One differing line of a text file (1-based; None when one file has ended)."""

    line: int
    committed: str | None
    rebuilt: str | None


@dataclass(frozen=True)
class FileDifference:
    """A file of the report that the rebuild does not reproduce."""

    name: str
    reason: str
    lines: tuple[LineDifference, ...] = ()
    n_lines: int = 0
    """How many lines differ in all (``lines`` holds the first few)."""

    def describe(self) -> str:
        """Human-readable lines: the file, the reason, then the first differing lines."""
        out = [f"{self.name}: {self.reason}"]
        for d in self.lines:
            out.append(f"  line {d.line}:")
            out.append(f"    committed: {'<end of file>' if d.committed is None else d.committed}")
            out.append(f"    rebuilt:   {'<end of file>' if d.rebuilt is None else d.rebuilt}")
        if self.n_lines > len(self.lines):
            out.append(f"  ... {self.n_lines - len(self.lines)} more differing line(s)")
        return "\n".join(out)


@dataclass(frozen=True)
class ReportCheck:
    """Outcome of :func:`check_report`."""

    records: Path
    report: Path
    arguments: tuple[str, ...]
    compared: tuple[str, ...]
    """Text files compared byte for byte."""
    figures: tuple[str, ...]
    """Figures checked for existence and non-emptiness."""
    differences: tuple[FileDifference, ...] = field(default=())
    analysis_status: int = 0
    """Exit status of the rebuilding ``python -m analysis`` (1: audit disagreement)."""
    tolerated: tuple[str, ...] = ()
    """Compared text files that equal the rebuild only within :data:`REL_TOL`."""
    updated: tuple[str, ...] = ()
    """Files of the report written or removed by ``--update``."""

    @property
    def ok(self) -> bool:
        """Whether the committed report is reproduced."""
        return not self.differences


def same_numbers(committed: str, rebuilt: str) -> bool:
    """Whether two lines are the same text with the same numbers, within the tolerances.

    Parameters
    ----------
    committed, rebuilt
        The two lines.

    Returns
    -------
    bool
        True if the text between the numbers is identical and every pair of numbers is within
        :data:`REL_TOL` (relative) or :data:`ABS_TOL` (absolute) of each other.
    """
    if committed == rebuilt:
        return True
    if NUMBER.split(committed) != NUMBER.split(rebuilt):
        return False
    return all(
        a == b or math.isclose(float(a), float(b), rel_tol=REL_TOL, abs_tol=ABS_TOL)
        for a, b in zip(NUMBER.findall(committed), NUMBER.findall(rebuilt), strict=True)
    )


def compare_text(
    name: str, committed: str, rebuilt: str, max_lines: int = MAX_LINES
) -> FileDifference | None:
    """Compare two versions of a text file line by line, numbers within the tolerances.

    Parameters
    ----------
    name
        The file's name in the report (for the result).
    committed, rebuilt
        The two contents.
    max_lines
        How many differing lines to keep.

    Returns
    -------
    FileDifference or None
        None if the contents are identical, or equal within the tolerances
        (:func:`same_numbers`).
    """
    if committed == rebuilt:
        return None
    a, b = committed.splitlines(), rebuilt.splitlines()
    differing = [
        LineDifference(number, x, y)
        for number, (x, y) in enumerate(itertools.zip_longest(a, b), start=1)
        if x is None or y is None or not same_numbers(x, y)
    ]
    if not differing:  # the same lines, numbers within the tolerances

        def endings(text: str) -> tuple[bool, bool]:
            return text.endswith("\n"), "\r" in text

        if endings(committed) != endings(rebuilt):
            return FileDifference(name, "differs in line endings or the final newline")
        return None
    reason = f"{len(differing)} differing line(s)"
    if len(a) != len(b):
        reason += f" ({len(a)} lines committed, {len(b)} rebuilt)"
    return FileDifference(name, reason, tuple(differing[:max_lines]), len(differing))


def _files(root: Path) -> dict[str, Path]:
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*")) if p.is_file()}


def compare_reports(
    committed: Path, rebuilt: Path, max_lines: int = MAX_LINES, drawn: bool = False
) -> tuple[list[FileDifference], list[str], list[str], list[str]]:
    """Compare a committed report directory with a rebuilt one (module docstring).

    Parameters
    ----------
    committed, rebuilt
        The two report directories.
    max_lines
        Differing lines kept per file.
    drawn
        The rebuild drew its figures only (:mod:`analysis.figure_files`): its figure files are
        empty stand-ins, and only the committed ones must not be.

    Returns
    -------
    tuple
        (differences, text files compared, figures checked, text files that equal their
        rebuild only within the tolerances).
    """
    old, new = _files(committed), _files(rebuilt)
    differences: list[FileDifference] = []
    compared: list[str] = []
    figures: list[str] = []
    tolerated: list[str] = []
    for name in sorted(set(old) | set(new)):
        if Path(name).name in NOT_COMPARED:
            continue
        suffix = Path(name).suffix.lower()
        if name not in old:
            differences.append(FileDifference(name, "written by the rebuild, not committed"))
            continue
        if name not in new:
            differences.append(FileDifference(name, "committed, but the rebuild does not write it"))
            continue
        if suffix in FIGURE_SUFFIXES:
            figures.append(name)
            sides = [("committed", old[name])] + ([] if drawn else [("rebuilt", new[name])])
            for label, path in sides:
                if path.stat().st_size == 0:
                    differences.append(FileDifference(name, f"the {label} figure is empty"))
            continue
        if suffix not in TEXT_SUFFIXES:
            continue
        compared.append(name)
        a = old[name].read_text(encoding="utf-8", errors="replace")
        b = new[name].read_text(encoding="utf-8", errors="replace")
        diff = compare_text(name, a, b, max_lines)
        if diff is not None:
            differences.append(diff)
        elif a != b:
            tolerated.append(name)
    return differences, compared, figures, tolerated


def update_report(
    committed: Path, rebuilt: Path, differences: Sequence[FileDifference]
) -> list[str]:
    """Replace a committed report that differs from its rebuild by the rebuild (I/O).

    Writes the differing and the new files, every figure and the run's provenance
    (:data:`NOT_COMPARED`), and removes the files the rebuild no longer writes; text files that
    equal their rebuild (within the tolerances) are left as they are, so that an update after
    a real change does not also rewrite the last digits of every other file.

    Parameters
    ----------
    committed, rebuilt
        The report directory and its rebuild.
    differences
        What :func:`compare_reports` found; nothing is written when it is empty.

    Returns
    -------
    list of str
        The files written or removed (relative to ``committed``).
    """
    if not differences:
        return []
    old, new = _files(committed), _files(rebuilt)
    differing = {d.name for d in differences}
    changed: list[str] = []
    for name, path in new.items():
        suffix = Path(name).suffix.lower()
        if name in differing or suffix in FIGURE_SUFFIXES or Path(name).name in NOT_COMPARED:
            target = committed / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
            changed.append(name)
    for name, path in old.items():
        if name not in new and name in differing:
            path.unlink()
            changed.append(name)
    return sorted(changed)


def recorded_arguments(report: Path) -> tuple[str, ...]:
    """The analysis options recorded in ``REPORT_DIR/analysis_run.json`` (none if absent).

    Parameters
    ----------
    report
        The committed report directory.

    Returns
    -------
    tuple of str
        Options to pass after ``RECORDS --out TMP``.

    Raises
    ------
    ValueError
        If the file exists but has no list of string ``arguments``.
    """
    path = report / RUN_FILE
    if not path.is_file():
        return ()
    arguments = json.loads(path.read_text(encoding="utf-8")).get("arguments", [])
    if not isinstance(arguments, list) or not all(isinstance(a, str) for a in arguments):
        raise ValueError(f"{path}: 'arguments' must be a list of strings")
    return tuple(arguments)


def writer_command(writer: str, out: Path) -> list[str]:
    """The command line of a ``--writer`` (module docstring) that writes into ``out``.

    Parameters
    ----------
    writer
        ``"MODULE ARG..."``, optionally with ``{out}`` in its arguments.
    out
        The temporary output directory.

    Returns
    -------
    list of str
        ``python -m MODULE ARG... [--out out]`` with this interpreter.

    Raises
    ------
    ValueError
        If ``writer`` names no module.
    """
    words = shlex.split(writer)
    if not words:
        raise ValueError("--writer: empty command")
    if any(OUT in w for w in words):
        words = [w.replace(OUT, str(out)) for w in words]
    else:
        words += ["--out", str(out)]
    return [sys.executable, "-m", *words]


def _rebuild(
    records: Path,
    report: Path,
    build: Callable[[Path], int],
    arguments: tuple[str, ...],
    max_lines: int,
    update: bool,
) -> ReportCheck:
    if not report.is_dir():
        raise FileNotFoundError(f"{report} is not a directory")
    with tempfile.TemporaryDirectory(prefix="check_report_") as tmp:
        out = Path(tmp) / "report"
        # Figures are not compared: the rebuild only draws them, unless they are to be copied.
        with encoding() if update else drawing_only():
            status = build(out)
        differences, compared, figures, tolerated = compare_reports(
            report, out, max_lines, drawn=not update
        )
        updated = update_report(report, out, differences) if update else []
    return ReportCheck(
        records=records,
        report=report,
        arguments=arguments,
        compared=tuple(compared),
        figures=tuple(figures),
        differences=tuple(differences),
        analysis_status=status,
        tolerated=tuple(tolerated),
        updated=tuple(updated),
    )


class _Messages(io.StringIO):
    """The rebuild's output, kept for an error message; its progress lines (``analysis: ...``,
    :data:`PROGRESS`) also passed on to ``stream``, each after the report's name (the checks of
    ``make report`` run side by side)."""

    def __init__(self, report: Path, stream: TextIO | None) -> None:
        super().__init__()
        self.report, self.stream, self.pending = report, stream, ""

    def write(self, text: str) -> int:
        self.pending += text
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            if self.stream is not None and line.startswith(PROGRESS):
                print(f"{self.report}: {line}", file=self.stream, flush=True)
        return super().write(text)


def check_report(
    records: Path,
    report: Path,
    max_lines: int = MAX_LINES,
    update: bool = False,
    progress: TextIO | None = None,
) -> ReportCheck:
    """Rebuild the report of ``records`` in a temporary directory and compare it with ``report``.

    Parameters
    ----------
    records
        The sweep directory (raw or compact) the report was built from.
    report
        The committed report directory.
    max_lines
        Differing lines kept per file.
    update
        Replace a differing report by its rebuild (:func:`update_report`).
    progress
        Where the rebuild's progress lines go (none if None; its other output is kept for an
        error message only).

    Returns
    -------
    ReportCheck
        The differences (empty if the report is reproduced), what was compared, and the exit
        status of the rebuild.

    Raises
    ------
    FileNotFoundError
        If ``records`` or ``report`` is not a directory.
    RuntimeError
        If the analysis refuses the records (exit status 2); its messages are included.
    """
    if not records.is_dir():
        raise FileNotFoundError(f"{records} is not a directory")
    arguments = recorded_arguments(report) if report.is_dir() else ()

    # Here, not at the top: a check of --writer commands needs none of the analysis' imports.
    from analysis.__main__ import main as analysis_main

    def build(out: Path) -> int:
        messages = _Messages(report, progress)
        with contextlib.redirect_stdout(messages), contextlib.redirect_stderr(messages):
            status = analysis_main([str(records), "--out", str(out), *arguments])
        if status == 2:
            raise RuntimeError(f"the analysis refused {records}:\n{messages.getvalue()}")
        return status

    return _rebuild(records, report, build, arguments, max_lines, update)


def check_written(
    report: Path, writers: Sequence[str], max_lines: int = MAX_LINES, update: bool = False
) -> ReportCheck:
    """Rebuild a committed output folder with its writers' commands and compare (module
    docstring, ``--writer``).

    Parameters
    ----------
    report
        The committed folder.
    writers
        ``"MODULE ARG..."`` commands, run in turn (in a subprocess, from the current directory)
        into one temporary folder.
    max_lines
        Differing lines kept per file.
    update
        Replace a differing folder by its rebuild (:func:`update_report`).

    Returns
    -------
    ReportCheck
        As :func:`check_report`; ``records`` is ``report`` and ``arguments`` the writers.

    Raises
    ------
    FileNotFoundError
        If ``report`` is not a directory.
    RuntimeError
        If a writer exits with a non-zero status; its output is included.
    ValueError
        If a writer names no module.
    """
    for writer in writers:  # a writer that names no module fails before any writer runs
        writer_command(writer, report)

    def build(out: Path) -> int:
        for writer in writers:
            command = writer_command(writer, out)
            done = subprocess.run(command, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                raise RuntimeError(
                    f"'python -m {writer}' exited with {done.returncode}:\n"
                    f"{done.stdout[-2000:]}{done.stderr[-2000:]}"
                )
        return 0

    return _rebuild(report, report, build, tuple(writers), max_lines, update)


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m analysis.check_report RECORDS REPORT_DIR`` (module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.check_report", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "paths",
        type=Path,
        nargs="+",
        metavar="RECORDS REPORT_DIR",
        help="the sweep directory (raw or compact) and its committed report; with --writer "
        "only the committed folder",
    )
    parser.add_argument(
        "--writer",
        action="append",
        default=[],
        metavar="'MODULE ARG...'",
        help="rebuild with 'python -m MODULE ARG... --out TMP' instead of python -m analysis "
        "(repeatable; {out} in ARG stands for TMP)",
    )
    parser.add_argument(
        "--update",
        action="store_true",
        help="replace a report that differs by its rebuild (a report that checks is untouched)",
    )
    parser.add_argument(
        "--max-lines",
        type=_count,
        default=MAX_LINES,
        help=f"differing lines shown per file (default {MAX_LINES})",
    )
    args = parser.parse_args(argv)
    wanted = 1 if args.writer else 2
    if len(args.paths) != wanted:
        parser.error(
            "expected REPORT_DIR with --writer" if args.writer else "expected RECORDS REPORT_DIR"
        )
    started = time.perf_counter()
    print(f"check_report: checking {args.paths[-1]} ...", flush=True)
    try:
        if args.writer:
            result = check_written(args.paths[0], args.writer, args.max_lines, args.update)
            source = " and ".join(f"'python -m {w}'" for w in args.writer)
        else:
            records, report = args.paths
            result = check_report(records, report, args.max_lines, args.update, sys.stdout)
            source = str(result.records)
    except (FileNotFoundError, RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    took = f" ({time.perf_counter() - started:.0f} s)"
    tolerated = (
        f" ({len(result.tolerated)} of them equal within the relative tolerance {REL_TOL:g}: "
        f"{', '.join(result.tolerated)})"
        if result.tolerated
        else ""
    )
    if result.ok:
        print(
            f"{result.report} is reproduced from {source}: {len(result.compared)} text "
            f"files identical{tolerated}, {len(result.figures)} figures drawn (not "
            f"compared byte-wise); nothing written{took}"
        )
        return EXIT_OK
    for difference in result.differences:
        print(difference.describe(), file=sys.stderr)
    if result.updated:
        print(
            f"{result.report} updated from {source}: {len(result.differences)} file(s) differed; "
            f"wrote or removed {', '.join(result.updated)}{took}"
        )
        return EXIT_OK
    print(
        f"error: {len(result.differences)} file(s) of {result.report} differ from the rebuild "
        f"from {source}; nothing was written (--update, or make report UPDATE=1, replaces them)"
        f"{took}",
        file=sys.stderr,
    )
    return EXIT_DIFFERENT


if __name__ == "__main__":
    sys.exit(main())
