"""numba's threading layer for granflow's parallel kernels: TBB, which survives fork().

numba's default choice on Linux is GNU OpenMP unless TBB can be loaded, and GNU OpenMP
is not fork-safe: once a process has run a parallel kernel, a forked child that runs
one aborts ("fork() called from a process already using GNU OpenMP"). That is what
``multiprocessing``'s default start method does, e.g. ``gymnasium.make_vec(...,
vectorization_mode="async")`` after the parent stepped an env. TBB is fork-safe and
as fast for granflow's kernels (``benchmarks/threading_layer.py``).

The ``tbb`` wheel (a granflow dependency) installs ``libtbb.so.12`` into the
environment's ``lib/`` directory, which the dynamic loader does not search, so numba's
TBB extension fails to load and numba silently falls back to OpenMP. :func:`use_fork_safe_layer`
loads the library by its path first (numba's extension then finds it already loaded)
and asks numba for a fork-safe layer, through ``NUMBA_THREADING_LAYER`` when numba is not
imported yet (so ``import solvers`` does not import numba, and child processes inherit the
choice). A threading layer the user chose (``NUMBA_THREADING_LAYER``) is left alone.
"""

from __future__ import annotations

import ctypes
import os
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["FORK_SAFE_LAYER", "tbb_library", "use_fork_safe_layer"]

FORK_SAFE_LAYER = "safe"
"""numba's name for "a layer that is thread- and fork-safe" (TBB)."""

TBB_SONAME = "libtbb.so.12"
"""The TBB runtime numba's TBB extension is linked against."""


def tbb_library() -> Path | None:
    """Path of the ``tbb`` wheel's ``libtbb.so.12``; None when the wheel is not installed."""
    try:
        files = metadata.files("tbb") or []
    except metadata.PackageNotFoundError:
        return None
    for file in files:
        if file.name == TBB_SONAME:
            return Path(file.locate()).resolve()
    return None


def _layer_loaded(numba) -> bool:
    try:
        numba.threading_layer()
    except ValueError:  # numba: "Threading layer is not initialized."
        return False
    return True


def use_fork_safe_layer() -> str | None:
    """Make numba run parallel kernels on TBB, if nobody chose a layer; returns the path loaded.

    Must run before the first parallel kernel launches (numba loads its layer then). The
    library is loaded whenever the ``tbb`` wheel is there (a child process that inherited
    the layer's name needs it too); the layer is chosen only when ``NUMBA_THREADING_LAYER``
    is unset and numba has not loaded a layer. Returns None, leaving numba's default, on
    platforms without the ``tbb`` wheel.
    """
    library = tbb_library()
    if library is None or not library.exists():
        return None
    ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    if "NUMBA_THREADING_LAYER" in os.environ:
        return str(library)
    numba = sys.modules.get("numba")
    if numba is None:
        os.environ["NUMBA_THREADING_LAYER"] = FORK_SAFE_LAYER
    elif numba.config.THREADING_LAYER == "default" and not _layer_loaded(numba):
        numba.config.THREADING_LAYER = FORK_SAFE_LAYER
    return str(library)
