"""A record's git_dirty flag: any change git reports, untracked new configs included."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from pipeline.campaign.provenance import git_state

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(root: Path, *args: str) -> None:
    subprocess.run(["git", *args], cwd=root, check=True, capture_output=True)


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "config", "user.email", "t@example.org")
    _git(tmp_path, "config", "user.name", "t")
    (tmp_path / ".gitignore").write_text("results/\n")
    (tmp_path / "conf").mkdir()
    (tmp_path / "conf" / "a.yaml").write_text("x: 1\n")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "init")
    return tmp_path


def test_clean_checkout_is_not_dirty(repo: Path) -> None:
    state = git_state(repo)
    assert state["git_dirty"] is False and len(state["git_commit"]) == 40


def test_an_untracked_config_makes_the_checkout_dirty(repo: Path) -> None:
    (repo / "conf" / "cautious.yaml").write_text("name: cautious\n")
    assert git_state(repo)["git_dirty"] is True


def test_ignored_results_do_not(repo: Path) -> None:
    (repo / "results").mkdir()
    (repo / "results" / "record.json").write_text("{}")
    assert git_state(repo)["git_dirty"] is False


def test_an_edited_tracked_file_does(repo: Path) -> None:
    (repo / "conf" / "a.yaml").write_text("x: 2\n")
    assert git_state(repo)["git_dirty"] is True


def test_outside_a_checkout_both_are_unknown(tmp_path: Path) -> None:
    assert git_state(tmp_path / "nowhere") == {"git_commit": None, "git_dirty": None}
