"""A fresh clone stays clean: the README's audit command and ``make report`` leave no trace.

A newcomer runs the README's commands on a fresh clone; nothing they run to look at the
committed results may modify a tracked file or create an untracked one (``git status
--porcelain`` stays empty), or every later trial would record ``git_dirty: true``. The clone is
of the committed HEAD, as CI's is; the commands run with this interpreter.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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


def readme_command(module: str) -> list[str]:
    """The README's command line that runs ``python -m MODULE`` on the committed records."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    pattern = rf"^\.venv/bin/python -m {re.escape(module)} results/paper/records[^\n#]*"
    match = re.search(pattern, readme, re.M)
    assert match, f"the README shows no '{module}' command on results/paper/records"
    words = shlex.split(match.group(0))
    return [sys.executable, *words[1:]]


def test_readme_audit_command_leaves_the_clone_clean(clone: Path) -> None:
    command = readme_command("analysis.audit")
    assert "--out" not in command  # the command as a newcomer copies it
    done = subprocess.run(command, cwd=clone, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "collisions" in done.stdout
    assert porcelain(clone) == ""


def test_make_report_leaves_the_clone_clean(clone: Path) -> None:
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
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert porcelain(clone) == "", "make report changed or added files"
