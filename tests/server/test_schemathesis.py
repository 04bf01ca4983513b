"""``schemathesis run URL --checks all`` against a real ``granflow serve``, with the ids of a
finished job, an open session and a sweep supplied as parameter values: zero failures."""

from __future__ import annotations

import subprocess
import sys

import httpx
from service_cases import TINY_CONFIG, TINY_SCENE, serve, wait_until

LIMITS = {
    "GRANFLOW_MAX_T_END": "1.0",
    "GRANFLOW_MAX_CELLS": "20000",
    "GRANFLOW_MAX_FRAMES": "200",
    "GRANFLOW_MAX_SESSIONS": "4",
    "GRANFLOW_MAX_QUEUED_JOBS": "50",
    "GRANFLOW_MAX_SWEEP_POINTS": "20",
}

CONFIG = """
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


def _finished(api: httpx.Client, job_id: str) -> bool:
    status = api.get(f"/v1/jobs/{job_id}").json()["status"]
    assert status not in ("failed", "cancelled", "interrupted"), status
    return status == "done"


def test_schemathesis_run_checks_all_with_real_ids(tmp_path):
    with serve(tmp_path / "data", workers=1, env=LIMITS) as server, httpx.Client(base_url=server.url) as api:
        job = api.post("/v1/jobs", json={"scene": TINY_SCENE, "config": TINY_CONFIG})
        assert job.status_code == 201, job.text
        session = api.post("/v1/sessions", json={"env_id": "granflow/Chute-v0",
                                                 "kwargs": {"scene": TINY_SCENE, "config": TINY_CONFIG}},
                           timeout=60)
        assert session.status_code == 201, session.text
        sweep = api.post("/v1/sweeps", json={"base": {"scene": TINY_SCENE, "config": TINY_CONFIG},
                                             "points": [{"inlet.h0": 0.01}]})
        assert sweep.status_code == 201, sweep.text
        for job_id in (job.json()["id"], sweep.json()["rows"][0]["job_id"]):
            wait_until(lambda job_id=job_id: _finished(api, job_id), timeout=180, what=f"job {job_id} done")
        config = tmp_path / "schemathesis.toml"
        config.write_text(CONFIG.format(examples=20, job_id=job.json()["id"], session_id=session.json()["id"],
                                        sweep_id=sweep.json()["id"]))
        run = subprocess.run(
            [sys.executable, "-m", "schemathesis.cli", "--config-file", str(config), "run",
             f"{server.url}/openapi.json", "--checks", "all", "--seed", "1", "--workers", "1",
             "--request-timeout", "60", "--report-dir", str(tmp_path / "report")],
            capture_output=True, text=True, timeout=900, cwd=tmp_path,
        )
    assert run.returncode == 0, run.stdout[-20000:] + run.stderr[-5000:]
    assert "No issues found" in run.stdout or " 0 failures" in run.stdout or "failures" not in run.stdout.lower()
