"""The sweep manifest: every trial an experiment expects (docs/design.md, "The sweep manifest")."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pipeline import record as rec
from pipeline.config import TrialKey
from pipeline.provenance import code_version, utc_now

MANIFEST_FILE = "manifest.json"
SUMMARY_FILE = "sweep_summary.json"


def write_manifest(results_dir: Path, experiment: str, keys: Iterable[TrialKey]) -> Path:
    """Write ``DIR/manifest.json`` atomically, listing every expected trial in sweep order."""
    manifest = {
        "schema_version": rec.SCHEMA_VERSION,
        "experiment": experiment,
        "created_at": utc_now(),
        "git_commit": code_version()["git_commit"],
        "trials": [
            {"env": k.env, "human": k.human, "planner": k.planner, "trial": k.trial} for k in keys
        ],
    }
    path = Path(results_dir) / MANIFEST_FILE
    rec.write_bytes_atomic(path, rec.to_json_text(manifest).encode())
    return path


def read_manifest(results_dir: Path) -> dict[str, Any]:
    """Read ``DIR/manifest.json``; raises FileNotFoundError or ValueError with the path."""
    path = Path(results_dir) / MANIFEST_FILE
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as error:
        raise FileNotFoundError(
            f"{path}: no manifest (was a sweep started in this directory?)"
        ) from error
    except ValueError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from error
    if not isinstance(data, dict) or not isinstance(data.get("trials"), list):
        raise ValueError(f"{path}: not a manifest (no 'trials' list)")
    return data
