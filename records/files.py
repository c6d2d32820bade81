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
import stat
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


MAX_JSON_BYTES = 256 * 2**20
"""Largest JSON document read (record, manifest, chunk, summary). A full record of a 50-step
trial is well under 10 MB; a larger file is not one of ours, and reading it whole (a link to
``/dev/zero``, say) would only exhaust the reader's memory."""
MAX_NPZ_BYTES = 2**30
"""Largest ``trajectory.npz`` read (a 50-step trajectory is about 100 kB)."""


def read_regular(path: Path, limit: int) -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``limit`` bytes.

    The file is opened with ``O_NONBLOCK`` (a named pipe would block an ordinary open until a
    writer comes, forever) and checked with ``fstat`` on the open descriptor (what was checked
    is what is read); at most ``limit + 1`` bytes are ever read.

    Raises
    ------
    RecordError
        Missing, a directory, a pipe or device, larger than ``limit``, or unreadable.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise RecordError(path, "is missing") from None
    except IsADirectoryError:
        raise RecordError(path, "is a directory, not a file") from None
    except OSError as error:
        raise RecordError(path, f"cannot be read ({error.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise RecordError(path, "is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise RecordError(path, "is not a regular file (a pipe, socket or device); not read")
        if info.st_size > limit:
            raise RecordError(path, f"has {info.st_size} bytes, more than the {limit} read")
        with os.fdopen(os.dup(fd), "rb") as handle:
            data = handle.read(limit + 1)
    except OSError as error:
        raise RecordError(path, f"cannot be read ({error.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > limit:  # it grew while being read
        raise RecordError(path, f"has more than the {limit} bytes read")
    return data


def _no_constant(token: str) -> Any:
    raise ValueError(f"{token} is not a JSON number (the writer never emits it)")


def read_json(path: Path) -> Any:
    """Decode a JSON file; a missing, unreadable, oversized, non-regular or malformed file is
    a :class:`RecordError` (:func:`read_regular`), and so is a ``NaN`` or ``Infinity`` token,
    which strict JSON, and our writer (:func:`json_text`), never has."""
    data = read_regular(path, MAX_JSON_BYTES)
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_no_constant)
    except UnicodeDecodeError as error:
        raise RecordError(path, f"cannot be read ({error})") from None
    except json.JSONDecodeError as error:
        raise RecordError(path, f"is not valid JSON ({error})") from None
    except (ValueError, RecursionError) as error:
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
    data = read_regular(path, MAX_NPZ_BYTES)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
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
