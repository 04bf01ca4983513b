"""``schemathesis run URL --checks all`` against a real ``granflow serve``, with the ids of a
finished job, an open session and a sweep supplied as parameter values: zero failures.

At the server's default limits the same run is ``benchmarks/schemathesis_cli.py``."""

from __future__ import annotations

import httpx
from service_cases import schemathesis_run, seed_real_ids, serve

LIMITS = {
    "GRANFLOW_MAX_T_END": "1.0",
    "GRANFLOW_MAX_CELLS": "20000",
    "GRANFLOW_MAX_FRAMES": "200",
    "GRANFLOW_MAX_SESSIONS": "4",
    "GRANFLOW_MAX_QUEUED_JOBS": "50",
    "GRANFLOW_MAX_SWEEP_POINTS": "20",
}


def test_schemathesis_run_checks_all_with_real_ids(tmp_path):
    with serve(tmp_path / "data", workers=1, env=LIMITS) as server, httpx.Client(base_url=server.url) as api:
        run = schemathesis_run(server.url, seed_real_ids(api), tmp_path, examples=20)
    assert run.returncode == 0, run.stdout[-20000:] + run.stderr[-5000:]
    assert "No issues found" in run.stdout or " 0 failures" in run.stdout or "failures" not in run.stdout.lower()
