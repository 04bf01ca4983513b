"""Issue 25, finding 5: SIGTERM ends ``granflow serve`` within the documented 5 s in every
state, a DEM job still building its solver (compiling its kernels, which never looks at
the stop flag) included, and leaves no worker or session process behind."""

from __future__ import annotations

import importlib.util
import socket
import time

import httpx
import psutil
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, serve, wait_until

EXIT_WITHIN = 5.0
"""Seconds from SIGTERM to exit (the documented bound)."""


def _terminate(server) -> tuple[float, list[int]]:
    """SIGTERM the server; (seconds until it exited, its children still alive 1 s later)."""
    children = psutil.Process(server.process.pid).children(recursive=True)
    start = time.monotonic()
    server.process.terminate()
    server.process.wait(timeout=30)
    took = time.monotonic() - start
    _, alive = psutil.wait_procs(children, timeout=2.0)
    left = [" ".join(p.cmdline()[-3:]) for p in alive]
    for proc in alive:
        proc.kill()
    return took, left


@pytest.mark.skipif(importlib.util.find_spec("solvers.dem.solver") is None, reason="no DEM solver")
def test_sigterm_while_a_dem_job_builds_its_solver_exits_within_5_s(tmp_path):
    # an empty kernel cache: the DEM job spends its first minutes compiling
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cold-cache")}
    job = {"scene": TINY_SCENE | {"t_end": 0.04, "output_interval": 0.01}, "solver": "dem"}
    with serve(tmp_path / "data", workers=1, env=env) as server, httpx.Client(base_url=server.url) as http:
        job_id = http.post("/v1/jobs", json=job).json()["id"]
        wait_until(lambda: http.get(f"/v1/jobs/{job_id}").json()["status"] == "running", 30.0, what="job running")
        time.sleep(1.0)
        assert http.get(f"/v1/jobs/{job_id}").json()["frames"] == 0  # still building
        took, left = _terminate(server)
    assert took < EXIT_WITHIN, f"exit took {took:.1f} s"
    assert left == []


@pytest.mark.skipif(importlib.util.find_spec("granflow_env") is None, reason="granflow_env has not landed")
def test_sigterm_with_a_running_job_a_session_and_a_half_sent_request_exits_within_5_s(tmp_path):
    long_job = {"scene": TINY_SCENE | {"t_end": 20.0, "output_interval": 0.01}, "config": TINY_CONFIG}
    session = {"env_id": "granflow/Chute-v0", "kwargs": {"scene": TINY_SCENE, "config": TINY_CONFIG}}
    with serve(tmp_path / "data", workers=1) as server, httpx.Client(base_url=server.url, timeout=60.0) as http:
        job_id = http.post("/v1/jobs", json=long_job).json()["id"]
        session_id = http.post("/v1/sessions", json=session).json()["id"]
        assert http.post(f"/v1/sessions/{session_id}/reset", json={}).status_code == 200
        wait_until(lambda: http.get(f"/v1/jobs/{job_id}").json()["frames"] > 0, 60.0, what="job writing")
        host, port = server.url.removeprefix("http://").split(":")
        with socket.create_connection((host, int(port))) as half:
            half.sendall(b"POST /v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-")
            took, left = _terminate(server)
    assert took < EXIT_WITHIN, f"exit took {took:.1f} s"
    assert left == []
