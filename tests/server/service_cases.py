"""Helpers of the service tests: a tiny chute scene and real uvicorn servers on 127.0.0.1.

The scene is a 60 mm x 40 mm chute window with a 10 mm cylinder: 15 x 10 observation
cells, a 30 x 20 continuum grid, 0.2 s of flow in 11 frames; a warm job takes well
under a second of compute. ``schemathesis_run`` runs ``schemathesis run --checks all``
against a server seeded by ``seed_real_ids``.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

TINY_SCENE = {
    "name": "tiny-chute",
    "chute": {"x_min": 0.15, "x_max": 0.21, "y_min": 0.0, "y_max": 0.04},
    "obstacles": [{"center": [0.19, 0.02], "diameter": 0.01}],
    "t_end": 0.2,
    "output_interval": 0.02,
    "obs_dx": 0.004,
}
TINY_CONFIG = {"dx": 0.002}
TINY_JOB = {"scene": TINY_SCENE, "config": TINY_CONFIG}

REPO = Path(__file__).resolve().parents[2]
STARTUP_TIMEOUT = 180.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class ServerProcess:
    """A ``granflow serve`` subprocess; its combined output goes to ``log_path``."""

    url: str
    data_dir: Path
    process: subprocess.Popen
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


@contextmanager
def serve(
    data_dir: Path,
    *,
    workers: int = 2,
    env: dict[str, str] | None = None,
    args: tuple[str, ...] = (),
    log_dir: Path | None = None,
) -> Iterator[ServerProcess]:
    """Run ``granflow serve`` on a free 127.0.0.1 port until the block ends (SIGTERM, then
    SIGKILL); its log goes beside ``data_dir`` unless ``log_dir`` is given."""
    port = free_port()
    log_path = (log_dir or data_dir.parent) / f"{data_dir.name}-server-{port}.log"
    data_dir.mkdir(parents=True, exist_ok=True)
    full_env = {k: v for k, v in os.environ.items() if not k.startswith("GRANFLOW_")}
    full_env |= env or {}
    with log_path.open("w") as log:
        process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "clients.cli",
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--data-dir",
                str(data_dir),
                "--workers",
                str(workers),
                *args,
            ],
            cwd=REPO,
            env=full_env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    server = ServerProcess(f"http://127.0.0.1:{port}", data_dir, process, log_path)
    try:
        wait_healthy(server)
        yield server
    finally:
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def wait_healthy(server: ServerProcess) -> None:
    deadline = time.monotonic() + STARTUP_TIMEOUT
    while time.monotonic() < deadline:
        if server.process.poll() is not None:
            raise RuntimeError(f"granflow serve exited early:\n{server.log()}")
        try:
            if httpx.get(server.url + "/healthz", timeout=1.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"granflow serve did not answer within {STARTUP_TIMEOUT} s:\n{server.log()}")


def wait_until(predicate, timeout: float, period: float = 0.05, what: str = "condition"):
    """Poll ``predicate()`` until it returns a truthy value (returned) or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise AssertionError(f"{what} not reached within {timeout} s")


SCHEMATHESIS_CONFIG = """
[generation]
max-examples = {examples}

# Schema-valid bodies the server refuses with 422 naming the rule: JSON schema cannot say
# x_max > x_min, "obstacle inside the domain", "output_interval <= t_end", "scene or
# preset", or the server's limits (max_cells, max_t_end, ...). Every other answer to
# schema-valid data must be one schemathesis expects by default.
[checks.positive_data_acceptance]
expected-statuses = ["2xx", "401", "404", "409", "422", "429"]

[parameters]
job_id = "{job_id}"
session_id = "{session_id}"
sweep_id = "{sweep_id}"
"""
"""schemathesis's configuration: examples per operation and the ids path parameters take."""


def _finished(api: httpx.Client, job_id: str) -> bool:
    status = api.get(f"/v1/jobs/{job_id}").json()["status"]
    assert status not in ("failed", "cancelled", "interrupted"), status
    return status == "done"


def seed_real_ids(api: httpx.Client, timeout: float = 180.0) -> dict[str, str]:
    """A finished tiny job, an open session of the tiny chute and a finished one-point sweep on
    the server ``api`` talks to (up to ``timeout`` s for the session and for each job): their
    ids, as ``job_id``, ``session_id`` and ``sweep_id``."""
    job = api.post("/v1/jobs", json=TINY_JOB)
    assert job.status_code == 201, job.text
    session = api.post("/v1/sessions", json={"env_id": "granflow/Chute-v0", "kwargs": TINY_JOB}, timeout=timeout)
    assert session.status_code == 201, session.text
    sweep = api.post("/v1/sweeps", json={"base": TINY_JOB, "points": [{"inlet.h0": 0.01}]})
    assert sweep.status_code == 201, sweep.text
    for job_id in (job.json()["id"], sweep.json()["rows"][0]["job_id"]):
        wait_until(lambda job_id=job_id: _finished(api, job_id), timeout=timeout, what=f"job {job_id} done")
    return {"job_id": job.json()["id"], "session_id": session.json()["id"], "sweep_id": sweep.json()["id"]}


def schemathesis_run(url: str, ids: dict[str, str], work_dir: Path, *, examples: int, seed: int = 1,
                     timeout: float = 900.0) -> subprocess.CompletedProcess:
    """``schemathesis run <url>/openapi.json --checks all`` (one worker, 60 s request timeout,
    ``examples`` per operation, path ids from ``ids``), its config and report in ``work_dir``."""
    config = work_dir / "schemathesis.toml"
    config.write_text(SCHEMATHESIS_CONFIG.format(examples=examples, **ids))
    return subprocess.run(
        [sys.executable, "-m", "schemathesis.cli", "--config-file", str(config), "run", f"{url}/openapi.json",
         "--checks", "all", "--seed", str(seed), "--workers", "1", "--request-timeout", "60",
         "--report", "junit", "--report-dir", str(work_dir / "report")],
        capture_output=True, text=True, timeout=timeout, cwd=work_dir,
    )
