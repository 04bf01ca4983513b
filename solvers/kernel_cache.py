"""numba's on-disk kernel cache kept in step with every kernel source, not only each kernel's own file.

numba (``cache=True``) stamps a cached kernel with its own source file's modification time
and size only. A kernel compiled from ``step.py`` inlines the kernels it calls from
``hancock.py``, so after ``hancock.py`` changes (an edit, a ``git pull`` in an editable
checkout) ``step.py``'s cache still loads and runs the old code. :func:`refresh` keeps a
digest of every kernel source (the files of this package that import numba) in
``solvers/__pycache__``; when the digest differs, it deletes the package's numba cache files
(``*.nbi``, ``*.nbc`` in its ``__pycache__`` folders), so every kernel compiles afresh once.
A checkout without the digest (a fresh clone) starts so too, with nothing to delete.

numba puts the cache beside the sources when their folder is writable; an installed,
read-only package caches elsewhere (``NUMBA_CACHE_DIR`` or the user's cache folder), where
its sources never change in place, so there is nothing to refresh.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

__all__ = ["refresh"]

PACKAGE = Path(__file__).resolve().parent
"""The solvers package, whose ``__pycache__`` folders hold its numba cache."""
DIGEST_NAME = "kernel-sources.sha256"
"""The digest's file in ``solvers/__pycache__``."""


def kernel_sources(package: Path = PACKAGE) -> list[Path]:
    """The package's Python files that import numba, in a fixed order."""
    return [p for p in sorted(package.rglob("*.py"))
            if "__pycache__" not in p.parts and b"numba" in p.read_bytes()]


def digest(sources: list[Path], package: Path = PACKAGE) -> str:
    """SHA-256 over each source's path (relative to ``package``) and bytes."""
    h = hashlib.sha256()
    for p in sources:
        h.update(p.relative_to(package).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def refresh(package: Path = PACKAGE) -> bool:
    """Delete the package's numba cache files if any kernel source changed since the digest
    was written, and write the new digest; True when it deleted (or started) the cache.
    Does nothing where ``package/__pycache__`` cannot be written."""
    cache = package / "__pycache__"
    try:
        cache.mkdir(exist_ok=True)
    except OSError:
        return False
    if not os.access(cache, os.W_OK):
        return False
    stamp = cache / DIGEST_NAME
    current = digest(kernel_sources(package), package)
    try:
        if stamp.read_text() == current:
            return False
    except OSError:
        pass
    for stale in (*package.rglob("__pycache__/*.nbi"), *package.rglob("__pycache__/*.nbc")):
        stale.unlink(missing_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=cache, delete=False, suffix=".tmp") as f:
        f.write(current)
    os.replace(f.name, stamp)
    return True
