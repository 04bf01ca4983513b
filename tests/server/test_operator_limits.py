"""Issue 25, findings 6 and 10: per-request work bounded on the sweep and session paths, a
sweep cancelled in one request, ids checked by the client before anything is sent, job
names printed safely, and one error tree."""

from __future__ import annotations

import tempfile
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient
from service_cases import TINY_CONFIG, TINY_SCENE

from clients.client import Client
from clients.remote_commands import printable
from server import Settings, create_app

_DATA = Path(tempfile.mkdtemp(prefix="granflow-operator-"))


@pytest.fixture(scope="module")
def api():
    app = create_app(Settings(data_dir=_DATA / "queue", workers=1, max_sweep_obstacles=50))

    async def queue_only(scope, receive, send):  # no lifespan: jobs stay queued
        if scope["type"] != "lifespan":
            await app(scope, receive, send)

    return TestClient(queue_only, base_url="http://127.0.0.1")


def _pins(n: int) -> list[dict]:
    return [{"center": [0.152 + 0.0035 * (k % 15), 0.004 + 0.0035 * (k // 15)], "diameter": 0.001}
            for k in range(n)]


def test_a_sweep_carrying_too_many_obstacles_in_all_is_refused_before_any_point_is_built(api):
    points = [{"obstacles": _pins(30)} for _ in range(2)]  # 60 obstacles in all, over 50
    answer = api.post("/v1/sweeps", json={"base": {"scene": TINY_SCENE, "config": TINY_CONFIG}, "points": points})
    assert answer.status_code == 422
    assert "60 obstacles in all" in answer.text and "GRANFLOW_MAX_SWEEP_OBSTACLES" in answer.text
    # the base's obstacles count for every point that keeps them
    base = {"scene": TINY_SCENE | {"obstacles": _pins(20)}, "config": TINY_CONFIG}
    answer = api.post("/v1/sweeps", json={"base": base, "grid": {"t_end": [0.1, 0.15, 0.2]}})
    assert answer.status_code == 422 and "60 obstacles in all" in answer.text


def test_a_small_sweep_of_a_large_scene_is_refused_by_its_spec_bytes_before_any_point_is_built():
    # one 512-gon (about 20 KB of spec) in 1000 points: 1000 obstacles, under max_sweep_obstacles,
    # but about 20 MB of job spec, over max_sweep_bytes = 10 MB
    angles = np.linspace(0.0, 2.0 * np.pi, 512, endpoint=False)
    polygon = {"shape": "polygon", "vertices": [[0.19 + 0.005 * np.cos(a), 0.02 + 0.005 * np.sin(a)] for a in angles]}
    body = {"base": {"scene": TINY_SCENE | {"obstacles": [polygon]}, "config": TINY_CONFIG},
            "grid": {"inlet.h0": [0.01 + 1e-5 * k for k in range(1000)]}}
    app = create_app(Settings(data_dir=_DATA / "bytes", workers=1))

    async def queue_only(scope, receive, send):
        if scope["type"] != "lifespan":
            await app(scope, receive, send)

    api = TestClient(queue_only, base_url="http://127.0.0.1")
    answer = api.post("/v1/sweeps", json=body)
    assert answer.status_code == 422, answer.text
    assert "max_sweep_bytes = 10000000 (GRANFLOW_MAX_SWEEP_BYTES)" in answer.text
    assert api.get("/v1/jobs").json()["jobs"] == []
    body["grid"]["inlet.h0"] = body["grid"]["inlet.h0"][:100]  # about 2 MB: accepted
    assert api.post("/v1/sweeps", json=body).status_code == 201


def test_a_sweep_is_cancelled_in_one_request(api):
    body = {"base": {"scene": TINY_SCENE, "config": TINY_CONFIG}, "grid": {"t_end": [0.1, 0.12, 0.14, 0.16]}}
    sweep = api.post("/v1/sweeps", json=body).json()
    assert sweep["counts"] == {"queued": 4}
    cancelled = api.post(f"/v1/sweeps/{sweep['id']}/cancel")
    assert cancelled.status_code == 200
    assert cancelled.json()["counts"] == {"cancelled": 4}
    assert api.post(f"/v1/sweeps/{'0' * 32}/cancel").status_code == 404


@pytest.mark.skipif(__import__("importlib").util.find_spec("granflow_env") is None, reason="no granflow_env")
def test_n_obstacles_of_a_placement_session_is_bounded(api):
    answer = api.post("/v1/sessions", json={"env_id": "granflow/ObstaclePlacement-v0",
                                            "kwargs": {"n_obstacles": 3_000_000}})
    assert answer.status_code == 422, answer.text
    (error,) = answer.json()["detail"]
    assert error["loc"] == ["body", "kwargs", "n_obstacles"] and "at most 1000" in error["msg"]


@pytest.mark.parametrize("bad", ["../../etc", "ABCDEF0123456789abcdef0123456789", "", "0" * 31, "0" * 32 + "/x"])
def test_the_client_refuses_ids_that_are_not_server_ids_before_sending(bad):
    sent = []
    transport = httpx.MockTransport(lambda request: sent.append(request) or httpx.Response(500))
    with Client("http://127.0.0.1:9", transport=transport) as client:
        for call in (client.status, client.cancel, client.sweep_status, client.cancel_sweep, client.close_session):
            with pytest.raises(ValueError, match="32 lowercase hex digits"):
                call(bad)
    assert sent == []


def test_job_names_are_printed_without_terminal_escapes():
    assert printable("tiny\x1b[2J\x1b]0;owned\x07\nchute") == "tiny\\x1b[2J\\x1b]0;owned\\x07\\nchute"
    assert printable("Großer Versuch 2") == "Großer Versuch 2"


def test_granflow_errors_have_one_root():
    from server.datadir import DataDirInUseError
    from server.limits import DiskSpaceError, LimitError
    from server.runfiles import RunFileError
    from server.schemas import RequestError
    from server.session_host import HostDiedError
    from server.sessions import SessionLimitError
    from server.workers import JobError
    from solvers.errors import GranflowError
    from solvers.lammps.process import LammpsError
    from solvers.overrides import SceneOverrideError

    tree = (SceneOverrideError, LammpsError, LimitError, DiskSpaceError, RequestError, SessionLimitError, JobError,
            HostDiedError, RunFileError, DataDirInUseError)
    assert all(issubclass(cls, GranflowError) for cls in tree)
    # the builtin bases existing handlers catch are kept
    assert issubclass(SceneOverrideError, ValueError) and issubclass(LimitError, ValueError)
    assert issubclass(LammpsError, RuntimeError) and issubclass(DataDirInUseError, RuntimeError)


@pytest.mark.parametrize("number", ["Infinity", "-Infinity", "NaN", "1e999"])
def test_a_non_finite_config_value_is_refused_naming_the_field(api, number):
    body = '{"preset": "paper-2022", "config": {"dx": ' + number + "}}"
    answer = api.post("/v1/jobs", content=body, headers={"Content-Type": "application/json"})
    assert answer.status_code == 422
    assert answer.json()["detail"] == [{"loc": ["body", "config", "dx"], "msg": "Input should be a finite number",
                                        "type": "finite_number"}]


def test_a_reset_seed_may_be_an_integral_json_number_and_the_job_schema_says_scene_or_preset():
    from server.schemas import JobRequest, ResetRequest

    assert ResetRequest.model_validate_json('{"seed": 956090.0}', strict=True).seed == 956090
    with pytest.raises(ValueError, match="valid integer"):
        ResetRequest.model_validate_json('{"seed": 1.5}', strict=True)
    rule = JobRequest.model_json_schema()["oneOf"]
    assert [branch["required"] for branch in rule] == [["scene"], ["preset"]]
