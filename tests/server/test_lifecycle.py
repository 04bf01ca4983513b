"""Server life cycle: one server per data directory, the documented script with 4 workers,
absolute data paths, and a SIGTERM that does not wait for stream readers."""

from __future__ import annotations

import concurrent.futures as cf
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import httpx
import pytest
from service_cases import REPO, TINY_CONFIG, TINY_SCENE, ServerProcess, free_port, serve, wait_healthy, wait_until

from clients.client import Client
from server import Settings
from server.datadir import DataDirInUseError, DataDirLock
from server.dispatcher import Dispatcher
from server.runfiles import RunReaders
from server.schemas import JobRequest
from server.store import JobStore
from server.workers import Backend

LONG_SCENE = TINY_SCENE | {"t_end": 20.0, "output_interval": 0.01}
LONG_CONFIG = {"dx": 0.0005}
"""A job that runs for minutes (until the test cancels it), whatever the machine's speed."""


def test_a_second_server_on_the_same_data_dir_is_refused_and_the_first_runs_on(tmp_path):
    data = tmp_path / "data"
    with serve(data, workers=1) as first, Client(first.url) as client:
        job_id = client.submit(LONG_SCENE, config=LONG_CONFIG).id
        wait_until(lambda: client.status(job_id).frames >= 2, 120, what="2 frames")
        second = subprocess.run(
            [sys.executable, "-m", "clients.cli", "serve", "--port", str(free_port()), "--data-dir", str(data)],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert second.returncode == 2
        assert f"data directory {data} is in use by another granflow server (pid {first.process.pid})" in second.stderr
        assert "Traceback" not in second.stderr
        job = client.status(job_id)
        assert job.status == "running" and job.error is None
        frames = job.frames
        wait_until(lambda: client.status(job_id).frames > frames + 2, 60, what="the first server's job going on")
        client.cancel(job_id)


def test_a_killed_server_leaves_no_stale_lock(tmp_path):
    data = tmp_path / "data"
    with serve(data, workers=1) as server:
        os.kill(server.process.pid, signal.SIGKILL)
        server.process.wait(timeout=10)
    assert (data / "server.lock").exists()
    with serve(data, workers=1) as server:  # starts at once: the kernel dropped the lock
        assert httpx.get(server.url + "/healthz").status_code == 200


def test_the_lock_is_exclusive_within_a_process_too_and_released(tmp_path):
    lock = DataDirLock(tmp_path)
    with pytest.raises(DataDirInUseError, match=rf"pid {os.getpid()}"):
        DataDirLock(tmp_path)
    lock.release()
    DataDirLock(tmp_path).release()


def _documented_script() -> str:
    """The 'In Python' snippet of docs/service.md, verbatim."""
    text = (REPO / "docs" / "service.md").read_text()
    (block,) = re.findall(r"```python\n(# serve\.py.*?)```", text, flags=re.S)
    return block


def test_the_documented_script_with_4_workers_runs_jobs_on_all_of_them(tmp_path):
    script = tmp_path / "serve.py"
    script.write_text(_documented_script())
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("GRANFLOW_")}
    env |= {"GRANFLOW_PORT": str(port), "GRANFLOW_WORKER_THREADS": "1", "PYTHONPATH": str(REPO)}
    log_path = tmp_path / "serve.log"
    with log_path.open("w") as log:
        process = subprocess.Popen(
            [sys.executable, str(script)], cwd=tmp_path, env=env, stdout=log, stderr=subprocess.STDOUT
        )
    server = ServerProcess(f"http://127.0.0.1:{port}", tmp_path / "runs", process, log_path)
    try:
        wait_healthy(server)
        with Client(server.url) as client:
            ids = [client.submit(TINY_SCENE, config=TINY_CONFIG).id for _ in range(6)]
            for job_id in ids:
                job = client.wait(job_id, progress=False, timeout=240)
                assert job.status == "done" and job.frames == 11, job
        log = server.log()
        assert "address already in use" not in log.lower() and "interrupted" not in log
        assert "in use by another granflow server" not in log
        assert log.count("Uvicorn running on") == 1
        children = subprocess.run(
            ["ps", "-o", "pid=", "--ppid", str(process.pid)], capture_output=True, text=True
        ).stdout.split()
        assert len(children) >= 4  # 4 workers (plus multiprocessing's resource tracker)
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_a_relative_data_dir_is_made_absolute():
    settings = Settings(data_dir="granflow-data-rel")
    assert settings.data_dir == Path.cwd() / "granflow-data-rel"
    assert settings.runs_dir.is_absolute() and settings.store_path.is_absolute()


