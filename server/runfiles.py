"""Reading run files while their worker is still appending frames (HDF5 SWMR).

HDF5 shares one file structure, metadata and chunk caches among all handles a
process opens on the same file; with several handles refreshing at once a reader
can get a stale chunk (measured: frame 0's data returned for frame 39). So the
server reads each run file through a single shared handle, :class:`LiveRun`, handed
out by :class:`RunReaders` and used under its lock.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import h5py

from granflow_wire.encoding import encode_array, finite_or_none
from granflow_wire.schemas import STREAM_FIELD_NAMES
from solvers.errors import GranflowError
from solvers.runfile import file_libver, keep_frames

__all__ = ["LiveRun", "RunFileError", "RunReaders", "check_run_file", "seal", "settle"]

_PER_FRAME = ("t", "inlet", "V_pa", "h", "u", "v")


class RunFileError(GranflowError):
    """A run file that cannot be read as one (overwritten header, truncated); the message says which."""


_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_EOF_OFFSET = {0: (13, 24), 1: (13, 28), 2: (9, 12), 3: (9, 12)}
"""Superblock version: (offset of the "size of offsets" byte, offset of the base address)."""


def check_run_file(path: Path) -> None:
    """RunFileError unless ``path`` starts with an HDF5 superblock and is as long as that
    superblock says; for a file no writer is appending to.

    HDF5 retries reading a truncated file in SWMR mode for minutes, so files are checked
    before h5py opens them. The end-of-file address follows the base address (and, before
    superblock version 2, the free-space address) in the superblock.
    """
    with open(path, "rb") as f:
        head = f.read(64)
        size = os.fstat(f.fileno()).st_size
    if head[:8] != _SIGNATURE:
        raise RunFileError(f"the run file {path.name} is not an HDF5 file (its header is overwritten)")
    version = head[8]
    if version not in _EOF_OFFSET:
        raise RunFileError(f"the run file {path.name} has an unknown HDF5 superblock version {version}")
    size_at, base_at = _EOF_OFFSET[version]
    width = head[size_at]
    eof_at = base_at + 2 * width
    if width not in (4, 8) or len(head) < eof_at + width:
        raise RunFileError(f"the run file {path.name} has a damaged HDF5 superblock")
    eof = int.from_bytes(head[eof_at:eof_at + width], "little")
    if eof != 2 ** (8 * width) - 1 and size < eof:
        raise RunFileError(f"the run file {path.name} is truncated: {size} of its {eof} bytes are on disk")


class LiveRun:
    """A run file opened for reading in SWMR mode; every method takes the handle's lock."""

    def __init__(self, path: Path):
        self.lock = threading.Lock()
        self.file = h5py.File(path, "r", swmr=True)
        self.fields = [name for name in STREAM_FIELD_NAMES if name in self.file]
        """The per-frame fields this run file holds (h, u, v and the DEM's extra fields)."""
        self._datasets = [self.file[name] for name in dict.fromkeys((*_PER_FRAME, *self.fields))]
        self._datasets += list(self.file["diagnostics"].values())

    def refresh(self, writer_active: bool = True) -> int:
        """Number of frames that are complete on disk.

        While a writer is appending, a dataset's new extent can become visible before
        the frame's data, so only frames followed by a started frame count (the
        writer resizes for frame k + 1 only after flushing frame k). Once the
        writer has closed the file, every frame counts.
        """
        with self.lock:
            for ds in self._datasets:
                ds.refresh()
            n = min(ds.shape[0] for ds in self._datasets)
        return max(0, n - 1) if writer_active else n

    def last_time(self, n: int) -> float:
        """Simulated time of frame ``n - 1`` (0 when there is none), s."""
        with self.lock:
            return float(self.file["t"][n - 1]) if n else 0.0

    def frame(self, k: int, fields: Sequence[str]) -> dict[str, Any]:
        """Frame ``k`` as a JSON-ready :class:`~server.schemas.FrameEvent` dict."""
        with self.lock:
            f = self.file
            return {
                "index": k,
                "t": float(f["t"][k]),
                "V_pa": finite_or_none(f["V_pa"][k]),
                "inlet": bool(f["inlet"][k]),
                "diagnostics": {name: finite_or_none(ds[k]) for name, ds in f["diagnostics"].items()},
                "fields": {name: encode_array(f[name][k]) for name in fields},
            }

    def grid(self) -> dict[str, Any]:
        """x, y and solid as encoded arrays, and the names of the per-frame fields held."""
        with self.lock:
            grid: dict[str, Any] = {name: encode_array(self.file[name][:]) for name in ("x", "y", "solid")}
        return grid | {"fields": list(self.fields)}

    def close(self) -> None:
        with self.lock:
            self.file.close()


