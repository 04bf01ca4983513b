"""Load: 20 jobs at once on 2 workers all finish exactly once; 20 concurrent readers see every frame."""

from __future__ import annotations

import concurrent.futures as cf
import json

import h5py
import httpx
from service_cases import TINY_CONFIG, TINY_SCENE, wait_until

from clients.client import Client

N_JOBS = 20
N_READERS = 20


def test_twenty_jobs_on_two_workers_all_finish_none_lost(live_server):
    scene = TINY_SCENE | {"t_end": 0.06, "output_interval": 0.02}
    with Client(live_server.url) as client:
        before = {j.id for j in client.jobs()}
        with cf.ThreadPoolExecutor(N_JOBS) as pool:
            submitted = list(pool.map(lambda _: client.submit(scene, config=TINY_CONFIG).id, range(N_JOBS)))
        assert len(set(submitted)) == N_JOBS

        def all_over():
            mine = [j for j in client.jobs() if j.id in set(submitted)]
            return mine if all(j.status in ("done", "failed") for j in mine) else None

        mine = wait_until(all_over, 180, period=0.5, what="20 jobs finished")
        after = [j.id for j in client.jobs()]
    assert sorted(j.id for j in mine) == sorted(submitted)
    assert [j.status for j in mine] == ["done"] * N_JOBS, [j.error for j in mine]
    assert all(j.frames == 4 for j in mine)
    # each job listed exactly once, nothing else appeared
    assert len(after) == len(set(after)) == len(before) + N_JOBS


def test_twenty_concurrent_stream_readers_of_one_job_get_every_frame(live_server):
    scene = TINY_SCENE | {"t_end": 0.3, "output_interval": 0.01}
    with Client(live_server.url) as client:
        job = client.submit(scene, config=TINY_CONFIG)

    def read_all(_):
        with httpx.stream(
            "GET",
            f"{live_server.url}/v1/jobs/{job.id}/stream",
            headers={"Accept": "application/x-ndjson"},
            timeout=httpx.Timeout(30, read=120),
        ) as response:
            items = [json.loads(line) for line in response.iter_lines() if line]
        return [i["index"] for i in items[:-1]], items[-1], items[len(items) // 2]

    with cf.ThreadPoolExecutor(N_READERS) as pool:
        results = list(pool.map(read_all, range(N_READERS)))
    with Client(live_server.url) as client:
        path = client.download(job.id, live_server.data_dir.parent / f"{job.id}-copy.h5")
    with h5py.File(path, "r") as f:
        nt = f["t"].shape[0]
        middle = {k: f["h"][k].tobytes() for k in range(nt)}
    assert nt == 31
    for indices, end, sample in results:
        assert indices == list(range(nt))
        assert end == {"end": {"status": "done", "frames": nt, "error": None}}
        from granflow_wire.encoding import decode_array

        assert decode_array(sample["fields"]["h"]).tobytes() == middle[sample["index"]]
