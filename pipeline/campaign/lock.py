"""One writer per results folder: ``DIR/sweep.lock``, held while a sweep or a single trial runs.

The lock is an exclusive ``flock`` on the file, which the kernel releases when the holding
process ends in any way (SIGKILL included), so a lock can never outlive its holder on a local
filesystem (or on NFS with its lock service). The file also names the holder: pid, host, start
time and command. A second sweep into the folder refuses at once and says who holds it; a file
left by a holder that was killed names a process that no longer holds the lock: the next run
takes it over and says whose stale lock it was.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import stat
import sys
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import records
from pipeline.campaign.provenance import utc_now

#: Bytes of the lock file read to name its holder (the JSON of :class:`LockHolder` is short).
_HOLDER_BYTES = 65536


@dataclass(frozen=True)
class LockHolder:
    """Who holds (or held) a results folder's lock."""

    pid: int
    host: str
    started_at: str
    command: str

    def describe(self) -> str:
        """``pid 123 on host since 2026-...: python -m pipeline.run ...``."""
        return f"pid {self.pid} on {self.host} since {self.started_at}: {self.command}"


class LockRefused(RuntimeError):
    """``DIR/sweep.lock`` is not a regular file of the results folder (a symbolic link, a
    folder, a pipe ...): writing the holder's name into it would write through it."""

    def __init__(self, path: Path, what: str) -> None:
        super().__init__(
            f"{path} {what}, not a regular file; nothing was run. A lock is never written "
            "through a link: remove it (rm) and run again."
        )
        self.path = path


class ResultsLocked(RuntimeError):
    """The results folder is in use by another sweep or trial."""

    def __init__(self, path: Path, holder: LockHolder | None) -> None:
        who = "an unidentified process" if holder is None else holder.describe()
        super().__init__(
            f"{path.parent} is in use by another sweep or trial ({who}); nothing was run. "
            f"Wait for it to finish, or write to another results_dir."
        )
        self.path = path
        self.holder = holder


def _holder_of(fd: int) -> LockHolder | None:
    try:
        data = json.loads(os.pread(fd, _HOLDER_BYTES, 0).decode())
        return LockHolder(
            pid=int(data["pid"]),
            host=str(data["host"]),
            started_at=str(data["started_at"]),
            command=str(data["command"]),
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _me() -> LockHolder:
    return LockHolder(
        pid=os.getpid(),
        host=socket.gethostname(),
        started_at=utc_now(),
        command=" ".join([Path(sys.executable).name, *sys.argv]),
    )


def _open_lock(path: Path) -> int:
    """Open (or create) the lock file without following a symbolic link, and only if it is a
    regular file: another user's link to their own file would otherwise be truncated and
    overwritten with the holder's JSON. ``O_NONBLOCK`` keeps a named pipe from blocking the
    open; it does not change how a regular file is read or written.

    Raises
    ------
    LockRefused
        The path is a symbolic link or not a regular file.
    """
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as error:
        if path.is_symlink():
            raise LockRefused(path, f"is a symbolic link (to {os.readlink(path)})") from None
        if path.exists() and not path.is_file():
            raise LockRefused(path, "is not a file") from None
        raise LockRefused(path, f"cannot be opened ({error.strerror})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise LockRefused(path, "is a directory" if stat.S_ISDIR(mode) else "is a special file")
    return fd


@dataclass
class ResultsLock:
    """A held lock (:func:`acquire`); :meth:`release` gives it up."""

    path: Path
    fd: int
    stale: LockHolder | None
    """The holder named by a lock file that nobody held any more (a killed run), or None."""

    def release(self) -> None:
        """Remove the lock file, then let go of the lock (in that order: a process waiting on
        the old file finds it gone and starts over with a new one)."""
        if self.fd < 0:
            return
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        os.close(self.fd)
        self.fd = -1


def acquire(results_dir: Path) -> ResultsLock:
    """Take the lock of ``results_dir`` (creating the folder) or refuse at once.

    Raises
    ------
    ResultsLocked
        Another process holds it; the message names the holder.
    LockRefused
        ``DIR/sweep.lock`` is a symbolic link or not a regular file (it is never followed).
    """
    results_dir.mkdir(parents=True, exist_ok=True)
    path = results_dir / records.LOCK_FILE
    while True:
        fd = _open_lock(path)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder_of(fd)
            os.close(fd)
            raise ResultsLocked(path, holder) from None
        try:
            current = os.stat(path).st_ino
        except FileNotFoundError:
            current = -1
        if current != os.fstat(fd).st_ino:  # the holder released (and removed) it meanwhile
            os.close(fd)
            continue
        stale = _holder_of(fd)
        text = json.dumps(asdict(_me())).encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, text, 0)
        os.fsync(fd)
        return ResultsLock(path, fd, stale)


@contextlib.contextmanager
def holding(results_dir: Path) -> Iterator[ResultsLock]:
    """``with holding(DIR) as lock:`` the lock of ``DIR`` for the block (:func:`acquire`)."""
    lock = acquire(results_dir)
    try:
        yield lock
    finally:
        lock.release()
