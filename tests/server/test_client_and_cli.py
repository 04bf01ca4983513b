"""The Python client's exception tree (injected transport), the command line, limits, sessions."""

from __future__ import annotations

import json
import time

import httpx
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE

from clients.cli import main
from clients.client import Client
from clients.errors import (
    BadRequestError,
    ClientError,
    GranflowConnectionError,
    LimitExceededError,
    NotFoundError,
    ServerError,
)
from server.schemas import resolve_env_kwargs
from solvers import read_run


def mock_client(status: int, body: dict) -> Client:
    def answer(request: httpx.Request) -> httpx.Response:
        return httpx.Response(status, json=body)

    return Client("http://granflow.test", transport=httpx.MockTransport(answer))


@pytest.mark.parametrize(
    ("status", "error"), [(422, BadRequestError), (404, NotFoundError), (429, LimitExceededError), (503, ServerError)]
)
def test_error_responses_raise_one_tree_with_request_and_response(status, error):
    with mock_client(status, {"detail": "t_end 50 s exceeds max_t_end"}) as client:
        with pytest.raises(error) as info:
            client.status("0" * 32)
    exc = info.value
    assert isinstance(exc, ClientError)
    assert exc.status_code == status and exc.response.status_code == status
    assert exc.request.url.path == f"/v1/jobs/{'0' * 32}"
    assert exc.detail == "t_end 50 s exceeds max_t_end" and "max_t_end" in str(exc)


def test_unreachable_server_raises_connection_error():
    def refuse(request):
        raise httpx.ConnectError("connection refused", request=request)

    with Client("http://granflow.test", transport=httpx.MockTransport(refuse)) as client:
        with pytest.raises(GranflowConnectionError) as info:
            client.jobs()
    assert info.value.request.url.host == "granflow.test"


def test_command_line_submit_jobs_watch_fetch(live_server, tmp_path, capsys):
    scene_file = tmp_path / "tiny.json"
    scene_file.write_text(json.dumps(TINY_SCENE))
    url = ["--url", live_server.url]
    assert main(["submit", str(scene_file), "--dx", "0.002", "--wait", "--quiet", *url]) == 0
    job_id = capsys.readouterr().out.split()[0]
    assert main(["jobs", "--status", "done", *url]) == 0
    assert any(line.startswith(job_id) and " done " in line for line in capsys.readouterr().out.splitlines())
    assert main(["watch", job_id, *url]) == 0
    assert capsys.readouterr().out.strip() == f"{job_id} done"
    assert main(["fetch", job_id, "--out", str(tmp_path / "tiny.h5"), *url]) == 0
    run = read_run(tmp_path / "tiny.h5")
    assert len(run) == 11 and run.scene.name == "tiny-chute"
    assert main(["fetch", "f" * 32, *url]) == 2
    assert "no job with id" in capsys.readouterr().err


def test_sessions_expire_and_are_limited():
    pytest.importorskip("granflow_env")
    from server.sessions import SessionLimitError, SessionManager

    manager = SessionManager(max_sessions=1, idle_timeout=0.3)
    kwargs, _ = resolve_env_kwargs("granflow/Chute-v0", {"scene": TINY_SCENE, "config": TINY_CONFIG})
    session = manager.create("granflow/Chute-v0", kwargs)
    with pytest.raises(SessionLimitError, match="max_sessions"):
        manager.create("granflow/Chute-v0", kwargs)
    assert manager.reap() == 0
    time.sleep(0.4)
    assert manager.reap() == 1 and manager.get(session.id) is None
    manager.close(manager.create("granflow/Chute-v0", kwargs).id)
