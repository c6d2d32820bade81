"""Reading and writing records, trajectories and manifests (file I/O; numpy and stdlib only).

Every file is written atomically: to a temporary file ``.<name>.<random>.tmp`` in the same
folder, flushed to disk, then renamed over the target, so a process killed at any instant leaves
either the old file, or the new one, or a temporary file (:func:`records.layout.leftover_files`),
never a torn file. A trial writes ``trajectory.npz`` first and ``record.json`` last.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from records.codec import RecordError
from records.layout import MANIFEST_FILE, RECORD_FILE, TEMP_SUFFIX, TRAJECTORY_FILE
from records.schema import Manifest, Trajectory, TrialRecord

FILE_MODE = 0o644
"""Permissions of written files (``mkstemp`` creates them owner-only)."""


def json_text(document: Any) -> str:
    """Canonical text of a JSON document: strict JSON (no NaN), sorted keys, one space indent."""
    return json.dumps(document, indent=1, sort_keys=True, allow_nan=False)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (module docstring); creates missing folders."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_json(path: Path) -> Any:
    """Decode a JSON file; a missing, unreadable or malformed file is a :class:`RecordError`."""
    try:
        text = path.read_text(encoding="utf-8")
    except IsADirectoryError:
        raise RecordError(path, "is a directory, not a file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise RecordError(path, f"cannot be read ({error})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise RecordError(path, f"is not valid JSON ({error})") from None


def write_record(directory: Path, record: TrialRecord) -> Path:
    """Write ``directory/record.json`` atomically; call it after :func:`write_trajectory`."""
    path = directory / RECORD_FILE
    write_bytes_atomic(path, json_text(record.to_json()).encode())
    return path


def read_record(path: Path) -> TrialRecord:
    """Read and check one ``record.json`` against the schema.

    Raises
    ------
    RecordError
        The file is missing, not a file, not JSON, or does not follow the schema.
    """
    return TrialRecord.from_json(read_json(path), path)


def write_trajectory(directory: Path, trajectory: Trajectory) -> Path:
    """Write ``directory/trajectory.npz`` (compressed) atomically."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **trajectory.arrays)  # type: ignore[arg-type]  # numpy's stub
    path = directory / TRAJECTORY_FILE
    write_bytes_atomic(path, buffer.getvalue())
    return path


def read_trajectory(path: Path) -> Trajectory:
    """Read and check one ``trajectory.npz``.

    Raises
    ------
    RecordError
        The file is missing, not an ``.npz``, or lacks an array or has one of the wrong shape.
    """
    if not path.is_file():
        raise RecordError(path, "is missing" if not path.exists() else "is not a file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError) as error:
        raise RecordError(path, f"cannot be read as .npz ({error})") from None
    except Exception as error:  # zipfile and zlib raise their own errors on a corrupt archive
        raise RecordError(
            path, f"cannot be read as .npz ({type(error).__name__}: {error})"
        ) from None
    return Trajectory.from_arrays(arrays, path)


def write_manifest(results_dir: Path, manifest: Manifest) -> Path:
    """Write ``results_dir/manifest.json`` atomically."""
    path = results_dir / MANIFEST_FILE
    write_bytes_atomic(path, json_text(manifest.to_json()).encode())
    return path


def read_manifest(results_dir: Path) -> Manifest | None:
    """Read ``results_dir/manifest.json``; None if there is none.

    Raises
    ------
    RecordError
        The manifest exists but cannot be read or does not follow the schema.
    """
    path = results_dir / MANIFEST_FILE
    if not path.exists():
        return None
    return Manifest.from_json(read_json(path), path)
