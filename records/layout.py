"""Where a sweep's files lie under its results folder, and the names that build those paths.

Layout (docs/design.md)::

    DIR/manifest.json                                     the sweep's expected trials
    DIR/sweep_summary.json                                written when a sweep ends
    DIR/sweep.lock                                        held while a sweep or trial writes
    DIR/<env>/<human>/<planner>/trial_<kk>/record.json    one trial (kk zero-padded to 2)
    DIR/<env>/<human>/<planner>/trial_<kk>/trajectory.npz its sub-step trajectory
    DIR/<env>/<human>/<planner>/trial_<kk>/.running       while a worker runs the trial

Names (environment, behaviour, planner, experiment) become path components, so each must be a
safe identifier (:data:`NAME_PATTERN`): no separator, no ``..``, no leading dot; and every path
built here is checked to stay inside the results folder.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path

from records.schema import TrialKey

RECORD_FILE = "record.json"
TRAJECTORY_FILE = "trajectory.npz"
MANIFEST_FILE = "manifest.json"
SUMMARY_FILE = "sweep_summary.json"
LOCK_FILE = "sweep.lock"
RUNNING_FILE = ".running"
"""A worker's marker of the trial it is running: pid and host (:mod:`pipeline.campaign.record`)."""
TEMP_SUFFIX = ".tmp"
"""Atomic writes go to ``.<name>.<random>.tmp`` in the target's folder, then are renamed."""

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
"""Environment, behaviour, planner and experiment names: letters, digits, ``_`` and ``-``,
starting with a letter or digit, at most 64 characters."""
NAME_RULE = "a name of letters, digits, '_' and '-' (starting with a letter or digit, <= 64)"


class LayoutError(ValueError):
    """A name that is not a safe identifier, or a path that would leave the results folder."""


def name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a path component (None if it can).

    Parameters
    ----------
    name : object
        An environment, behaviour, planner or experiment name.

    Returns
    -------
    str or None
        The rule it breaks, or None.
    """
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        return f"must be {NAME_RULE}"
    return None


def inside(root: str | os.PathLike[str], path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` lies in ``root``, both lexically and after resolving symbolic links."""
    root_path, target = Path(root), Path(path)
    if not target.is_relative_to(root_path) or ".." in target.relative_to(root_path).parts:
        return False
    return target.resolve().is_relative_to(root_path.resolve())


def trial_dir(results_dir: str | os.PathLike[str], key: TrialKey) -> Path:
    """``DIR/<env>/<human>/<planner>/trial_<kk>``: the one place a trial's files go.

    Parameters
    ----------
    results_dir : path
        The results folder of the sweep.
    key : TrialKey
        The trial.

    Returns
    -------
    Path

    Raises
    ------
    LayoutError
        A name that is not a safe identifier, a negative trial, or a path outside
        ``results_dir`` (a symbolic link leading out of it).
    """
    for part, name in (("env", key.env), ("human", key.human), ("planner", key.planner)):
        problem = name_problem(name)
        if problem is not None:
            raise LayoutError(f"{part} name {name!r} {problem}")
    if isinstance(key.trial, bool) or not isinstance(key.trial, int) or key.trial < 0:
        raise LayoutError(f"trial must be a non-negative integer, got {key.trial!r}")
    path = Path(results_dir) / key.env / key.human / key.planner / f"trial_{key.trial:02d}"
    if not inside(results_dir, path):
        raise LayoutError(f"{path} lies outside the results folder {results_dir}")
    link = first_link(results_dir, path)
    if link is not None:
        raise LayoutError(
            f"{link} is a symbolic link (to {os.readlink(link)}); a trial's files are written "
            f"only where its folder lies, never through a link: remove {link}"
        )
    return path


def first_link(root: str | os.PathLike[str], path: str | os.PathLike[str]) -> Path | None:
    """The first component of ``path`` below ``root`` that is a symbolic link, or None.

    ``root`` itself may be a link (a results folder on another disk); below it, the resolved
    path must be the lexical one, or a link ``trial_01 -> trial_00`` would make one trial
    overwrite its sibling's files.
    """
    current = Path(root)
    for part in Path(path).relative_to(root).parts:
        current = current / part
        if current.is_symlink():
            return current
    return None


def record_paths(results_dir: str | os.PathLike[str]) -> list[Path]:
    """Every ``record.json`` of the layout under ``results_dir``, sorted (files or not)."""
    return sorted(Path(results_dir).glob(f"*/*/*/trial_*/{RECORD_FILE}"))


def leftover_files(results_dir: str | os.PathLike[str]) -> list[Path]:
    """Temporary files of atomic writes and running markers under ``results_dir``, sorted.

    While no sweep holds the folder's lock, each is a leftover of a process that was killed
    mid-write or mid-trial.
    """
    root = Path(results_dir)
    patterns: Iterable[str] = (
        f".*{TEMP_SUFFIX}",
        f"*/*/*/trial_*/.*{TEMP_SUFFIX}",
        f"*/*/*/trial_*/{RUNNING_FILE}",
    )
    return sorted({p for pattern in patterns for p in root.glob(pattern)})
