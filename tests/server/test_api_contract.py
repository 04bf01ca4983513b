"""The HTTP contract: explicit bad-input tests (schemathesis runs in test_schemathesis.py)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from service_cases import TINY_CONFIG, TINY_SCENE

from server import Settings, create_app

_DATA = Path(tempfile.mkdtemp(prefix="granflow-contract-"))


@pytest.fixture(scope="module")
def api():
    app = create_app(
        Settings(data_dir=_DATA / "explicit", workers=1, max_queued_jobs=3, max_cells=20_000, max_t_end=1.0)
    )

    async def queue_only(scope, receive, send):  # no lifespan: jobs stay queued
        if scope["type"] != "lifespan":
            await app(scope, receive, send)

    return TestClient(queue_only, base_url="http://127.0.0.1")


def detail_text(response) -> str:
    return str(response.json()["detail"])


@pytest.mark.parametrize(
    ("body", "says"),
    [
        ({"preset": "paper-2099"}, "Input should be 'paper-2022'"),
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
    assert response.json()["detail"][0]["loc"] == ["body", "points", 1, "inlet", "h0"]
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
    client = TestClient(app, base_url="http://127.0.0.1")
    body = {"env_id": "granflow/Chute-v0", "kwargs": {"scene": TINY_SCENE, "config": TINY_CONFIG}}
    first = client.post("/v1/sessions", json=body)
    assert first.status_code == 201
    response = client.post("/v1/sessions", json=body)
    assert response.status_code == 429 and "max_sessions (1)" in detail_text(response)
    assert client.delete(f"/v1/sessions/{first.json()['id']}").status_code == 204
    assert client.post("/v1/sessions", json=body).status_code == 201


# -- item 10: strict types, locations from the body ---------------------------------------


@pytest.mark.parametrize(
    ("path", "body", "loc"),
    [
        ("/v1/jobs", {"scene": TINY_SCENE, "config": {"dx": "0.004"}}, ["body", "config", "dx"]),
        ("/v1/jobs", {"scene": TINY_SCENE, "config": {"dx": True}}, ["body", "config", "dx"]),
        ("/v1/jobs", {"scene": TINY_SCENE | {"t_end": "0.2"}}, ["body", "scene", "t_end"]),
        ("/v1/sweeps", {"base": {"scene": TINY_SCENE, "config": {"dx": "0.004"}}, "points": [{}]},
         ["body", "base", "config", "dx"]),
        ("/v1/sweeps", {"base": {"scene": TINY_SCENE}, "points": [{"inlet.h0": "0.01"}]},
         ["body", "points", 0, "inlet", "h0"]),
        ("/v1/sweeps", {"base": {"scene": TINY_SCENE}, "points": [{"inlet.on_at_start": 1}]},
         ["body", "points", 0, "inlet", "on_at_start"]),
        ("/v1/sessions", {"env_id": "granflow/Chute-v0", "kwargs": {"scene": TINY_SCENE, "control_dt": "0.02"}},
         ["body", "kwargs", "control_dt"]),
        ("/v1/sessions", {"env_id": "granflow/Chute-v0", "kwargs": {"scene": TINY_SCENE, "config": {"dx": True}}},
         ["body", "kwargs", "config", "dx"]),
        ("/v1/sessions", {"env_id": "granflow/Chute-v0", "kwargs": {"scene": TINY_SCENE | {"t_end": True}}},
         ["body", "kwargs", "scene", "t_end"]),
        ("/v1/sessions", {"env_id": "granflow/Chute-v0", "kwargs": {"scene": "/etc/passwd"}},
         ["body", "kwargs", "scene"]),
        ("/v1/sessions", {"env_id": "granflow/Chute-v0", "kwargs": {"seed_file": "x"}},
         ["body", "kwargs", "seed_file"]),
    ],
)
def test_requests_validate_strictly_with_body_locations(api, path, body, loc):
    response = api.post(path, json=body)
    assert response.status_code == 422, response.text
    assert loc in [e["loc"] for e in response.json()["detail"]], response.text


# -- item 12: contract details ----------------------------------------------------------


def test_malformed_json_gets_400(api):
    response = api.post("/v1/jobs", content='{"preset": ', headers={"Content-Type": "application/json"})
    assert response.status_code == 400, response.text
    assert response.json()["detail"][0]["type"] == "json_invalid"


def test_unauthenticated_malformed_or_invalid_request_gets_401():
    app = create_app(Settings(data_dir=_DATA / "token", api_token="s3cret"))
    client = TestClient(app, base_url="http://127.0.0.1")
    for content in ('{"preset": ', '{"preset": "paper-2099"}'):
        response = client.post("/v1/jobs", content=content, headers={"Content-Type": "application/json"})
        assert response.status_code == 401, response.text
    response = client.post("/v1/jobs", content='{"preset": ', headers={"Content-Type": "application/json",
                                                                       "Authorization": "Bearer s3cret"})
    assert response.status_code == 400


@pytest.mark.parametrize("token", ["", "   "])
def test_empty_token_is_refused_at_start_up(token):
    with pytest.raises(ValueError, match="GRANFLOW_API_TOKEN is set but empty"):
        create_app(Settings(data_dir=_DATA / "empty-token", api_token=token))


@pytest.mark.parametrize(
    ("method", "path", "allow"),
    [
        ("PUT", f"/v1/sessions/{'c' * 32}", "DELETE, GET, HEAD"),
        ("DELETE", "/v1/jobs", "GET, HEAD, POST"),
        ("GET", f"/v1/jobs/{'a' * 32}/cancel", "POST"),
        ("OPTIONS", "/v1/scenes/validate", "POST"),
    ],
)
def test_allow_header_lists_every_method_of_the_path(api, method, path, allow):
    response = api.request(method, path)
    assert response.status_code == 405
    assert response.headers["allow"] == allow


def test_sweep_objective_must_be_a_diagnostic(api):
    body = {"base": {"scene": TINY_SCENE}, "points": [{}], "objective": "__class__"}
    response = api.post("/v1/sweeps", json=body)
    assert response.status_code == 422
    assert response.json()["detail"][0]["loc"] == ["body", "objective"]


def test_openapi_names_presets_env_ids_and_stream_events(api):
    document = api.get("/openapi.json").json()
    schemas = document["components"]["schemas"]
    preset = schemas["JobRequest-Input"]["properties"]["preset"]["anyOf"][0]
    assert set(preset["enum"]) >= {"paper-2022", "paper-2022-no-obstacle"}
    assert "granflow/Chute-v0" in schemas["SessionCreate-Input"]["properties"]["env_id"]["enum"]
    assert "ssd_over_d" in schemas["SweepRequest-Input"]["properties"]["objective"]["enum"]
    assert {"FrameEvent", "StreamEnd", "NDJSONEnd"} <= set(schemas)
    stream = document["paths"]["/v1/jobs/{job_id}/stream"]["get"]["responses"]["200"]["content"]
    events = stream["text/event-stream"]["schema"]["oneOf"]
    assert [e["properties"]["data"]["contentSchema"]["$ref"] for e in events] == [
        "#/components/schemas/FrameEvent", "#/components/schemas/StreamEnd"]


# -- item 13: messages ------------------------------------------------------------------


def test_absurd_chute_extent_names_the_field_and_range(api):
    response = api.post("/v1/scenes/validate", json=TINY_SCENE | {"chute": TINY_SCENE["chute"] | {"x_max": 1e300}})
    assert response.status_code == 422
    (error,) = response.json()["detail"]
    assert error["loc"] == ["body", "chute", "x_max"] and "less than or equal to 1000" in error["msg"]


# -- one typed path from request to solver -----------------------------------------------


@pytest.mark.parametrize(("solver", "config"), [("continuum", {"dx": 0.004}), ("dem", {"particle_scale": 3.0})])
def test_job_spec_config_is_the_solvers_config_model_and_survives_storage(solver, config):
    from server.schemas import JobRequest, JobSpec
    from solvers import SOLVER_KINDS, config_model

    spec = JobRequest(preset="paper-2022", solver=solver, config=config).resolve()
    assert type(spec.config) is config_model(solver) and spec.config.model_dump(include=set(config)) == config
    stored = JobSpec.model_validate_json(spec.model_dump_json())
    assert stored == spec and type(stored.config) is config_model(solver)
    schema = JobSpec.model_json_schema()["properties"]["config"]
    models = {ref["$ref"].rsplit("/", 1)[1] for ref in schema["oneOf"]}
    assert models == {config_model(k).__name__ for k in SOLVER_KINDS}
