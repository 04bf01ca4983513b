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
import warnings
from pathlib import Path

__all__ = ["refresh"]

PACKAGE = Path(__file__).resolve().parent
"""The solvers package, whose ``__pycache__`` folders hold its numba cache."""
DIGEST_NAME = "kernel-sources.sha256"
"""The digest's file in ``solvers/__pycache__``."""


def kernel_sources(package: Path = PACKAGE) -> list[tuple[str, bytes]]:
    """(path relative to ``package``, contents) of the package's Python files that import
    numba, in a fixed order."""
    sources = []
    for p in sorted(package.rglob("*.py")):
        if "__pycache__" not in p.parts:
            text = p.read_bytes()
            if b"numba" in text:
                sources.append((p.relative_to(package).as_posix(), text))
    return sources


def digest(sources: list[tuple[str, bytes]]) -> str:
    """SHA-256 over each source's relative path and contents."""
    h = hashlib.sha256()
    for name, text in sources:
        h.update(name.encode() + b"\0" + text + b"\0")
    return h.hexdigest()


def refresh(package: Path = PACKAGE) -> bool:
    """Delete the package's numba cache files if any kernel source changed since the digest
    was written, and write the new digest; True when it deleted (or started) the cache.
    Does nothing where ``package/__pycache__`` cannot be written. A cache file or the digest
    that cannot be deleted or written (a full disk) is warned about, not raised: the cache
    is then dropped again at the next import."""
    cache = package / "__pycache__"
    try:
        cache.mkdir(exist_ok=True)
    except OSError:
        return False
    if not os.access(cache, os.W_OK):
        return False
    stamp = cache / DIGEST_NAME
    current = digest(kernel_sources(package))
    try:
        if stamp.read_text() == current:
            return False
    except (OSError, UnicodeDecodeError):
        pass
    temporary: Path | None = None
    try:
        for stale in (*package.rglob("__pycache__/*.nbi"), *package.rglob("__pycache__/*.nbc")):
            stale.unlink(missing_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=cache, delete=False, suffix=".tmp") as f:
            temporary = Path(f.name)
            f.write(current)
        os.replace(temporary, stamp)
    except OSError as err:
        warnings.warn(f"granflow could not refresh numba's kernel cache in {cache} ({err}); "
                      "it is dropped again at the next import", RuntimeWarning, stacklevel=2)
        if temporary is not None:
            temporary.unlink(missing_ok=True)
    return True
