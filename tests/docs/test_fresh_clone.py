"""A fresh clone stays clean: the README's documented commands leave no trace.

A newcomer runs the README's commands on a fresh clone: the audit, ``make report`` (which checks
every committed report against its rebuild and writes nothing), ``analysis.animate`` on a
committed compact record without ``--out``, and a single trial; nothing they run may modify a
tracked file or create an untracked one (``git status --porcelain`` stays empty), or every later
trial would record ``git_dirty: true``. The clone is of the committed HEAD, as CI's is; the
commands run with this interpreter, in this file's order (the trial comes last and its record
must say ``git_dirty: false``).
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.analysis.test_portable_reports import restricted_environment

REPO = Path(__file__).resolve().parents[2]
PAPER_RECORDS = REPO / "results" / "paper" / "records"

pytestmark = pytest.mark.skipif(
    not (PAPER_RECORDS / "compact.json").is_file() or shutil.which("git") is None,
    reason="needs git and the committed paper records",
)


def porcelain(root: Path) -> str:
    """``git status --porcelain`` of ``root`` (tracked changes and untracked, unignored files)."""
    return subprocess.run(
        ["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True, check=True
    ).stdout


@pytest.fixture(scope="module")
def clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh clone of the committed HEAD."""
    target = tmp_path_factory.mktemp("clone") / "repo"
    subprocess.run(["git", "clone", "-q", str(REPO), str(target)], check=True)
    assert porcelain(target) == ""
    return target


def readme_command(module: str, first: str = "results/paper/records") -> list[str]:
    """The README's command line that runs ``python -m MODULE FIRST...`` (comment left out)."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    pattern = rf"^\.venv/bin/python -m {re.escape(module)} {re.escape(first)}[^\n#]*"
    match = re.search(pattern, readme, re.M)
    assert match, f"the README shows no '{module} {first}' command"
    words = shlex.split(match.group(0))
    return [sys.executable, *words[1:]]


def without_out(command: list[str]) -> list[str]:
    """``command`` without its ``--out FILE`` (the default output is what is tested)."""
    if "--out" not in command:
        return command
    at = command.index("--out")
    return command[:at] + command[at + 2 :]


def test_readme_audit_command_leaves_the_clone_clean(clone: Path) -> None:
    command = readme_command("analysis.audit")
    assert "--out" not in command  # the command as a newcomer copies it
    done = subprocess.run(command, cwd=clone, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "collisions" in done.stdout
    assert porcelain(clone) == ""


def test_make_report_on_another_cpus_float_paths_checks_and_leaves_the_clone_clean(
    clone: Path,
) -> None:
    """``make report`` checks every committed report of the paper's runs, here with numpy's SIMD
    dispatch restricted and OpenBLAS on other kernels and one thread
    (tests/analysis/test_portable_reports.py): a CPU unlike the one the reports were made on."""
    env, _ = restricted_environment()
    # The venv of this checkout stands in for the clone's (-o: do not build .venv there).
    done = subprocess.run(
        [
            "make",
            "--no-print-directory",
            "report",
            f"PY={sys.executable}",
            "-o",
            ".venv/.installed",
        ],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert porcelain(clone) == "", "make report changed or added files"
    assert "nothing written" in done.stdout, done.stdout[-3000:]


def test_animate_without_out_writes_beside_the_compact_record(clone: Path) -> None:
    command = without_out(readme_command("analysis.animate", "results/paper/records"))
    done = subprocess.run(command, cwd=clone, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    written = sorted((clone / "results" / "paper" / "records" / "animations").iterdir())
    assert [p.suffix for p in written] == [".gif", ".png"], written
    assert porcelain(clone) == "", "analysis.animate left files in the tree"


def test_readme_single_trial_leaves_the_clone_clean_and_records_a_clean_tree(clone: Path) -> None:
    command = readme_command("pipeline.run", "env=env1")
    assert "trial=0" in command and "-m" not in command[3:]  # one trial, as documented
    results = next(w.split("=", 1)[1] for w in command if w.startswith("results_dir="))
    done = subprocess.run(command, cwd=clone, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    (record,) = (clone / results).rglob("record.json")
    assert f"{record.relative_to(clone)}: ok" in done.stdout
    assert porcelain(clone) == "", "the trial left files in the tree"
    # Everything that ran before it in this module left the tree clean, so the record says so.
    provenance = json.loads(record.read_text(encoding="utf-8"))["provenance"]
    assert provenance["git_dirty"] is False, provenance
