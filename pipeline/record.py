"""The trial record on disk (docs/design.md, "The trial record").

A trial directory holds ``trajectory.npz`` (written first) and ``record.json`` (written last).
Both are written atomically (write to a temporary file in the same directory, then rename), so a
trial killed at any instant leaves either no record or a complete one, never a torn file. The
presence of ``record.json`` with ``status == "ok"`` and the same ``config_hash`` is what marks a
trial done for a resumed sweep.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA_VERSION = 1
RECORD_FILE = "record.json"
TRAJECTORY_FILE = "trajectory.npz"
STATUS_OK = "ok"
STATUS_FAILED = "failed"
#: Permissions of written files (mkstemp creates them owner-only).
RECORD_MODE = 0o644

#: Config keys that do not change what a trial computes (where it is written, how it is
#: launched), so they are left out of the config hash.
BOOKKEEPING_KEYS = frozenset(
    {"results_dir", "experiment_name", "hydra", "workers", "progress", "n_trials"}
)


def trial_dir(
    results_dir: str | os.PathLike[str], env: str, human: str, planner: str, trial: int
) -> Path:
    """Deterministic location of one trial: ``DIR/<env>/<human>/<planner>/trial_<kk>``."""
    return Path(results_dir) / env / human / planner / f"trial_{int(trial):02d}"


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _finite_or_none(obj: Any) -> Any:
    """Replace NaN/inf by None so the file is strict JSON (readable by any tool)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_none(v) for v in obj]
    return obj


def to_json_text(obj: Any) -> str:
    """Canonical JSON text of a record (strict JSON, sorted keys)."""
    plain = json.loads(json.dumps(obj, default=_json_default))
    return json.dumps(_finite_or_none(plain), indent=1, sort_keys=True, allow_nan=False)


def config_hash(config: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a resolved config, bookkeeping keys left out."""
    relevant = {k: v for k, v in config.items() if k not in BOOKKEEPING_KEYS}
    text = json.dumps(relevant, sort_keys=True, separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def write_bytes_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, RECORD_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_trajectory(directory: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """Write the sub-step trajectory as compressed ``.npz``, atomically."""
    import io

    buf = io.BytesIO()
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    np.savez_compressed(buf, **payload)  # type: ignore[arg-type]  # numpy's stub types **kwds wrongly
    path = directory / TRAJECTORY_FILE
    write_bytes_atomic(path, buf.getvalue())
    return path


def write_record(directory: Path, record: Mapping[str, Any]) -> Path:
    """Write ``record.json`` atomically; call it after :func:`write_trajectory`."""
    path = directory / RECORD_FILE
    write_bytes_atomic(path, to_json_text(record).encode())
    return path


def read_record(directory: Path) -> dict[str, Any] | None:
    """Return the record of a trial directory, or None if absent or unreadable (torn/corrupt)."""
    path = Path(directory) / RECORD_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_done(directory: Path, expected_hash: str, with_trajectory: bool = True) -> bool:
    """True iff the trial has an ``ok`` record computed from the same config (resume rule).

    ``with_trajectory``: the trial stores its sub-step trajectory (``loop.store_trajectory``),
    so the file must be there too.
    """
    record = read_record(directory)
    return (
        record is not None
        and record.get("status") == STATUS_OK
        and record.get("config_hash") == expected_hash
        and (not with_trajectory or (Path(directory) / TRAJECTORY_FILE).is_file())
    )


#: Record fields that measure time or place, not what the trial computed.
VOLATILE_KEYS = frozenset(
    {"provenance", "plan_time", "plan_time_mean", "wall_time_s", "planner_build_time_s"}
)


def strip_volatile(obj: Any) -> Any:
    """A copy of a record without timings, timestamps and provenance (for determinism checks)."""
    if isinstance(obj, Mapping):
        return {k: strip_volatile(v) for k, v in obj.items() if k not in VOLATILE_KEYS}
    if isinstance(obj, list | tuple):
        return [strip_volatile(v) for v in obj]
    return obj
