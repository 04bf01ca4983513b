"""Dask: a job re-queued after a server crash never runs twice at once."""

from __future__ import annotations

import time

import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, wait_until

from server.runfiles import RunReaders
from server.schemas import JobRequest
from server.store import new_id

distributed = pytest.importorskip("distributed")

from server.workers import DaskBackend  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}
    ) as c:
        yield c


def test_the_rerun_waits_for_the_dead_servers_task_to_stop(cluster, tmp_path):
    job_id = new_id()
    long_spec = JobRequest(scene=TINY_SCENE | {"t_end": 20.0, "output_interval": 0.01}, config=TINY_CONFIG).resolve()
    short_spec = JobRequest(scene=TINY_SCENE, config=TINY_CONFIG).resolve()
    old_path, new_path = tmp_path / "old.h5", tmp_path / "new.h5"
    readers = RunReaders()

    dead_server = DaskBackend(cluster.scheduler_address)
    dead_server.submit(job_id, long_spec, old_path)
    wait_until(lambda: readers.frames_on_disk(old_path, writer_active=True)[0] >= 3, 120, what="3 frames")
    dead_server._client.close()  # the server is gone; its task runs on in the worker

    restarted = DaskBackend(cluster.scheduler_address)
    restarted.cancel(job_id)  # what start-up does for every job it finds running
    stopping = time.monotonic()
    rerun = restarted.submit(job_id, short_spec, new_path)
    old_writes, new_seen = [], None
    while not rerun.done():
        old_writes.append(old_path.stat().st_mtime)
        if new_seen is None and new_path.exists():
            new_seen = time.time()
        time.sleep(0.02)
    assert rerun.result()["frames"] == 11
    assert new_seen is not None
    last_old_write = max(old_writes)
    # the old task stopped soon after the restart, and before the rerun wrote anything
    assert last_old_write <= new_seen
    assert last_old_write - (time.time() - (time.monotonic() - stopping)) < 3.0
    restarted.forget(job_id)
    restarted.close()


def test_a_cancelled_run_stops_and_the_next_run_of_the_job_is_not_stopped(cluster, tmp_path):
    job_id = new_id()
    spec = JobRequest(scene=TINY_SCENE | {"t_end": 20.0, "output_interval": 0.01}, config=TINY_CONFIG).resolve()
    readers = RunReaders()
    backend = DaskBackend(cluster.scheduler_address)
    try:
        first = backend.submit(job_id, spec, tmp_path / "a.h5")
        wait_until(lambda: readers.frames_on_disk(tmp_path / "a.h5", writer_active=True)[0] >= 2, 120, what="frames")
        backend.cancel(job_id)
        assert first.result(timeout=10)["t"] < 20.0
        short = JobRequest(scene=TINY_SCENE, config=TINY_CONFIG).resolve()
        assert backend.submit(job_id, short, tmp_path / "b.h5").result(timeout=120)["frames"] == 11
    finally:
        backend.forget(job_id)
        backend.close()
