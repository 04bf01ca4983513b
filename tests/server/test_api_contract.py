"""The HTTP contract: schemathesis against the OpenAPI schema, and explicit bad-input tests."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis import checks
from service_cases import TINY_CONFIG, TINY_SCENE

from server import Settings, create_app

_DATA = Path(tempfile.mkdtemp(prefix="granflow-schemathesis-"))
APP = create_app(
    Settings(
        data_dir=_DATA,
        workers=1,
        max_queued_jobs=50,
        max_t_end=1.0,
        max_cells=20_000,
        max_frames=200,
        max_sessions=2,
    )
)


async def without_lifespan(scope, receive, send):
    """APP with its lifespan answered here: the dispatcher never starts, jobs stay queued."""
    if scope["type"] == "lifespan":
        while (await receive())["type"] != "lifespan.shutdown":
            await send({"type": "lifespan.startup.complete"})
        await send({"type": "lifespan.shutdown.complete"})
        return
    await APP(scope, receive, send)


schema = schemathesis.openapi.from_asgi("/openapi.json", without_lifespan)


@schema.parametrize()
@settings(
    max_examples=15,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
def test_no_server_errors_and_responses_match_the_schema(case):
    # Every default check but two: the Allow header of 405 answers (starlette lists the
    # methods of the first matching route only) and the acceptance of every schema-valid
    # body (JSON schema cannot say x_max > x_min, obstacle inside the domain,
    # output_interval <= t_end, "scene or preset", or the server's limits: those get 422).
    case.call_and_validate(excluded_checks=[checks.allow_header_conformance, checks.positive_data_acceptance])


@pytest.fixture(scope="module")
def api():
    app = create_app(
        Settings(data_dir=_DATA / "explicit", workers=1, max_queued_jobs=3, max_cells=20_000, max_t_end=1.0)
    )

    async def queue_only(scope, receive, send):  # no lifespan: jobs stay queued
        if scope["type"] != "lifespan":
            await app(scope, receive, send)

    return TestClient(queue_only)


def detail_text(response) -> str:
    return str(response.json()["detail"])


@pytest.mark.parametrize(
    ("body", "says"),
    [
        ({"preset": "paper-2099"}, "unknown preset 'paper-2099'"),
        ({"preset": "paper-2022", "scene": TINY_SCENE}, "exactly one of 'scene'"),
        ({}, "exactly one of 'scene'"),
        ({"preset": "paper-2022", "solver": "lattice-boltzmann"}, "solver"),
        ({"preset": "paper-2022", "t_end": "long"}, "t_end"),
        ({"preset": "paper-2022", "t_end": -1.0}, "greater than 0"),
        ({"scene": TINY_SCENE | {"t_end": "NaN"}}, "t_end"),
        ({"scene": TINY_SCENE | {"obs_dx": 2e-4}}, "max_cells"),
        ({"scene": TINY_SCENE, "config": {"dx": 1e-5}}, "max_cells"),
        ({"scene": TINY_SCENE, "config": {"dx": 0.002, "cfl": 1.5}}, "cfl"),
        ({"scene": TINY_SCENE, "config": {"grid": "fine"}}, "grid"),
        ({"scene": TINY_SCENE | {"t_end": 5.0, "output_interval": 0.1}}, "max_t_end"),
        ({"scene": TINY_SCENE | {"obstacles": [{"center": [9.0, 0.02]}]}}, "obstacles"),
        ({"scene": TINY_SCENE, "fields": ["h", "rho"]}, "fields"),
        ({"scene": TINY_SCENE, "run_dir": "/etc"}, "run_dir"),
    ],
)
def test_bad_job_requests_get_422_naming_the_field(api, body, says):
    response = api.post("/v1/jobs", json=body)
    assert response.status_code == 422, response.text
    assert says in detail_text(response)


def test_nan_in_raw_json_is_rejected(api):
    raw = '{"scene": {"t_end": NaN}, "config": {}}'
    response = api.post("/v1/jobs", content=raw, headers={"Content-Type": "application/json"})
    assert response.status_code == 422


@pytest.mark.parametrize(
    "path",
    [
        f"/v1/jobs/{'a' * 32}",
        f"/v1/jobs/{'a' * 32}/stream",
        f"/v1/jobs/{'a' * 32}/result",
        f"/v1/jobs/{'a' * 32}/grid",
        f"/v1/sweeps/{'b' * 32}",
        f"/v1/sessions/{'c' * 32}",
        "/v1/scenes/paper-2099",
    ],
)
def test_unknown_ids_get_404(api, path):
    response = api.get(path)
    assert response.status_code == 404
    assert "no " in detail_text(response) or "unknown" in detail_text(response)


@pytest.mark.parametrize("job_id", ["../../etc/passwd", "ABC", "0" * 31, "0" * 32 + ".h5"])
def test_malformed_ids_never_reach_the_filesystem(api, job_id):
    response = api.get(f"/v1/jobs/{job_id}/result")
    assert response.status_code in (404, 422)


def test_queue_limit_answers_429_naming_it(api):
    for _ in range(3):
        assert api.post("/v1/jobs", json={"scene": TINY_SCENE, "config": TINY_CONFIG}).status_code == 201
    response = api.post("/v1/jobs", json={"scene": TINY_SCENE, "config": TINY_CONFIG})
    assert response.status_code == 429
    assert "max_queued_jobs" in detail_text(response)


def test_bad_stream_parameters(api):
    job_id = api.get("/v1/jobs").json()["jobs"][0]["id"]
    assert api.get(f"/v1/jobs/{job_id}/stream", params={"every": 0}).status_code == 422
    assert api.get(f"/v1/jobs/{job_id}/stream", params={"fields": "rho"}).status_code == 422
    response = api.get(f"/v1/jobs/{job_id}/stream", headers={"Last-Event-ID": "frame-3"})
    assert response.status_code == 422 and "Last-Event-ID" in detail_text(response)


def test_bad_sweeps(api):
    base = {"scene": TINY_SCENE, "config": TINY_CONFIG}
    response = api.post("/v1/sweeps", json={"base": base, "grid": {"inlet.h1": [0.01]}})
    assert response.status_code == 422 and "'inlet.h1' is not a scene field" in detail_text(response)
    response = api.post("/v1/sweeps", json={"base": base, "points": [{"obstacles.3.center": [0.2, 0.02]}]})
    assert response.status_code == 422 and "no item 3" in detail_text(response)
    response = api.post("/v1/sweeps", json={"base": base, "points": [{}, {"inlet.h0": -1.0}]})
    assert response.status_code == 422
    assert response.json()["detail"][0]["loc"] == ["point", 1, "inlet", "h0"]
    jobs_before = len(api.get("/v1/jobs").json()["jobs"])
    response = api.post("/v1/sweeps", json={"base": base, "points": [{}] * 4})
    assert response.status_code == 429 and "max_queued_jobs" in detail_text(response)
    assert len(api.get("/v1/jobs").json()["jobs"]) == jobs_before  # nothing half-created
    response = api.post("/v1/sweeps", json={"base": base})
    assert response.status_code == 422 and "exactly one of 'grid' or 'points'" in detail_text(response)


def test_scenes(api):
    assert "paper-2022" in api.get("/v1/scenes").json()["presets"]
    report = api.post("/v1/scenes/validate", json=TINY_SCENE).json()
    assert report["obs_shape"] == [10, 15]
    # Eq. 15: m_dot = h0 W u0 rho_s = 0.015 * 0.04 * 1.1521 * 811.54 kg/s
    assert report["mass_flow_rate"] == pytest.approx(0.015 * 0.04 * 1.1521 * 811.54, rel=1e-12)
    assert api.get("/v1/scenes/paper-2022").json()["obstacles"][0]["center"] == [0.3, 0.1]


def test_open_session_limit_answers_429_naming_it():
    pytest.importorskip("granflow_env")
    app = create_app(Settings(data_dir=_DATA / "sessions", max_sessions=1))
    client = TestClient(app)
    body = {"env_id": "granflow/Chute-v0", "kwargs": {"scene": TINY_SCENE, "config": TINY_CONFIG}}
    first = client.post("/v1/sessions", json=body)
    assert first.status_code == 201
    response = client.post("/v1/sessions", json=body)
    assert response.status_code == 429 and "max_sessions (1)" in detail_text(response)
    assert client.delete(f"/v1/sessions/{first.json()['id']}").status_code == 204
    assert client.post("/v1/sessions", json=body).status_code == 201
