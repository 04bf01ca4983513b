"""Issue 25, finding 4: a server whose data directory is on a 4 MiB tmpfs. A job whose run
file cannot fit is refused naming the sizes; a disk that fills up while a job runs fails that
job with the reason, closes its run file and frees its slot, without a flood of tracebacks."""

from __future__ import annotations

import errno
import os
import subprocess
import time

import httpx
import psutil
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, serve, wait_until


@pytest.fixture
def small_disk(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk) -> None:
    """Write a file until the disk is full."""
    with open(disk / "filler", "wb", buffering=0) as f:
        block = b"\0" * 65536
        try:
            while True:
                f.write(block)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    with open(disk / "filler", "ab", buffering=0) as f:  # the last bytes
        try:
            while True:
                f.write(b"\0" * 512)
        except OSError:
            pass


def test_a_full_disk_fails_the_job_with_its_reason_and_frees_its_slot(small_disk):
    env = {"GRANFLOW_DISK_RESERVE_BYTES": str(256 * 1024)}
    long_job = {"scene": TINY_SCENE | {"t_end": 15.0, "output_interval": 0.05}, "config": TINY_CONFIG}
    with serve(small_disk / "data", workers=1, env=env, log_dir=small_disk.parent) as server, \
            httpx.Client(base_url=server.url, timeout=30.0) as http:
        # refused before it starts: about 958 GB of output (issue 25), and 12 MiB here
        huge = {"scene": TINY_SCENE | {"t_end": 19.99, "output_interval": 0.001, "obs_dx": 0.0013}}
        for job in (huge, {"scene": TINY_SCENE | {"t_end": 20.0, "output_interval": 0.002, "obs_dx": 0.002}}):
            answer = http.post("/v1/jobs", json=job)
            assert answer.status_code == 422, answer.text
            assert "GRANFLOW_DISK_RESERVE_BYTES" in answer.text and "MiB free" in answer.text

        job_id = http.post("/v1/jobs", json=long_job).json()["id"]
        wait_until(lambda: http.get(f"/v1/jobs/{job_id}").json()["frames"] >= 2, 120.0, what="job writing")
        _fill(small_disk)
        # the store cannot take writes now; reads and refusals still answer
        time.sleep(3.0)
        assert http.get("/v1/jobs").status_code == 200
        answer = http.post("/v1/jobs", json={"scene": TINY_SCENE, "config": TINY_CONFIG})
        assert answer.status_code == 422 and "MiB free" in answer.text
        (small_disk / "filler").unlink()

        status = wait_until(lambda: (s := http.get(f"/v1/jobs/{job_id}").json())["status"] != "running" and s,
                            20.0, what="the job to end")
        assert status["status"] == "failed"
        assert "disk is full" in status["error"] or "No space left" in status["error"]
        # no process of the server holds the run file open
        run_file = str(small_disk / "data" / "runs" / f"{job_id}.h5")
        for proc in [psutil.Process(server.process.pid), *psutil.Process(server.process.pid).children(True)]:
            held = {f.path.removesuffix(" (deleted)") for f in proc.open_files()}
            assert run_file not in held, (proc.pid == server.process.pid, status["error"])
        # the slot is free: the next job runs
        next_id = http.post("/v1/jobs", json={"scene": TINY_SCENE, "config": TINY_CONFIG}).json()["id"]
        wait_until(lambda: http.get(f"/v1/jobs/{next_id}").json()["status"] not in ("queued", "running"), 60.0,
                   what="next job")
        assert http.get(f"/v1/jobs/{next_id}").json()["status"] == "done", http.get(f"/v1/jobs/{next_id}").text
    assert server.log().count("Traceback") <= 3
