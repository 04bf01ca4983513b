"""The LAMMPS tests need the ``lammps[mpi]`` extra (``pip install "granflow[lammps]"``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from solvers.lammps.config import default_executable, default_launcher


def _available() -> bool:
    exe = Path(default_executable())
    return exe.exists() and Path(default_launcher().split()[0]).exists()


def pytest_collection_modifyitems(config, items):
    if _available():
        return
    skip = pytest.mark.skip(reason='LAMMPS not installed (pip install "granflow[lammps]")')
    for item in items:
        if "tests/lammps" in str(item.fspath).replace("\\", "/"):
            item.add_marker(skip)
