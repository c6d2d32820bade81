"""Jobs of several trials: how the sweeper groups trials and how a worker runs a group (S9).

A launcher job costs about 0.2 s of Hydra composition and job set-up before its trial starts,
as much as a short trial itself. So the sweeper hands the launcher one job per *chunk* of
trials instead of one per trial, and a job runs its chunk's trials one after the other, each
with its own record exactly as before (resume, failure isolation and the manifest work per
trial):

* a chunk holds whole *units*: the trials that differ only in the planner (the three planners
  of one environment, behaviour and trial index), consecutive, so they run in one process and
  share the initial dataset and GP fit (S1.5, :func:`pipeline.loop.trial.initial_model`);
* chunk sizes follow guided self-scheduling: each chunk takes ``1 / (2 x workers)`` of the units
  still unassigned, so the first chunks are large (few jobs, little set-up) and the last ones
  small (every worker finishes at about the same time);
* the configs of a chunk's trials are the ones the sweeper composed and validated before any
  trial started, written to a chunk file next to the sweep's Hydra output; the job only names
  the file (``+chunk=PATH``), so no trial config is composed twice.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import records

#: Config key of a job that runs a chunk (added with ``+chunk=PATH`` by the sweeper).
CHUNK_KEY = "chunk"
#: Each chunk takes this share of the remaining units per worker (guided self-scheduling).
GUIDED_SHARE = 0.5
CHUNK_SCHEMA_VERSION = 1

T = TypeVar("T")


def units(keys: Sequence[Hashable]) -> list[list[int]]:
    """Indices grouped by equal ``keys``, groups in order of first appearance.

    Parameters
    ----------
    keys : sequence
        Per trial, what identifies its unit (its overrides without the planner).

    Returns
    -------
    list of list of int
        The trials of each unit, in their original order.
    """
    groups: dict[Hashable, list[int]] = {}
    for i, key in enumerate(keys):
        groups.setdefault(key, []).append(i)
    return list(groups.values())


def chunk_sizes(n_units: int, workers: int, max_units: int | None = None) -> list[int]:
    """Units per chunk, by guided self-scheduling (see the module docstring).

    Parameters
    ----------
    n_units : int
        Units to distribute.
    workers : int
        Jobs the launcher runs at once.
    max_units : int, optional
        Upper bound of a chunk (1: one unit per job).

    Returns
    -------
    list of int
        Positive sizes summing to ``n_units``, non-increasing.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if max_units is not None and max_units < 1:
        raise ValueError(f"max_units must be >= 1, got {max_units}")
    sizes, remaining = [], n_units
    while remaining > 0:
        size = max(1, math.ceil(remaining * GUIDED_SHARE / workers))
        if max_units is not None:
            size = min(size, max_units)
        sizes.append(size)
        remaining -= size
    return sizes


def chunks(
    items: Sequence[T], unit_keys: Sequence[Hashable], workers: int, max_units: int | None = None
) -> list[list[T]]:
    """``items`` cut into chunks of whole units, units kept together and in order."""
    groups = units(unit_keys)
    out: list[list[T]] = []
    start = 0
    for size in chunk_sizes(len(groups), workers, max_units):
        out.append([items[i] for group in groups[start : start + size] for i in group])
        start += size
    return out


def write_chunk(path: Path, trials: Sequence[tuple[Mapping[str, Any], Mapping[str, str]]]) -> Path:
    """Write the configs of a chunk's trials (resolved config, config-file sources), atomically."""
    payload = {
        "schema_version": CHUNK_SCHEMA_VERSION,
        "trials": [
            {"config": dict(config), "sources": dict(sources)} for config, sources in trials
        ],
    }
    records.write_bytes_atomic(path, records.json_text(payload).encode())
    return path


def read_chunk(path: Path) -> list[tuple[dict[str, Any], dict[str, str]]]:
    """The (config, sources) of every trial of a chunk file, in order."""
    try:
        payload = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: cannot read the chunk of trials ({error})") from error
    if payload.get("schema_version") != CHUNK_SCHEMA_VERSION:
        raise ValueError(f"{path}: chunk schema {payload.get('schema_version')!r}, expected 1")
    return [(t["config"], t["sources"]) for t in payload["trials"]]


def chunk_override(path: Path) -> str:
    """The override that makes a job run the chunk at ``path`` (quoted for Hydra's parser)."""
    # Hydra's quoted strings: a quote is escaped by a backslash, and only the backslashes
    # right before a quote or the closing quote are doubled.
    text = re.sub(r"(\\*)'", lambda m: m.group(1) * 2 + "\\'", str(path))
    text = re.sub(r"(\\+)$", lambda m: m.group(1) * 2, text)
    return f"+{CHUNK_KEY}='{text}'"
