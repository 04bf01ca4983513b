"""The client across pages, timeouts and restarts: newest-first listing with a cursor,
idempotent session steps, frames that survive a server restart, atomic downloads, and
an AsyncClient with the Client's surface."""

from __future__ import annotations

import asyncio
import inspect
import json
import os
import signal
import subprocess
import sys
import threading
import time

import httpx
import pytest
from service_cases import (
    REPO,
    TINY_CONFIG,
    TINY_JOB,
    TINY_SCENE,
    ServerProcess,
    free_port,
    wait_healthy,
    wait_until,
)

import clients.client as client_module
from clients.cli import main
from clients.client import AsyncClient, Client
from clients.errors import GranflowConnectionError, NotFoundError, SessionStateUnknownError
from clients.remote_env import RemoteEnv
from server import Settings, create_app

ENV_ID = "granflow/Chute-v0"
ENV_KWARGS = {"scene": TINY_SCENE, "config": TINY_CONFIG, "control_dt": 0.02, "report_timing": False}


def _queue_only_app(data_dir):
    """An app whose lifespan never runs (httpx's ASGITransport): jobs stay queued."""
    return create_app(Settings(data_dir=data_dir))


def test_jobs_are_listed_newest_first_with_a_next_link(tmp_path):
    async def scenario():
        transport = httpx.ASGITransport(_queue_only_app(tmp_path / "data"))
        async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.1") as http:
            ids = [(await http.post("/v1/jobs", json=TINY_JOB)).json()["id"] for _ in range(7)]
            newest_first = ids[::-1]
            seen, url, pages = [], "/v1/jobs?limit=3", 0
            while url is not None:
                response = await http.get(url)
                assert response.status_code == 200
                seen += [j["id"] for j in response.json()["jobs"]]
                url = response.links.get("next", {}).get("url")
                pages += 1
            assert seen == newest_first and pages == 3
            first = await http.get("/v1/jobs", params={"limit": 2})
            assert [j["id"] for j in first.json()["jobs"]] == newest_first[:2]
            after = await http.get("/v1/jobs", params={"limit": 2, "before": newest_first[1]})
            assert [j["id"] for j in after.json()["jobs"]] == newest_first[2:4]
            unknown = await http.get("/v1/jobs", params={"before": "0" * 32})
            assert unknown.status_code == 404 and "before" in unknown.json()["detail"]
            return newest_first, transport

    newest_first, transport = asyncio.run(scenario())

    async def through_the_client():
        async with AsyncClient("http://127.0.0.1", transport=transport) as client:
            return [j.id for j in await client.jobs()], [j.id for j in await client.jobs(limit=5)]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(client_module, "_PAGE", 2)  # page through 7 jobs 2 at a time
        everything, newest_five = asyncio.run(through_the_client())
    assert everything == newest_first and newest_five == newest_first[:5]


def test_the_command_line_lists_the_newest_jobs(live_server, capsys):
    with Client(live_server.url) as client:
        mine = [client.submit(TINY_SCENE, config=TINY_CONFIG).id for _ in range(3)]
        assert [j.id for j in client.jobs(limit=3)] == mine[::-1]
    capsys.readouterr()
    assert main(["jobs", "--limit", "2", "--json", "--url", live_server.url]) == 0
    assert [j["id"] for j in json.loads(capsys.readouterr().out)] == mine[:0:-1]


def test_a_repeated_step_id_is_answered_without_stepping_again(tmp_path):
    pytest.importorskip("granflow_env")

    async def scenario():
        transport = httpx.ASGITransport(_queue_only_app(tmp_path / "data"))
        async with AsyncClient("http://127.0.0.1", transport=transport) as client:
            session = await client.create_session(ENV_ID, **ENV_KWARGS)
            await client.reset_session(session.id, seed=0)
            first = await client.step_session(session.id, 1, step_id="step-a")
            again = await client.step_session(session.id, 1, step_id="step-a")
            later = await client.step_session(session.id, 1, step_id="step-b")
            await client.close_session(session.id)
            return first, again, later

    first, again, later = asyncio.run(scenario())
    assert again == first
    assert first["info"]["t"] == pytest.approx(0.02) and later["info"]["t"] == pytest.approx(0.04)


class _LosesAnswers(httpx.HTTPTransport):
    """Forwards every request, but drops the answer of the first ``drops`` step requests
    (as a client timeout does: the server took the step, the client never heard)."""

    def __init__(self, drops: int):
        super().__init__()
        self.drops = drops

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        response = super().handle_request(request)
        if request.url.path.endswith("/step") and self.drops > 0:
            self.drops -= 1
            response.read()
            raise httpx.ReadTimeout("timed out", request=request)
        return response


def test_remote_env_retries_a_timed_out_step_without_taking_it_twice(live_server):
    pytest.importorskip("granflow_env")
    with Client(live_server.url) as steady, Client(live_server.url, transport=_LosesAnswers(drops=1)) as flaky:
        reference = RemoteEnv(ENV_ID, client=steady, **ENV_KWARGS)
        env = RemoteEnv(ENV_ID, client=flaky, **ENV_KWARGS)
        try:
            reference.reset(seed=3)
            env.reset(seed=3)
            for action in (1, 0, 1):
                _, _, _, _, expected = reference.step(action)
                _, _, _, _, info = env.step(action)  # the first answer is lost, then retried
                assert info["t"] == expected["t"] and info["inlet"] == expected["inlet"]
        finally:
            env.close()
            reference.close()


