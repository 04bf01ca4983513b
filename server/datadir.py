"""One server per data directory: an exclusive OS lock on the directory itself.

The lock is ``flock`` on an open descriptor of the data directory, held for the
server's lifetime, so the kernel drops it when the holding process dies, however it
dies (a killed server never leaves a stale lock), and deleting ``server.lock`` (which
only records the holder's pid, for the refusal message) does not release it.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from solvers.errors import GranflowError

__all__ = ["DataDirInUseError", "DataDirLock"]


class DataDirInUseError(GranflowError, RuntimeError):
    """Another granflow server holds the data directory."""


class DataDirLock:
    """Holds ``data_dir`` for this process from construction until :meth:`release`."""

    def __init__(self, data_dir: Path):
        self._fds: list[int] = []
        data_dir.mkdir(parents=True, exist_ok=True)
        self.path = data_dir / "server.lock"
        directory = os.open(data_dir, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(directory, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(directory)
            raise DataDirInUseError(
                f"data directory {data_dir} is in use by another granflow server (pid {self._holder()}); "
                "stop it or give this one another data_dir"
            ) from None
        self._fds.append(directory)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        self._fds.append(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)

    def _holder(self) -> str:
        try:
            return self.path.read_text(errors="replace").strip()[:32] or "unknown"
        except OSError:
            return "unknown"

    def release(self) -> None:
        while self._fds:
            os.close(self._fds.pop())  # closing the directory's descriptor drops the lock

    def __del__(self):
        self.release()
