"""One server per data directory: an exclusive OS lock on ``<data dir>/server.lock``.

The lock is ``flock`` on an open file, so the kernel drops it when the holding process
dies, however it dies: a killed server never leaves a stale lock behind.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

__all__ = ["DataDirInUseError", "DataDirLock"]


class DataDirInUseError(RuntimeError):
    """Another granflow server holds the data directory."""


class DataDirLock:
    """Holds ``data_dir`` for this process from construction until :meth:`release`."""

    def __init__(self, data_dir: Path):
        self._fd: int | None = None
        data_dir.mkdir(parents=True, exist_ok=True)
        self.path = data_dir / "server.lock"
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise DataDirInUseError(
                f"data directory {data_dir} is in use by another granflow server (pid {holder}); "
                "stop it or give this one another data_dir"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the lock
            self._fd = None

    def __del__(self):
        self.release()