def test_remote_env_refuses_to_go_on_after_an_unanswered_step(live_server):
    pytest.importorskip("granflow_env")
    with Client(live_server.url, transport=_LosesAnswers(drops=3)) as flaky:
        env = RemoteEnv(ENV_ID, client=flaky, step_retries=2, **ENV_KWARGS)
        try:
            env.reset(seed=0)
            with pytest.raises(SessionStateUnknownError, match="reset"):
                env.step(1)
            with pytest.raises(SessionStateUnknownError):  # no silent continuation
                env.step(1)
            env.reset(seed=0)
            assert env.step(1)[4]["t"] == pytest.approx(0.02)
        finally:
            env.close()


def _serve_on(port: int, data_dir, log_path) -> ServerProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("GRANFLOW_")}
    with log_path.open("a") as log:
        process = subprocess.Popen(
            [sys.executable, "-m", "clients.cli", "serve", "--port", str(port), "--data-dir", str(data_dir),
             "--workers", "1"],
            cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT,
        )
    server = ServerProcess(f"http://127.0.0.1:{port}", data_dir, process, log_path)
    wait_healthy(server)
    return server


def test_frames_follow_a_job_across_a_server_restart(tmp_path):
    port, data, log = free_port(), tmp_path / "data", tmp_path / "server.log"
    server = _serve_on(port, data, log)
    try:
        with Client(server.url) as client:
            job_id = client.submit(TINY_SCENE | {"t_end": 20.0, "output_interval": 0.01}, config=TINY_CONFIG).id
            wait_until(lambda: client.status(job_id).frames >= 3, 120, what="3 frames")
            got, errors = [], []

            def read() -> None:
                try:
                    got.extend(frame.index for frame in client.frames(job_id, fields=["h"]))
                except Exception as exc:  # noqa: BLE001 - the test reports it
                    errors.append(exc)

            reader = threading.Thread(target=read, daemon=True)
            reader.start()
            wait_until(lambda: len(got) >= 2, 30, what="frames before the restart")
            server.process.send_signal(signal.SIGTERM)
            server.process.wait(timeout=30)
            server = _serve_on(port, data, log)  # back on the same port a moment later
            reader.join(timeout=60)
            assert not reader.is_alive() and not errors, errors
            final = client.status(job_id)
        assert final.status == "interrupted"
        assert got == list(range(final.frames))  # every frame once, in order, across the restart
    finally:
        server.process.terminate()
        server.process.wait(timeout=30)


def test_frames_give_up_after_reconnect_for_seconds_without_a_server():
    calls = {"stream": 0}

    def opens_once_then_refuses(request):
        calls["stream"] += 1
        if calls["stream"] == 1:  # the stream opens, then ends without its end event (shutdown)
            return httpx.Response(200, content=b"", headers={"Content-Type": "application/x-ndjson"})
        raise httpx.ConnectError("connection refused", request=request)

    with Client("http://127.0.0.1", transport=httpx.MockTransport(opens_once_then_refuses)) as client:
        t0 = time.monotonic()
        with pytest.raises(GranflowConnectionError, match="no frame for 0.5 s of reconnecting"):
            list(client.frames("0" * 32, reconnect_for=0.5))
    assert 0.5 < time.monotonic() - t0 < 2.0 and 3 <= calls["stream"] <= 6  # backoff 0.1, 0.2, 0.4 s


def test_frames_of_a_server_never_reached_fail_at_once():
    def refuse(request):
        raise httpx.ConnectError("connection refused", request=request)

    with Client("http://127.0.0.1", transport=httpx.MockTransport(refuse)) as client:
        t0 = time.monotonic()
        with pytest.raises(GranflowConnectionError, match="stream of job"):
            list(client.frames("0" * 32))
    assert time.monotonic() - t0 < 1.0


def test_a_broken_download_leaves_no_partial_file(tmp_path):
    def body():
        yield b"\x89HDF\r\n" + b"\0" * 1000
        raise httpx.ReadError("connection reset")

    def answer(request):
        return httpx.Response(200, content=body(), headers={"Content-Type": "application/x-hdf5"})

    target = tmp_path / "runs" / "paper.h5"
    target.parent.mkdir()
    target.write_bytes(b"an earlier complete download")
    with Client("http://127.0.0.1", transport=httpx.MockTransport(answer)) as client:
        with pytest.raises(GranflowConnectionError, match="download"):
            client.download("0" * 32, target)
    assert target.read_bytes() == b"an earlier complete download"
    assert sorted(p.name for p in target.parent.iterdir()) == ["paper.h5"]


def test_a_download_appears_complete(tmp_path):
    payload = os.urandom(3 << 20)
    transport = httpx.MockTransport(lambda request: httpx.Response(200, content=payload))
    with Client("http://127.0.0.1", transport=transport) as client:
        path = client.download("0" * 32, tmp_path / "new" / "run.h5")
    assert path.read_bytes() == payload and sorted(p.name for p in path.parent.iterdir()) == ["run.h5"]


def test_the_async_client_has_the_same_surface_and_errors():
    def public(cls):
        return {n: inspect.signature(f) for n, f in inspect.getmembers(cls, callable) if not n.startswith("_")}

    sync, asynchronous = public(Client), public(AsyncClient)
    assert sync.keys() == asynchronous.keys()
    for name, signature in sync.items():
        assert list(signature.parameters) == list(asynchronous[name].parameters), name
        assert inspect.iscoroutinefunction(getattr(AsyncClient, name)) or inspect.isasyncgenfunction(
            getattr(AsyncClient, name)
        ), name

    async def missing():
        transport = httpx.MockTransport(lambda r: httpx.Response(404, json={"detail": "no job"}))
        async with AsyncClient("http://127.0.0.1", transport=transport) as client:
            await client.status("0" * 32)

    with pytest.raises(NotFoundError) as info:
        asyncio.run(missing())
    assert info.value.detail == "no job" and info.value.request.url.path == f"/v1/jobs/{'0' * 32}"