class _NoFileBackend(Backend):
    """A worker that reports success but writes its run file somewhere else."""

    slots = 1

    def submit(self, job_id, spec, run_path):
        future: cf.Future = cf.Future()
        future.set_result({"frames": 11, "t": spec.scene.t_end, "summary": {}})
        return future

    def cancel(self, job_id):
        pass

    def forget(self, job_id):
        pass

    def close(self):
        pass


def test_a_job_whose_run_file_is_missing_fails_naming_the_path(tmp_path):
    store = JobStore(tmp_path / "jobs.sqlite")
    dispatcher = Dispatcher(store, _NoFileBackend(), tmp_path / "runs", RunReaders())
    spec = JobRequest(scene=TINY_SCENE, config=TINY_CONFIG).resolve()
    (job_id,), _ = store.add_jobs([spec])
    dispatcher.start()
    try:
        job = wait_until(
            lambda: (j := store.get(job_id)).status not in ("queued", "running") and j, 10, what="the job over"
        )
    finally:
        dispatcher.stop()
    assert job.status == "failed"
    assert str(tmp_path / "runs" / f"{job_id}.h5") in job.error and "does not exist" in job.error


def test_sigterm_with_a_stream_reader_closes_the_stream_and_stops_the_job_within_seconds(tmp_path):
    data = tmp_path / "data"
    with serve(data, workers=1) as server, Client(server.url) as client:
        job_id = client.submit(TINY_SCENE | {"t_end": 20.0, "output_interval": 0.01}, config=TINY_CONFIG).id
        wait_until(lambda: client.status(job_id).frames >= 3, 120, what="3 frames")
        read = {"lines": 0, "closed_at": None}

        def reader() -> None:
            with httpx.stream(
                "GET", f"{server.url}/v1/jobs/{job_id}/stream", headers={"Accept": "application/x-ndjson"}, timeout=None
            ) as response:
                try:
                    for _ in response.iter_lines():
                        read["lines"] += 1
                except httpx.HTTPError:
                    pass
            read["closed_at"] = time.monotonic()

        thread = threading.Thread(target=reader, daemon=True)
        thread.start()
        wait_until(lambda: read["lines"] >= 3, 30, what="the reader got frames")
        signalled = time.monotonic()
        server.process.terminate()
        server.process.wait(timeout=30)
        exited = time.monotonic() - signalled
        thread.join(timeout=5)
    assert exited < 5.0, f"the server took {exited:.1f} s to stop"
    assert read["closed_at"] is not None and read["closed_at"] - signalled < 5.0
    job = JobStore(data / "jobs.sqlite").get(job_id)
    assert job.status == "interrupted" and job.t < 20.0
    with h5py.File(data / "runs" / f"{job_id}.h5", "r") as f:  # closed cleanly, frames kept
        assert f["t"].shape[0] == job.frames >= 3


def test_deleting_the_lock_file_does_not_let_a_second_server_in(tmp_path):
    """Issue 25, finding 9: the second server started and marked the first one's job interrupted."""
    data = tmp_path / "data"
    with serve(data, workers=1) as first, Client(first.url) as client:
        job_id = client.submit(LONG_SCENE, config=LONG_CONFIG).id
        wait_until(lambda: client.status(job_id).frames >= 1, 120, what="a frame")
        (data / "server.lock").unlink()
        second = subprocess.run(
            [sys.executable, "-m", "clients.cli", "serve", "--port", str(free_port()), "--data-dir", str(data)],
            cwd=REPO, capture_output=True, text=True, timeout=60,
        )
        assert second.returncode == 2
        assert f"data directory {data} is in use by another granflow server" in second.stderr
        job = client.status(job_id)
        assert job.status == "running" and job.error is None
        client.cancel(job_id)


_FIRST_POLYGON_SCENE = """
import sys, time
from fastapi.testclient import TestClient
from server import Settings, create_app
from solvers import preset
with TestClient(create_app(Settings(data_dir=sys.argv[1], workers=1, session_warm_hosts=0))):
    cpu = time.thread_time()
    preset("paper-2022-wedge")
    print(time.thread_time() - cpu)
"""


def test_a_started_server_validates_its_first_polygon_scene_without_numbas_first_load(tmp_path):
    """A polygon obstacle's checks run numba kernels in the API process; the first kernel a
    process loads sets up numba's contexts (0.46 s of CPU, a POST /v1/jobs of the wedge
    preset answered after 14.8 s at load average 14). Start-up does it: the first polygon
    scene a request brings costs under 0.1 s of the request thread's CPU."""
    run = subprocess.run([sys.executable, "-c", _FIRST_POLYGON_SCENE, str(tmp_path / "data")], capture_output=True,
                         text=True, timeout=600, cwd=REPO, env=os.environ | {"PYTHONPATH": str(REPO)})
    assert run.returncode == 0, run.stderr[-3000:]
    assert float(run.stdout.split()[-1]) < 0.1
