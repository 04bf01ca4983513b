"""Issue 25, findings 7 and 8 on a real server: ``/healthz`` never waits for the thread
pool, half-sent requests are closed, and a token-less server refuses what a foreign web
page can send it (a foreign Host, a foreign Origin, a body that is not JSON)."""

from __future__ import annotations

import asyncio
import socket

import httpx
from service_cases import TINY_CONFIG, TINY_SCENE, serve

from server import Settings, create_app

JOB = {"scene": TINY_SCENE, "config": TINY_CONFIG}


def test_foreign_hosts_origins_and_non_json_bodies_are_refused(live_server):
    with httpx.Client(base_url=live_server.url, timeout=30.0) as http:
        # DNS rebinding: the page's own domain in Host
        assert http.get("/v1/jobs", headers={"Host": "evil.example"}).status_code == 400
        assert http.get("/healthz", headers={"Host": "localhost:1234"}).status_code == 200
        # a cross-site "simple" request: no Content-Type, a foreign Origin
        answer = http.post("/v1/jobs", content=b'{"preset": "paper-2022"}', headers={"Origin": "http://evil.example"})
        assert answer.status_code == 403
        assert "GRANFLOW_CORS_ORIGINS" in answer.json()["detail"]
        cancel = http.post(f"/v1/jobs/{'0' * 32}/cancel", headers={"Origin": "http://evil.example"})
        assert cancel.status_code == 403
        # a body that is not declared JSON
        for headers in ({}, {"Content-Type": "text/plain"}, {"Content-Type": "application/x-www-form-urlencoded"}):
            answer = http.post("/v1/jobs", content=b"{}", headers=headers)
            assert answer.status_code == 415, headers
            assert "application/json" in answer.json()["detail"]
        # the server's own page (same origin) goes through
        own = live_server.url
        answer = http.post("/v1/jobs", json=JOB, headers={"Origin": own})
        assert answer.status_code == 201, answer.text
        assert "access-control-allow-origin" not in answer.headers


def test_configured_cors_origins_are_allowed(tmp_path):
    app = create_app(Settings(data_dir=tmp_path / "data", cors_origins=["https://app.example.org"]))
    from fastapi.testclient import TestClient

    with TestClient(app, base_url="http://127.0.0.1") as client:
        ok = client.get("/v1/jobs", headers={"Origin": "https://app.example.org"})
        assert ok.status_code == 200 and ok.headers["access-control-allow-origin"] == "https://app.example.org"
        assert client.get("/v1/jobs", headers={"Origin": "https://other.example.org"}).status_code == 403


def test_healthz_is_answered_on_the_event_loop(tmp_path):
    """Not in the thread pool that session steps and file reads share (45 slow steps held it
    19 s, issue 25): its latency under load is measured in benchmarks/service_liveness.py."""
    app = create_app(Settings(data_dir=tmp_path / "data"))
    (route,) = [r for r in app.routes if getattr(r, "path", None) == "/healthz"]
    assert asyncio.iscoroutinefunction(route.endpoint)


def test_a_half_sent_request_is_closed_after_the_read_timeout(tmp_path):
    with serve(tmp_path / "data", workers=1, env={"GRANFLOW_REQUEST_READ_TIMEOUT": "1"}) as server:
        host, port = server.url.removeprefix("http://").split(":")
        held = []
        for _ in range(20):
            s = socket.create_connection((host, int(port)))
            s.sendall(b"GET /v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
            held.append(s)
        silent = socket.create_connection((host, int(port)))  # connected, sends nothing
        body = socket.create_connection((host, int(port)))
        body.sendall(b"POST /v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                     b"Content-Length: 100\r\n\r\n{")
        for s in [*held, silent, body]:
            s.settimeout(15.0)  # without the timeout uvicorn holds them open: recv raises TimeoutError
            assert s.recv(1024) == b""  # closed by the server
            s.close()
        # a whole request on a fresh connection is answered as usual
        assert httpx.get(server.url + "/healthz").status_code == 200
