"""The numba cache follows every kernel source (solvers/kernel_cache.py): a cached kernel whose
callee's file changed is compiled afresh instead of running the callee's old code."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from solvers import kernel_cache

CALLEE = "from numba import njit\n\n@njit(cache=True)\ndef value():\n    return {}\n"
CALLER = textwrap.dedent("""\
    from numba import njit

    from .callee import value


    @njit(cache=True)
    def doubled():
        return 2 * value()
""")
RUN = textwrap.dedent("""\
    import sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[1])
    from solvers.kernel_cache import refresh
    if sys.argv[2] == "refresh":
        refresh(Path(sys.argv[1]) / "kernels")
    from kernels.caller import doubled
    print(doubled())
""")


def make_package(root: Path, value: int) -> Path:
    package = root / "kernels"
    package.mkdir(exist_ok=True)
    (package / "__init__.py").write_text("")
    (package / "caller.py").write_text(CALLER)
    write_callee(package, value)
    return package


def write_callee(package: Path, value: int) -> None:
    """The callee returning ``value``, its mtime 2 s past the last (numba's stamp sees it)."""
    path = package / "callee.py"
    before = path.stat().st_mtime if path.exists() else time.time()
    path.write_text(CALLEE.format(value))
    os.utime(path, (before + 2.0, before + 2.0))


def doubled(root: Path, mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", RUN, str(root), mode], capture_output=True,
                         text=True, check=True, cwd=Path(kernel_cache.__file__).parents[1])
    return int(out.stdout.strip().splitlines()[-1])


def test_a_changed_callee_is_compiled_afresh(tmp_path):
    make_package(tmp_path, 1)
    assert doubled(tmp_path, "refresh") == 2
    write_callee(tmp_path / "kernels", 5)
    assert doubled(tmp_path, "refresh") == 10


def test_without_the_refresh_numba_runs_the_old_callee(tmp_path):
    """What the refresh is for: numba alone keeps the caller's cache (a stale callee)."""
    make_package(tmp_path, 1)
    assert doubled(tmp_path, "plain") == 2
    write_callee(tmp_path / "kernels", 5)
    assert doubled(tmp_path, "plain") == 2


def test_the_digest_covers_kernel_sources_only(tmp_path):
    package = make_package(tmp_path, 1)
    (package / "notes.py").write_text('"""no kernels here"""\n')
    assert kernel_cache.refresh(package) is True
    cached = package / "__pycache__" / "caller.doubled-7.py311.nbi"
    cached.write_bytes(b"index")
    assert kernel_cache.refresh(package) is False, "nothing changed"
    (package / "notes.py").write_text('"""still no kernels"""\n')
    assert kernel_cache.refresh(package) is False and cached.exists(), "not a kernel source"
    write_callee(package, 2)
    assert kernel_cache.refresh(package) is True
    assert not cached.exists()


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0,
                    reason="POSIX permissions, which root ignores")
def test_a_read_only_package_is_left_alone(tmp_path):
    package = make_package(tmp_path, 1)
    (package / "__pycache__").mkdir()
    (package / "__pycache__").chmod(0o555)
    try:
        assert kernel_cache.refresh(package) is False
    finally:
        (package / "__pycache__").chmod(0o755)


def test_a_full_disk_warns_and_leaves_no_partial_digest(tmp_path, monkeypatch):
    """The digest cannot be written (ENOSPC): a warning, no exception at import, no
    temporary file left, and the next refresh tries again."""
    import errno

    package = make_package(tmp_path, 1)

    def full(*_):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(kernel_cache.os, "replace", full)
    with pytest.warns(RuntimeWarning, match="No space left on device"):
        assert kernel_cache.refresh(package) is True
    assert sorted(p.name for p in (package / "__pycache__").iterdir()) == []
    monkeypatch.undo()
    assert kernel_cache.refresh(package) is True, "no digest was recorded"
    assert kernel_cache.refresh(package) is False


def test_a_corrupt_digest_drops_the_cache(tmp_path):
    package = make_package(tmp_path, 1)
    assert kernel_cache.refresh(package) is True
    (package / "__pycache__" / kernel_cache.DIGEST_NAME).write_bytes(b"\xff\xfe garbage")
    cached = package / "__pycache__" / "caller.doubled-7.py311.nbi"
    cached.write_bytes(b"index")
    assert kernel_cache.refresh(package) is True
    assert not cached.exists()
