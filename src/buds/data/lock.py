"""One writer per file or output folder: an advisory lock (``fcntl.flock``) on a ``.lock`` file beside it.

The lock file records its holder (pid, host, command line), so a second writer is told who holds it. The kernel
releases the lock when the holder exits or is killed, so a stale ``.lock`` file left behind by a kill never blocks
anyone; a normal exit removes it. A lock taken on a file that was removed meanwhile is retried on the new one.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
from pathlib import Path

from buds.errors import LockError


def lock_path(target: str | os.PathLike) -> Path:
    """``data.hdf5`` -> ``data.hdf5.lock``; a folder ``DIR`` -> ``DIR/.lock``."""
    target = Path(target)
    return target / ".lock" if target.is_dir() else target.with_name(target.name + ".lock")


class WriterLock:
    """Hold the write lock of ``target`` for a ``with`` block.

    Raises:
        LockError: another process holds it; the message names the holder.
    """

    def __init__(self, target: str | os.PathLike):
        self.target = Path(target)
        self.path = lock_path(target)
        self._fd: int | None = None

    def __enter__(self) -> WriterLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_holder(fd)
                os.close(fd)
                raise LockError(
                    f"{self.target}: another buds process is writing it ({holder}); wait for it to finish or stop it"
                ) from None
            try:
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    break  # still the file at the path: the lock is ours
            except FileNotFoundError:
                pass
            os.close(fd)  # the holder removed it between our open and our lock: take the new one
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(holder_info()).encode())
        os.fsync(fd)
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            self.path.unlink(missing_ok=True)  # while still holding it, so no one locks a removed file unnoticed
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def holder_info() -> dict:
    """Who this process is: pid, host and command line."""
    return {"pid": os.getpid(), "host": socket.gethostname(), "command": " ".join(sys.argv)}


def _read_holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        info = {}
    if not info:
        return "holder unknown"
    return f"pid {info.get('pid')} on {info.get('host')}: {info.get('command')}"
