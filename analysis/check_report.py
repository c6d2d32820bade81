"""Check that a committed report is what its records produce: rebuild it and compare.

Rebuilds the report from RECORDS (a raw or compact sweep directory) into a temporary directory
with ``python -m analysis``, using the options recorded in the committed report's
``analysis_run.json`` (if any), and compares:

* every text file (``.csv``, ``.md``, ``.tex``, ``.txt``, ``.json``) byte for byte, except
  :data:`NOT_COMPARED` (the provenance of the analysis run: command, time, machine, versions);
  for a differing file it reports the first differing lines;
* every figure (``.png``, ``.pdf``) only for existing and being non-empty in both (matplotlib's
  output may vary between versions and machines, so figures are regenerated but not compared);
* the file lists: a file the rebuild writes but the committed report lacks, or the reverse.

Usage::

    python -m analysis.check_report RECORDS REPORT_DIR [--max-lines N]

Exit status: 0 the report is reproduced; 1 a difference; 2 unusable input.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from analysis.__main__ import main as analysis_main
from analysis.report import MACHINE_FILE, RUN_FILE

TEXT_SUFFIXES = frozenset({".csv", ".md", ".tex", ".txt", ".json"})
FIGURE_SUFFIXES = frozenset({".png", ".pdf"})
NOT_COMPARED = frozenset({RUN_FILE, MACHINE_FILE})
"""Outputs that record the analysis run itself, not the records: never compared."""
MAX_LINES = 5
"""Differing lines reported per file by default."""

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

    @property
    def ok(self) -> bool:
        """Whether the committed report is reproduced."""
        return not self.differences


def compare_text(
    name: str, committed: str, rebuilt: str, max_lines: int = MAX_LINES
) -> FileDifference | None:
    """Compare two versions of a text file line by line.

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
        None if the contents are identical.
    """
    if committed == rebuilt:
        return None
    a, b = committed.splitlines(), rebuilt.splitlines()
    differing = [
        LineDifference(number, x, y)
        for number, (x, y) in enumerate(itertools.zip_longest(a, b), start=1)
        if x != y
    ]
    if not differing:  # same lines, different line endings or final newline
        return FileDifference(name, "differs in line endings or the final newline")
    reason = f"{len(differing)} differing line(s)"
    if len(a) != len(b):
        reason += f" ({len(a)} lines committed, {len(b)} rebuilt)"
    return FileDifference(name, reason, tuple(differing[:max_lines]), len(differing))


def _files(root: Path) -> dict[str, Path]:
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*")) if p.is_file()}


def compare_reports(
    committed: Path, rebuilt: Path, max_lines: int = MAX_LINES
) -> tuple[list[FileDifference], list[str], list[str]]:
    """Compare a committed report directory with a rebuilt one (module docstring).

    Parameters
    ----------
    committed, rebuilt
        The two report directories.
    max_lines
        Differing lines kept per file.

    Returns
    -------
    tuple
        (differences, text files compared, figures checked).
    """
    old, new = _files(committed), _files(rebuilt)
    differences: list[FileDifference] = []
    compared: list[str] = []
    figures: list[str] = []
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
            for label, path in (("committed", old[name]), ("rebuilt", new[name])):
                if path.stat().st_size == 0:
                    differences.append(FileDifference(name, f"the {label} figure is empty"))
            continue
        if suffix not in TEXT_SUFFIXES:
            continue
        compared.append(name)
        diff = compare_text(
            name,
            old[name].read_text(encoding="utf-8", errors="replace"),
            new[name].read_text(encoding="utf-8", errors="replace"),
            max_lines,
        )
        if diff is not None:
            differences.append(diff)
    return differences, compared, figures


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


def check_report(records: Path, report: Path, max_lines: int = MAX_LINES) -> ReportCheck:
    """Rebuild the report of ``records`` in a temporary directory and compare it with ``report``.

    Parameters
    ----------
    records
        The sweep directory (raw or compact) the report was built from.
    report
        The committed report directory.
    max_lines
        Differing lines kept per file.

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
    for path in (records, report):
        if not path.is_dir():
            raise FileNotFoundError(f"{path} is not a directory")
    arguments = recorded_arguments(report)
    with tempfile.TemporaryDirectory(prefix="check_report_") as tmp:
        out = Path(tmp) / "report"
        messages = io.StringIO()
        with contextlib.redirect_stdout(messages), contextlib.redirect_stderr(messages):
            status = analysis_main([str(records), "--out", str(out), *arguments])
        if status == 2:
            raise RuntimeError(f"the analysis refused {records}:\n{messages.getvalue()}")
        differences, compared, figures = compare_reports(report, out, max_lines)
    return ReportCheck(
        records=records,
        report=report,
        arguments=arguments,
        compared=tuple(compared),
        figures=tuple(figures),
        differences=tuple(differences),
        analysis_status=status,
    )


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
    parser.add_argument("records", type=Path, help="sweep directory, raw or compact")
    parser.add_argument("report", type=Path, help="the committed report directory")
    parser.add_argument(
        "--max-lines",
        type=_count,
        default=MAX_LINES,
        help=f"differing lines shown per file (default {MAX_LINES})",
    )
    args = parser.parse_args(argv)
    try:
        result = check_report(args.records, args.report, args.max_lines)
    except (FileNotFoundError, RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    if result.ok:
        print(
            f"{result.report} is reproduced from {result.records}: {len(result.compared)} text "
            f"files identical, {len(result.figures)} figures regenerated (not compared byte-wise)"
        )
        return EXIT_OK
    for difference in result.differences:
        print(difference.describe(), file=sys.stderr)
    print(
        f"error: {len(result.differences)} file(s) of {result.report} differ from the rebuild "
        f"from {result.records}",
        file=sys.stderr,
    )
    return EXIT_DIFFERENT


if __name__ == "__main__":
    sys.exit(main())
