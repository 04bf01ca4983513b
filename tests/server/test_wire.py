"""The client side imports the shared wire package, not the server (item 14)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SERVER_SIDE = ("fastapi", "starlette", "uvicorn", "server", "h5py", "numba")


@pytest.mark.parametrize("module", ["granflow_wire.schemas", "granflow_wire.spaces", "clients.client",
                                    "clients.remote_env"])
def test_client_side_imports_without_the_server(module):
    code = f"import sys, {module}; print(sorted(m for m in {SERVER_SIDE!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_wire_and_server_share_one_set_of_names():
    import granflow_wire.schemas as wire
    import server.schemas as schemas
    from solvers import SOLVER_KINDS

    assert schemas.JobStatus is wire.JobStatus and schemas.FrameEvent is wire.FrameEvent
    assert wire.SolverKind.__args__ == SOLVER_KINDS
    assert set(wire.JOB_STATES) > wire.TERMINAL_STATES
