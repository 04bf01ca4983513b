"""Bearer-token protection: 401 without the token, which never shows in logs or error bodies."""

from __future__ import annotations

import httpx
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, serve

from clients.client import Client
from clients.errors import UnauthorizedError

TOKEN = "granflow-test-token-7f3a9c1e5b"


def test_token_required_everywhere_but_healthz(tmp_path):
    with serve(tmp_path / "data", workers=1, env={"GRANFLOW_API_TOKEN": TOKEN}) as server:
        url = server.url
        assert httpx.get(f"{url}/healthz").status_code == 200
        bodies = []
        for method, path in (
            ("GET", "/v1/jobs"),
            ("POST", "/v1/jobs"),
            ("GET", "/v1/scenes"),
            ("GET", "/openapi.json"),
            ("GET", "/docs"),
            ("POST", "/v1/sessions"),
            ("GET", f"/v1/jobs/{'0' * 32}/stream"),
            ("POST", "/v1/sweeps"),
        ):
            for headers in (
                {},
                {"Authorization": "Bearer wrong"},
                {"Authorization": f"Bearer {TOKEN}x"},
                {"Authorization": TOKEN},
            ):
                r = httpx.request(method, url + path, headers=headers, json={})
                assert r.status_code == 401, (method, path, headers)
                assert r.json() == {"detail": "missing or wrong bearer token"}
                bodies.append(r.text)
        with pytest.raises(UnauthorizedError) as info:
            Client(url, token="wrong").jobs()
        assert info.value.response.status_code == 401 and info.value.request.url.path == "/v1/jobs"
        with Client(url, token=TOKEN) as client:
            job = client.submit(TINY_SCENE, config=TINY_CONFIG)
            assert client.status(job.id).id == job.id
            assert client.cancel(job.id).id == job.id
            r = httpx.post(f"{url}/v1/jobs", json={"preset": "nope"}, headers={"Authorization": f"Bearer {TOKEN}"})
            assert r.status_code == 422
            bodies.append(r.text)
        server.process.terminate()
        # a graceful shutdown stops the job workers too: at a load of ~18 on 2 cores it took
        # longer than 15 s; the log is complete only once the server has exited
        server.process.wait(timeout=120)
        log = server.log()
    assert "401" in log  # the access log saw the refused requests ...
    assert TOKEN not in log  # ... but never the token
    assert not any(TOKEN in body for body in bodies)
