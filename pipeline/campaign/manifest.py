"""The sweep manifest: every trial an experiment expects (docs/design.md, "The sweep manifest").

A sweep into a folder that already has a manifest is the same sweep resumed (or extended by more
trials) only if it has the same experiment name and the same shared config
(:func:`manifest_conflicts`); otherwise it would mix two studies in one folder, and it refuses
unless told to overwrite (``hydra.sweeper.overwrite=true``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import records
from pipeline.campaign.provenance import code_version, utc_now

#: Config keys that place a trial in the grid; a sweep may add trials along them.
TRIAL_AXES = frozenset({"env", "human", "planner", "trial"})


def shared_config(configs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The top-level config entries all ``configs`` share (bookkeeping keys left out)."""
    if not configs:
        return {}
    common = records.common_config(configs)
    return {k: v for k, v in common.items() if k not in records.BOOKKEEPING_KEYS}


def new_manifest(
    experiment: str, keys: Iterable[records.TrialKey], config: Mapping[str, Any] | None = None
) -> records.Manifest:
    """The manifest of a sweep that starts now, listing ``keys`` in sweep order."""
    return records.Manifest(
        schema_version=records.SCHEMA_VERSION,
        experiment=experiment,
        created_at=utc_now(),
        git_commit=code_version()["git_commit"],
        trials=tuple(keys),
        config=None if config is None else dict(config),
    )


def manifest_conflicts(old: records.Manifest, new: records.Manifest) -> list[str]:
    """How ``new`` differs from the manifest already in the folder, beyond the trials it adds.

    Parameters
    ----------
    old : records.Manifest
        The folder's manifest.
    new : records.Manifest
        The manifest of the sweep about to start.

    Returns
    -------
    list of str
        ``experiment ('smoke' -> 'tiny')`` and the differing keys of the shared config
        (entries that only one side shares, and the grid axes, are not compared). Empty if the
        sweep continues the folder's study.
    """
    out = []
    if old.experiment != new.experiment:
        out.append(f"experiment ({old.experiment!r} -> {new.experiment!r})")
    if old.config is not None and new.config is not None:
        shared = (set(old.config) & set(new.config)) - TRIAL_AXES
        differences = records.config_differences(
            {k: old.config[k] for k in shared}, {k: new.config[k] for k in shared}
        )
        if differences:
            out.append(records.describe_differences(differences))
    return out


def merged(old: records.Manifest, new: records.Manifest) -> records.Manifest:
    """``new`` extended by the trials of ``old`` it does not list: the folder's whole grid."""
    trials = (*old.trials, *(k for k in new.trials if k not in set(old.trials)))
    config = new.config
    if old.config is not None and new.config is not None:
        config = records.common_config([new.config, old.config])
    return dataclasses.replace(new, trials=trials, config=config)


def read_manifest(results_dir: Path) -> records.Manifest:
    """Read ``DIR/manifest.json``; raises FileNotFoundError, or ValueError naming the path."""
    manifest = records.read_manifest(Path(results_dir))
    if manifest is None:
        raise FileNotFoundError(
            f"{Path(results_dir) / records.MANIFEST_FILE}: no manifest "
            "(was a sweep started in this directory?)"
        )
    return manifest
