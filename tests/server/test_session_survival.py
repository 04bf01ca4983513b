"""Issue 25, findings 1 and 2, on a real server: a session's env runs in its own process
(a crash there fails that session only), DEM sessions step, and the routine mistakes of a
session (a step past the episode's end, bad ``reward_kwargs``) get 4xx with the reason."""

from __future__ import annotations

import importlib.util
import signal

import httpx
import psutil
import pytest
from service_cases import TINY_CONFIG, TINY_SCENE, serve

from clients.client import Client
from clients.errors import EpisodeEndedError
from clients.remote_env import RemoteEnv

pytest.importorskip("granflow_env", reason="granflow_env has not landed")

ENV_ID = "granflow/Chute-v0"
# 0.04 s of flow in two control steps
SHORT = {"scene": TINY_SCENE | {"t_end": 0.04}, "config": TINY_CONFIG, "control_dt": 0.02, "report_timing": False}


def _children(pid: int) -> set[int]:
    return {p.pid for p in psutil.Process(pid).children(recursive=True)}


def test_a_session_runs_in_its_own_process_whose_death_fails_only_that_session(tmp_path):
    # no warm host: the process a creation starts is that session's (tests/server/test_warm_hosts.py
    # checks that a session takes a waiting host)
    with (serve(tmp_path / "data", workers=1, env={"GRANFLOW_SESSION_WARM_HOSTS": "0"}) as live_server,
          httpx.Client(base_url=live_server.url, timeout=60.0) as http):
        server_pid = live_server.process.pid
        before = _children(server_pid)
        first = http.post("/v1/sessions", json={"env_id": ENV_ID, "kwargs": SHORT}).json()["id"]
        hosts = _children(server_pid) - before
        assert len(hosts) == 1, "the session's env has no process of its own"
        assert http.post(f"/v1/sessions/{first}/reset", json={"seed": 0}).status_code == 200
        other = http.post("/v1/sessions", json={"env_id": ENV_ID, "kwargs": SHORT}).json()["id"]
        assert http.post(f"/v1/sessions/{other}/reset", json={"seed": 0}).status_code == 200

        # what an LLVM abort in a numba kernel does to the process running it
        psutil.Process(hosts.pop()).send_signal(signal.SIGABRT)
        answer = http.post(f"/v1/sessions/{first}/step", json={"action": 1})
        assert answer.status_code == 503
        assert "SIGABRT" in answer.json()["detail"]
        assert http.get("/healthz").status_code == 200
        assert http.post(f"/v1/sessions/{first}/step", json={"action": 1}).status_code == 404
        # the other session, and new ones, go on
        assert http.post(f"/v1/sessions/{other}/step", json={"action": 1}).status_code == 200
        assert http.delete(f"/v1/sessions/{other}").status_code == 204
        assert live_server.process.poll() is None


def test_stepping_past_the_end_of_an_episode_is_a_409_and_remote_env_raises_runtime_error(live_server):
    with Client(live_server.url) as client:
        env = RemoteEnv(ENV_ID, client=client, **SHORT)
        try:
            env.reset(seed=1)
            truncated = [env.step(1)[3] for _ in range(2)]
            assert truncated == [False, True]
            with pytest.raises(EpisodeEndedError, match="409.*call reset") as ended:
                env.step(1)
            assert isinstance(ended.value, RuntimeError)  # as the local env raises
            env.reset(seed=1)  # and the session is usable again
            assert env.step(1)[3] is False
        finally:
            env.close()


def test_bad_reward_kwargs_are_refused_at_creation_naming_the_field(live_server):
    with httpx.Client(base_url=live_server.url, timeout=60.0) as http:
        answer = http.post("/v1/sessions", json={"env_id": ENV_ID, "kwargs": SHORT | {"reward_kwargs": {"bogus": 1}}})
        assert answer.status_code == 422
        (error,) = answer.json()["detail"]
        assert error["loc"] == ["body", "kwargs", "reward_kwargs", "bogus"]
        assert "mass_delivered" in error["msg"]
        kwargs = SHORT | {"reward": "shock_height_penalty", "reward_kwargs": {"limit": "high"}}
        answer = http.post("/v1/sessions", json={"env_id": ENV_ID, "kwargs": kwargs})
        assert answer.status_code == 422
        assert answer.json()["detail"][0]["loc"] == ["body", "kwargs", "reward_kwargs", "limit"]


@pytest.mark.skipif(importlib.util.find_spec("solvers.dem.solver") is None, reason="no DEM solver")
def test_a_dem_session_steps_in_its_host_process(live_server):
    kwargs = SHORT | {"solver": "dem", "config": {}}
    with httpx.Client(base_url=live_server.url, timeout=600.0) as http:
        created = http.post("/v1/sessions", json={"env_id": ENV_ID, "kwargs": kwargs})
        assert created.status_code == 201, created.text
        session = created.json()["id"]
        assert http.post(f"/v1/sessions/{session}/reset", json={"seed": 0}).status_code == 200
        step = http.post(f"/v1/sessions/{session}/step", json={"action": 1})
        assert step.status_code == 200, step.text
        assert step.json()["info"]["t"] == pytest.approx(0.02, abs=1e-9)
        assert http.delete(f"/v1/sessions/{session}").status_code == 204
    assert live_server.process.poll() is None
