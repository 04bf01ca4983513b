"""Sessions over the real server: RemoteEnv passes check_env and reproduces the local env."""

from __future__ import annotations

import gymnasium
import numba
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from service_cases import TINY_CONFIG, TINY_SCENE

from clients.client import Client
from clients.errors import BadRequestError, NotFoundError
from clients.remote_env import RemoteEnv

granflow_env = pytest.importorskip("granflow_env", reason="granflow_env has not landed")

ENV_ID = "granflow/Chute-v0"
ENV_KWARGS = {
    "scene": TINY_SCENE,
    "config": TINY_CONFIG,
    "control_dt": 0.02,
    "report_timing": False,
}


def local_env():
    from solvers import Scene

    return gymnasium.make(ENV_ID, **(ENV_KWARGS | {"scene": Scene.model_validate(TINY_SCENE)}))


def test_remote_env_passes_check_env(live_server):
    with Client(live_server.url) as client:
        env = RemoteEnv(ENV_ID, client=client, **ENV_KWARGS)
        try:
            check_env(env, skip_render_check=True)
        finally:
            env.close()


def test_remote_rollout_equals_local_rollout(live_server):
    actions = [1, 1, 1, 0, 0, 1, 0, 1]
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # the server's envs share the two cores with this one
    local = local_env()
    with Client(live_server.url) as client:
        remote = RemoteEnv(ENV_ID, client=client, **ENV_KWARGS)
        assert remote.observation_space == local.observation_space
        assert remote.action_space == local.action_space
        try:
            lo, li = local.reset(seed=7)
            ro, ri = remote.reset(seed=7)
            assert_obs_equal(lo, ro)
            for action in actions:
                lo, lr, lt, ltr, li = local.step(action)
                ro, rr, rt, rtr, ri = remote.step(action)
                assert_obs_equal(lo, ro)
                assert (lr, lt, ltr) == (rr, rt, rtr)
                assert ri["t"] == li["t"] and ri["inlet"] == li["inlet"]
                for name, value in li["diagnostics"].items():
                    assert ri["diagnostics"][name] == pytest.approx(value, rel=0, abs=0)
        finally:
            remote.close()
            local.close()
            numba.set_num_threads(threads)
    assert lr > 0.0  # mass was delivered: the comparison is not between two empty chutes


def assert_obs_equal(local, remote) -> None:
    assert local.keys() == remote.keys()
    for key in local:
        assert remote[key].dtype == local[key].dtype
        np.testing.assert_array_equal(remote[key], local[key])


def test_session_errors(live_server):
    with Client(live_server.url) as client:
        with pytest.raises(BadRequestError, match="Input should be 'granflow/Chute-v0'"):
            client.create_session("CartPole-v1")
        with pytest.raises(BadRequestError, match="reads no files"):
            client.create_session(ENV_ID, scene="/etc/passwd")
        info = client.create_session(ENV_ID, **ENV_KWARGS)
        with pytest.raises(BadRequestError, match="reset the session"):
            client.step_session(info.id, 1)
        client.reset_session(info.id, seed=0)
        for bad in (
            2,
            0.5,
            [1, 0],
            {"shape": [], "dtype": "<i8", "data": "%%%"},
            {"shape": [2], "dtype": "<i8", "data": "AAAA"},
            "one",
        ):
            with pytest.raises(BadRequestError):
                client.step_session(info.id, bad)
        client.close_session(info.id)
        with pytest.raises(NotFoundError, match="no open session"):
            client.step_session(info.id, 1)
