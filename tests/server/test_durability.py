"""Durability: SIGKILL the server mid-job, restart it; nothing is lost or duplicated."""

from __future__ import annotations

import os
import signal
import subprocess

import h5py
from service_cases import TINY_CONFIG, TINY_SCENE, serve, wait_until

from clients.client import Client


def test_kill_9_mid_job_then_restart(tmp_path):
    data = tmp_path / "data"
    long_scene = TINY_SCENE | {"t_end": 5.0, "output_interval": 0.01}
    short_scene = TINY_SCENE | {"t_end": 0.06, "output_interval": 0.02}
    with serve(data, workers=1) as server, Client(server.url) as client:
        running = client.submit(long_scene, config=TINY_CONFIG).id
        queued = [client.submit(short_scene, config=TINY_CONFIG).id for _ in range(2)]
        wait_until(lambda: client.status(running).frames >= 3, 120, what="3 frames of the long job")
        frames_seen = client.status(running).frames
        assert [client.status(q).status for q in queued] == ["queued", "queued"]
        os.kill(server.process.pid, signal.SIGKILL)
        server.process.wait(timeout=10)
    run_file = data / "runs" / f"{running}.h5"
    with serve(data, workers=1) as server, Client(server.url) as client:
        job = client.status(running)
        assert job.status == "interrupted"
        assert "server stopped" in job.error
        assert job.frames >= frames_seen
        # its frames so far are readable, through the service and from the file
        streamed = list(client.frames(running, fields=["h"]))
        assert [f.index for f in streamed] == list(range(job.frames))
        with h5py.File(run_file, "r") as f:
            for frame in streamed:
                assert frame.observation.h.tobytes() == f["h"][frame.index].tobytes()
        # queued jobs still run; every job is listed exactly once
        for q in queued:
            assert client.wait(q, progress=False, timeout=120).status == "done"
        ids = [j.id for j in client.jobs()]
        assert sorted(ids) == sorted([running, *queued])
    # no worker of the killed server outlived it to keep writing
    with h5py.File(run_file, "r") as f:
        assert f["t"].shape[0] <= job.frames + 1


def test_requeue_interrupted_reruns_the_job(tmp_path):
    data = tmp_path / "data"
    scene = TINY_SCENE | {"t_end": 2.0, "output_interval": 0.2}  # about 3 s of compute
    with serve(data, workers=1) as server, Client(server.url) as client:
        job_id = client.submit(scene, config=TINY_CONFIG).id
        wait_until(lambda: client.status(job_id).frames >= 1, 120, what="a frame")
        os.kill(server.process.pid, signal.SIGKILL)
        server.process.wait(timeout=10)
    with (
        serve(data, workers=1, args=("--requeue-interrupted",)) as server,
        Client(server.url) as client,
    ):
        job = client.wait(job_id, progress=False, timeout=120)
        assert job.status == "done" and job.frames == 11
        assert [j.id for j in client.jobs()] == [job_id]


def test_sigterm_stops_running_jobs_and_records_them_interrupted(tmp_path):
    from server.store import JobStore

    data = tmp_path / "data"
    scene = TINY_SCENE | {"t_end": 5.0, "output_interval": 0.01}
    with serve(data, workers=1) as server, Client(server.url) as client:
        job_id = client.submit(scene, config=TINY_CONFIG).id
        wait_until(lambda: client.status(job_id).frames >= 2, 120, what="2 frames")
        server.process.terminate()  # uvicorn shuts down gracefully, then re-raises SIGTERM
        server.process.wait(timeout=15)
    job = JobStore(data / "jobs.sqlite").get(job_id)
    assert job.status == "interrupted" and job.error == "the server shut down"
    with h5py.File(data / "runs" / f"{job_id}.h5", "r") as f:  # closed cleanly: no sealing needed
        assert f["t"].shape[0] == job.frames >= 2


def test_a_worker_killed_mid_job_fails_that_job_and_the_next_one_runs(tmp_path):
    scene = TINY_SCENE | {"t_end": 5.0, "output_interval": 0.01}
    # no warm session host: the server's only spawned child is then the job worker
    with (serve(tmp_path / "data", workers=1, env={"GRANFLOW_SESSION_WARM_HOSTS": "0"}) as server,
          Client(server.url) as client):
        doomed = client.submit(scene, config=TINY_CONFIG).id
        wait_until(lambda: client.status(doomed).frames >= 2, 120, what="2 frames")
        children = subprocess.run(
            ["ps", "-ww", "-o", "pid=,args=", "--ppid", str(server.process.pid)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.splitlines()
        workers = [int(line.split()[0]) for line in children if "multiprocessing.spawn" in line]
        assert len(workers) == 1, children
        (worker,) = workers
        os.kill(worker, signal.SIGKILL)
        failed = wait_until(
            lambda: (s := client.status(doomed)).status == "failed" and s,
            30,
            what="the job of the killed worker failed",
        )
        assert "BrokenProcessPool" in failed.error and failed.frames >= 2
        assert "killed by signal SIGKILL" in failed.error  # the reason (issue 25)
        with h5py.File(server.data_dir / "runs" / f"{doomed}.h5", "r") as f:  # sealed
            assert f["t"].shape[0] == failed.frames
        after = client.submit(TINY_SCENE, config=TINY_CONFIG).id
        assert client.wait(after, progress=False, timeout=120).status == "done"