def seal(path: Path, frames: int) -> None:
    """Rewrite the run file of a writer that died: its first ``frames`` frames, in a file any
    HDF5 reader opens (a killed SWMR writer leaves the file marked as open for writing)."""
    sealing = path.with_name(path.name + ".sealing")
    with h5py.File(path, "r", swmr=True) as src, h5py.File(sealing, "w", libver=file_libver(path)) as dst:
        dst.attrs.update(src.attrs)
        for name in src:
            src.copy(src[name], dst, name=name)
        keep_frames(dst, frames)
    os.replace(sealing, path)


def _settle_in_child(path: Path, conn) -> None:
    try:
        readers = RunReaders()
        frames, t = readers.frames_on_disk(path, writer_active=True, missing_ok=False)
        seal(path, frames)
        conn.send(("ok", (frames, t)))
    except Exception as exc:  # noqa: BLE001 - reported as the job's error
        conn.send(("error", f"{type(exc).__name__}: {exc}"))


def settle(path: Path, timeout: float = 10.0) -> tuple[int, float]:
    """Seal the run file of a writer that died (:func:`seal` of its complete frames) and
    return (frames, t of the last); RunFileError if it is damaged or takes over ``timeout`` s.

    The file is checked first (:func:`check_run_file`), then read and rewritten in a forked
    child, so a file HDF5 would retry reading for minutes costs the start-up ``timeout`` s.
    """
    check_run_file(path)
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_settle_in_child, args=(path, send), daemon=True)
    child.start()
    send.close()
    try:
        if not receive.poll(timeout):
            raise RunFileError(f"the run file {path.name} could not be read within {timeout:g} s")
        kind, value = receive.recv()
    except EOFError:
        raise RunFileError(f"reading the run file {path.name} crashed its reader "
                           f"(exit code {child.exitcode})") from None
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receive.close()
        if child.exitcode != 0:
            path.with_name(path.name + ".sealing").unlink(missing_ok=True)
    if kind != "ok":
        raise RunFileError(f"the run file {path.name} is damaged: {value}")
    return value


class RunReaders:
    """The shared :class:`LiveRun` of each run file in use, opened on demand, closed when unused."""

    def __init__(self):
        self._lock = threading.Lock()
        self._open: dict[Path, list] = {}

    @contextmanager
    def open(self, path: Path) -> Iterator[LiveRun | None]:
        """The run file's shared reader, or None while no worker has created it in SWMR mode
        (a missing file is answered without HDF5: the stream follower of a job that has not
        started looks for it every 50 ms)."""
        with self._lock:
            entry = self._open.get(path)
            if entry is None and path.is_file():
                try:
                    entry = self._open[path] = [LiveRun(path), 0]
                except (OSError, KeyError):
                    entry = None
            if entry is not None:
                entry[1] += 1
        try:
            yield entry[0] if entry else None
        finally:
            if entry is not None:
                with self._lock:
                    entry[1] -= 1
                    if entry[1] == 0:
                        del self._open[path]
                        entry[0].close()

    def damage(self, path: Path) -> str | None:
        """Why the run file at ``path``, which no writer appends to any more, cannot be read
        (None if it can, or if there is none)."""
        if not path.is_file():
            return None
        try:
            check_run_file(path)
        except (RunFileError, OSError) as exc:
            return str(exc)
        with self.open(path) as run:
            return None if run is not None else f"the run file {path.name} cannot be opened by HDF5"

    def frames_on_disk(self, path: Path, writer_active: bool, missing_ok: bool = True) -> tuple[int, float]:
        """(complete frames, simulated time of the last one); (0, 0.0) if not readable yet
        (RunFileError instead unless ``missing_ok``)."""
        with self.open(path) as run:
            if run is None:
                if not missing_ok:
                    raise RunFileError(f"the run file {path.name} cannot be opened by HDF5")
                return 0, 0.0
            n = run.refresh(writer_active)
            return n, run.last_time(n)
