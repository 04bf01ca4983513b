"""SSE fan-out (issue 25, finding 7): one follower per job reads and encodes each frame once
for all the job's readers, who get identical bytes; a slow reader holds back nobody, its
queue stays bounded; the follower ends with its last reader."""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures as cf
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest
import uvicorn
from service_cases import TINY_CONFIG, TINY_SCENE, free_port, wait_until

from server import Settings, create_app, streaming
from server.runfiles import LiveRun, RunReaders
from solvers import Scene, make_solver
from solvers.run import run_to_file

N_READERS = 50


@contextmanager
def app_server(data_dir: Path) -> Iterator[tuple[str, object]]:
    """The real app (one local worker) under uvicorn in a thread of this process, so tests
    can count what the follower does; (url, the app)."""
    app = create_app(Settings(data_dir=data_dir, workers=1, session_warm_hosts=0))
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=free_port(), log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        wait_until(lambda: server.started, 60, what="uvicorn started")
        yield f"http://127.0.0.1:{server.config.port}", app
    finally:
        server.should_exit = True
        thread.join(timeout=30)


def _counting(monkeypatch) -> collections.Counter:
    """Count the run-file reads (frame, fields) and the encodings (frame, media type) of frames."""
    counts: collections.Counter = collections.Counter()
    read, encode = LiveRun.frame, streaming.encode_frame

    def counted_read(self, k, fields):
        counts["read", k, tuple(fields)] += 1
        return read(self, k, fields)

    def counted_encode(frame, media_type):
        counts["encode", frame["index"], media_type] += 1
        return encode(frame, media_type)

    monkeypatch.setattr(LiveRun, "frame", counted_read)
    monkeypatch.setattr(streaming, "encode_frame", counted_encode)
    return counts


def _follow_threads(job_id: str) -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == f"granflow-follow-{job_id}"]


def test_fifty_readers_of_a_running_job_cost_one_read_and_encode_per_frame_and_get_the_same_bytes(
        tmp_path, monkeypatch):
    counts = _counting(monkeypatch)
    scene = TINY_SCENE | {"t_end": 0.3, "output_interval": 0.01}  # 31 frames, all among the follower's last 64
    with app_server(tmp_path / "data") as (url, app), httpx.Client(base_url=url, timeout=120) as http:
        job_id = http.post("/v1/jobs", json={"scene": scene, "config": {"dx": 0.001}}).json()["id"]

        def read(headers: dict[str, str], fields: tuple[str, ...] = ("h",)) -> bytes:
            with http.stream("GET", f"/v1/jobs/{job_id}/stream", params={"fields": list(fields)},
                             headers=headers) as response:
                return response.read()

        with cf.ThreadPoolExecutor(N_READERS + 2) as pool:
            sse = [pool.submit(read, {}) for _ in range(N_READERS)]
            ndjson = [pool.submit(read, {"Accept": streaming.NDJSON}, ("h", "u")) for _ in range(2)]
            sse_bytes, ndjson_bytes = [f.result() for f in sse], [f.result() for f in ndjson]
        status = http.get(f"/v1/jobs/{job_id}").json()
        assert status["status"] == "done" and status["frames"] == 31
        wait_until(lambda: not app.state.services.followers.following(), 5, what="the follower gone")
        live = dict(counts)
        alone = read({})  # one reader of the finished job, on a follower of its own
    assert live == ({("read", k, ("h",)): 1 for k in range(31)} | {("read", k, ("h", "u")): 1 for k in range(31)}
                    | {("encode", k, streaming.SSE): 1 for k in range(31)}
                    | {("encode", k, streaming.NDJSON): 1 for k in range(31)})
    assert set(sse_bytes) == {alone}
    assert alone.count(b"event: frame\n") == 31 and alone.endswith(
        b'event: end\ndata: {"status": "done", "frames": 31, "error": null}\n\n')
    assert len(set(ndjson_bytes)) == 1 and ndjson_bytes[0].count(b"\n") == 32


def test_the_follower_ends_with_its_last_reader(tmp_path):
    scene = TINY_SCENE | {"t_end": 20.0, "output_interval": 0.01}
    with app_server(tmp_path / "data") as (url, app), httpx.Client(base_url=url, timeout=120) as http:
        followers = app.state.services.followers
        job_id = http.post("/v1/jobs", json={"scene": scene, "config": {"dx": 0.0005}}).json()["id"]
        with http.stream("GET", f"/v1/jobs/{job_id}/stream") as first, \
                http.stream("GET", f"/v1/jobs/{job_id}/stream", headers={"Accept": streaming.NDJSON}) as second:
            lines = first.iter_lines()
            while next(lines) != "event: frame":
                pass
            next(second.iter_lines())
            assert len(followers.following()) == 1 and len(_follow_threads(job_id)) == 1
        wait_until(lambda: not followers.following() and not _follow_threads(job_id), 10,
                   what="the follower and its thread gone")
        assert http.get(f"/v1/jobs/{job_id}").json()["status"] == "running"
        http.post(f"/v1/jobs/{job_id}/cancel")


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    """A finished run file of 61 frames of the tiny chute."""
    path = tmp_path_factory.mktemp("fanout") / "run.h5"
    scene = Scene.model_validate(TINY_SCENE | {"t_end": 0.6, "output_interval": 0.01})
    run_to_file(make_solver("continuum", scene, TINY_CONFIG), path, progress=False)
    return path


def test_a_reader_that_takes_nothing_holds_back_nobody_and_queues_a_bounded_number_of_frames(
        run_file, monkeypatch):
    monkeypatch.setattr(streaming, "_QUEUED", 4)
    monkeypatch.setattr(streaming, "_CACHED", 8)  # the slow reader's frames are read again from the file

    async def scenario() -> tuple[list[bytes], list[bytes], int]:
        followers = streaming.Followers(RunReaders())
        done = lambda: ("done", None, 61)  # noqa: E731
        slow = followers.stream(run_file, done, ["h"], 1, 0, streaming.NDJSON)
        fast = followers.stream(run_file, done, ["h"], 1, 0, streaming.NDJSON)
        slow_chunks = [await anext(slow)]
        fast_chunks = [chunk async for chunk in fast]
        (follower,) = followers._followers.values()
        (waiting,) = follower.streams
        queued = len(waiting._queue)
        slow_chunks += [chunk async for chunk in slow]
        assert not followers.following()
        return slow_chunks, fast_chunks, queued

    slow, fast, queued = asyncio.run(asyncio.wait_for(scenario(), 60))
    assert len(fast) == 62 and fast[-1] == b'{"end": {"status": "done", "frames": 61, "error": null}}\n'
    assert queued == 4  # frames 1-4 wait for the slow reader; 5-60 are read when it takes them
    assert slow == fast


def test_shutdown_ends_streams_without_an_end_event(run_file):
    async def scenario() -> list[bytes]:
        followers = streaming.Followers(RunReaders())
        running = lambda: ("running", None, 0)  # noqa: E731
        stream = followers.stream(run_file, running, ["h"], 20, 0, streaming.SSE)
        chunks = [await anext(stream)]
        followers.closing.set()
        chunks += [chunk async for chunk in stream]
        followers.close()
        assert not followers.following()
        return chunks

    chunks = asyncio.run(asyncio.wait_for(scenario(), 10))
    assert all(c.startswith(b"event: frame\n") for c in chunks) and len(chunks) <= 3
