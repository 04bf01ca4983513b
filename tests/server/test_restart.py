"""Issue 25, finding 3: a restart after a crash with damaged state on disk. Truncated and
overwritten run files of interrupted jobs, a damaged row of the store and a damaged run file
of a finished job each fail their own job, with the reason; the server starts (bounded time
per job) and lists, serves and runs everything else."""

from __future__ import annotations

import os
import sqlite3

import httpx
from service_cases import TINY_CONFIG, TINY_SCENE, serve, wait_until


def _truncate(path) -> None:
    os.truncate(path, path.stat().st_size // 2)


def _overwrite_header(path) -> None:
    with open(path, "r+b") as f:
        f.write(b"\0" * 64)


def test_a_restart_over_damaged_files_and_rows_fails_those_jobs_only(tmp_path):
    data = tmp_path / "data"
    job = {"scene": TINY_SCENE, "config": TINY_CONFIG}
    with serve(data, workers=1) as server, httpx.Client(base_url=server.url, timeout=30.0) as http:
        ids = [http.post("/v1/jobs", json=job).json()["id"] for _ in range(5)]
        for job_id in ids:
            wait_until(lambda j=job_id: http.get(f"/v1/jobs/{j}").json()["status"] == "done", 120.0, what="job done")
    truncated_running, overwritten_running, truncated_done, bad_row, intact = ids
    runs = data / "runs"
    _truncate(runs / f"{truncated_running}.h5")
    _overwrite_header(runs / f"{overwritten_running}.h5")
    _truncate(runs / f"{truncated_done}.h5")
    with sqlite3.connect(data / "jobs.sqlite") as db:
        db.execute("UPDATE jobs SET status = 'running' WHERE id IN (?, ?)", (truncated_running, overwritten_running))
        db.execute("UPDATE jobs SET spec = '{\"scene\": ' WHERE id = ?", (bad_row,))

    with serve(data, workers=1) as server, httpx.Client(base_url=server.url, timeout=30.0) as http:
        listing = http.get("/v1/jobs")
        assert listing.status_code == 200
        jobs = {j["id"]: j for j in listing.json()["jobs"]}
        assert set(jobs) == set(ids)
        assert jobs[truncated_running]["status"] == "failed"
        assert "truncated" in jobs[truncated_running]["error"]
        assert jobs[overwritten_running]["status"] == "failed"
        assert "header is overwritten" in jobs[overwritten_running]["error"]
        assert jobs[bad_row]["status"] == "failed" and jobs[bad_row]["solver"] is None
        assert "stored record of this job is unreadable" in jobs[bad_row]["error"]
        assert jobs[intact]["status"] == "done" and jobs[intact]["frames"] == 11
        # the damaged finished run file: one clear refusal on every path to it
        for path in ("result", "grid", "stream"):
            answer = http.get(f"/v1/jobs/{truncated_done}/{path}")
            assert answer.status_code == 409, path
            assert "is truncated" in answer.json()["detail"], path
        assert http.get(f"/v1/jobs/{intact}/grid").status_code == 200
        # and the server runs new jobs
        new = http.post("/v1/jobs", json=job).json()["id"]
        wait_until(lambda: http.get(f"/v1/jobs/{new}").json()["status"] == "done", 120.0, what="new job done")
        assert "Traceback" not in server.log()
