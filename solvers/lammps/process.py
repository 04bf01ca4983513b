"""A LAMMPS run on MPI ranks driven through a pipe: commands in on stdin, replies on stdout.

``lmp`` reads its input on rank 0 and broadcasts every line to the other ranks, so a
launcher (``mpirun -np N lmp``) fed line by line runs any number of ranks from a plain
Python process, without mpi4py in the driver: ``granflow run``, HTTP workers and the envs
all drive LAMMPS the same way. After each batch of commands the driver sends
``print <marker>`` and reads LAMMPS's screen output up to the marker; an ``ERROR`` line or
the end of the output raises :class:`LammpsError` with LAMMPS's message. Per-atom state
comes back as a text dump in a private temporary directory (``/dev/shm`` when available),
gathered to rank 0 by LAMMPS's ``write_dump``.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import GranflowError

__all__ = ["LammpsError", "LammpsProcess", "DUMP_COLUMNS", "read_dump"]

DUMP_COLUMNS = ("id", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz", "radius",
                "mass")
"""Per-atom columns of every dump granflow writes and reads."""
_MARKER = "GRANFLOW_READY"


class LammpsError(GranflowError, RuntimeError):
    """LAMMPS stopped with an error (its message is in the text)."""


DUMP_DIGITS = 10
"""Significant digits of the dumped floats: 0.05 um at 0.5 m, far below any observation
cell; the text parses 4x faster than at full precision (the driver's largest cost)."""


def dump_command(path: str | Path) -> str:
    """``write_dump`` of every atom, sorted by id, at :data:`DUMP_DIGITS` digits."""
    return (f"write_dump all custom {path} {' '.join(DUMP_COLUMNS)} "
            f"modify sort id format float %.{DUMP_DIGITS}g")


def read_dump(path: str | Path) -> dict[str, np.ndarray]:
    """A LAMMPS text dump of :data:`DUMP_COLUMNS` as arrays (id int64; pos, vel, omg (n, 3);
    radius, mass (n,)) plus its timestep."""
    text = Path(path).read_text()
    head, _, body = text.partition("ITEM: ATOMS")
    lines = head.split("\n")
    step = int(lines[lines.index("ITEM: TIMESTEP") + 1])
    columns, _, rows = body.partition("\n")
    names = columns.split()
    if tuple(names) != DUMP_COLUMNS:
        raise ValueError(f"{path}: dump columns {names} are not granflow's {list(DUMP_COLUMNS)}")
    values = np.fromstring(rows, sep=" ").reshape(-1, len(names))
    return {"step": step, "id": values[:, 0].astype(np.int64), "pos": values[:, 1:4],
            "vel": values[:, 4:7], "omg": values[:, 7:10], "radius": values[:, 10],
            "mass": values[:, 11]}


class LammpsProcess:
    """One LAMMPS run (``argv`` from :meth:`LammpsConfig.launch_command`); close() ends it.

    ``busy_s`` accumulates the wall time spent waiting for LAMMPS (its work plus the pipe).
    """

    def __init__(self, argv: Sequence[str], timeout: float | None = None):
        self._dir = tempfile.TemporaryDirectory(prefix="granflow-lammps-",
                                                dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
        self.workdir = Path(self._dir.name)
        self.busy_s = 0.0
        self._dumps = 0
        try:
            self._proc = subprocess.Popen(list(argv), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT, text=True, bufsize=1,
                                          cwd=self.workdir)
        except FileNotFoundError as err:
            self._dir.cleanup()
            raise LammpsError(f"cannot start LAMMPS ({argv[0]} not found): install it with "
                              'pip install "granflow[lammps]" or set the launcher/executable') from err
        self.run(["print 'granflow: LAMMPS started'"])

    def run(self, commands: Sequence[str]) -> list[str]:
        """Execute ``commands``; returns LAMMPS's screen lines, raises :class:`LammpsError`."""
        if self._proc.poll() is not None:
            raise LammpsError("the LAMMPS process has already ended")
        start = time.perf_counter()
        try:
            self._proc.stdin.write("\n".join(commands) + f"\nprint {_MARKER}\n")
            self._proc.stdin.flush()
        except BrokenPipeError:
            pass
        out: list[str] = []
        while True:
            line = self._proc.stdout.readline()
            if not line:
                self._proc.wait()
                raise LammpsError(self._failure(out))
            if line.strip() == _MARKER:
                break
            if line.startswith("ERROR"):
                out.append(line)
                self.close()
                raise LammpsError(self._failure(out))
            out.append(line)
        self.busy_s += time.perf_counter() - start
        return out

    @staticmethod
    def _failure(out: list[str]) -> str:
        errors = [ln.strip() for ln in out if "ERROR" in ln]
        tail = errors or [ln.strip() for ln in out[-5:]]
        return "LAMMPS stopped: " + " | ".join(tail)

    def write_file(self, name: str, text: str) -> str:
        """Write ``text`` into the run's private directory; returns the path LAMMPS reads."""
        (self.workdir / name).write_text(text)
        return name

    def gather(self, t: float) -> dict[str, np.ndarray]:
        """Every atom's state at simulated time ``t``, gathered to rank 0 and read back
        (see :func:`read_dump`)."""
        self._dumps += 1
        path = self.workdir / "state.dump"
        self.run([dump_command(path.name)])
        return read_dump(path)

    def close(self) -> None:
        """End LAMMPS and remove the temporary directory."""
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            try:
                proc.stdin.close()
            except OSError:
                pass
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc is not None:
            proc.stdout.close()
        self._dir.cleanup()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
