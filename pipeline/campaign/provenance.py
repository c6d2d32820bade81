"""Where a record came from: code version, packages, machine, time (issue: trial record)."""

from __future__ import annotations

import functools
import platform
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from records import utc_now as utc_now  # re-exported: the campaign's timestamps

#: Distributions whose versions every record lists.
TRACKED_PACKAGES = (
    "casadi",
    "numpy",
    "scipy",
    "pandas",
    "pymunk",
    "hydra-core",
    "omegaconf",
    "hydra-joblib-launcher",
    "matplotlib",
)

REPO_ROOT = Path(__file__).resolve().parents[2]


def _git(*args: str, root: Path = REPO_ROOT) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def git_state(root: Path) -> dict[str, Any]:
    """Git commit and dirty flag of the checkout at ``root``.

    Dirty means any change ``git status`` reports: a modified or staged tracked file, or an
    untracked file git does not ignore (a new ``conf/human/*.yaml`` changes what a sweep runs
    as much as an edit does). Results directories, virtual environments and caches are ignored
    by git (``.gitignore``), so they do not make the tree dirty. Both are None outside a git
    checkout.
    """
    commit = _git("rev-parse", "HEAD", root=root)
    status = _git("status", "--porcelain", "--untracked-files=normal", root=root)
    return {"git_commit": commit, "git_dirty": bool(status) if status is not None else None}


@functools.cache
def code_version() -> dict[str, Any]:
    """:func:`git_state` of the checkout the code runs from (cached per process)."""
    return git_state(REPO_ROOT)


def provenance_warning(state: dict[str, Any]) -> str | None:
    """What a sweep says at its start when its records cannot name the code that made them:
    no git commit (git missing, or not a checkout) or a working tree with uncommitted changes.

    Parameters
    ----------
    state : dict
        :func:`git_state` (``git_commit``, ``git_dirty``).

    Returns
    -------
    str or None
        The warning, or None when the commit is known and the tree clean.
    """
    if state.get("git_commit") is None:
        return (
            f"provenance: no git commit for {REPO_ROOT} (git is not on PATH, fails, or this is "
            "not a git checkout); every record and the manifest get git_commit null and the "
            "report will say the code version is unknown"
        )
    if state.get("git_dirty"):
        return (
            f"provenance: the working tree at {REPO_ROOT} has uncommitted changes; the records "
            f"name commit {state['git_commit']} with git_dirty true, which does not reproduce them"
        )
    return None


@functools.cache
def environment_info() -> dict[str, Any]:
    """Package versions, Python and platform (cached per process)."""
    packages: dict[str, str | None] = {}
    for name in TRACKED_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    return {
        "packages": packages,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "hostname": socket.gethostname(),
    }
