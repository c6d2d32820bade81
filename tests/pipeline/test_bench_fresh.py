"""make bench-fresh's timing (pipeline.tools.bench_fresh): the shell that make runs every recipe
line through logs each line once, with its level, time and status, and the parts sum only the
top-level lines (a sub-make's lines are inside the line that ran it)."""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
from pathlib import Path

import pytest

from pipeline.tools.bench_fresh import Line, part_of, parts, read_log, write_timing_shell

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")

MAKEFILE = """\
all:
\t@echo "make venv: upgrading pip"; sleep 0.2
\t@python3 -c "print('compiling')" # pipeline.tools.nlp_cache build
\t$(MAKE) --no-print-directory report
report:
\t@sleep 0.3; echo "check_report: ok"
fail:
\t@exit 3
"""


def _make(tmp_path: Path, target: str) -> tuple[int, list[Line]]:
    (tmp_path / "Makefile").write_text(MAKEFILE)
    shell = write_timing_shell(tmp_path / "timing-shell")
    log = tmp_path / "timing.tsv"
    env = {k: v for k, v in os.environ.items() if not k.startswith("MAKE")}
    env["BENCH_FRESH_LOG"] = str(log)
    done = subprocess.run(
        ["make", "-s", target, f"SHELL={shell}"], cwd=tmp_path, env=env, capture_output=True
    )
    return done.returncode, read_log(log)


def test_every_recipe_line_is_timed_once_and_the_sub_make_is_not_counted_twice(
    tmp_path: Path,
) -> None:
    status, lines = _make(tmp_path, "all")
    assert status == 0
    commands = [(line.level, part_of(line.command)) for line in lines]
    # make gives its recipe lines MAKELEVEL 1, a sub-make's lines 2.
    assert commands == [(1, "venv"), (1, "compile"), (2, "reports"), (1, "reports")]
    assert all(line.status == 0 and line.end >= line.start for line in lines)
    totals = parts(lines)
    nested = next(line for line in lines if line.level == 2)
    outer = next(line for line in lines if line.level == 1 and part_of(line.command) == "reports")
    assert totals["reports"] == pytest.approx(outer.seconds)  # not outer + nested
    assert outer.seconds >= nested.seconds >= 0.3
    assert totals["venv"] >= 0.2 and totals["sweep"] == 0.0


def test_a_failing_line_keeps_its_status(tmp_path: Path) -> None:
    status, lines = _make(tmp_path, "fail")
    assert status != 0
    assert [line.status for line in lines] == [3]
    assert part_of(lines[0].command) == "other"


def test_the_benchmarks_load_average_and_cpu_lines() -> None:
    """pipeline.tools.machine: what every benchmark prints about its machine."""
    from pipeline.tools.machine import cpu_description, load_average, platform_description

    assert load_average((1.0, 0.5, 0.25)) == "1.00 0.50 0.25"
    assert load_average((1.0, 0.5, 0.25), separator=", ") == "1.00, 0.50, 0.25"
    assert len(load_average().split()) == 3
    assert cpu_description().endswith(f"{os.cpu_count()} cores, Python {platform.python_version()}")
    expected = f"{platform.platform()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    assert platform_description() == expected


def test_every_line_of_the_real_venv_recipe_is_counted_as_venv() -> None:
    """``make venv``'s own lines (printed by ``make -n -B``, which runs none of them) all land in
    the "venv" part: its bytecode warm-up imports ``pipeline.run``, which names the sweep."""
    repo = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items() if not k.startswith("MAKE")}
    printed = subprocess.run(
        ["make", "-n", "-B", ".venv/.installed"],
        cwd=repo,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    assert any("pipeline.run" in line for line in printed)  # the line this test is about
    assert {line: part_of(line) for line in printed} == {line: "venv" for line in printed}
