"""The sweep manifest: every trial an experiment expects (docs/design.md, "The sweep manifest")."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import records
from pipeline.provenance import code_version, utc_now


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


def read_manifest(results_dir: Path) -> records.Manifest:
    """Read ``DIR/manifest.json``; raises FileNotFoundError, or ValueError naming the path."""
    manifest = records.read_manifest(Path(results_dir))
    if manifest is None:
        raise FileNotFoundError(
            f"{Path(results_dir) / records.MANIFEST_FILE}: no manifest "
            "(was a sweep started in this directory?)"
        )
    return manifest
