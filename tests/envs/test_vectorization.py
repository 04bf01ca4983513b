"""Vectorising the envs as users do: Gymnasium's async workers after the parent stepped an env,
and stable-baselines3's SubprocVecEnv and DummyVecEnv under PPO."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numba
import pytest
from env_cases import ROOT, SOLVER_CONFIGS, tiny_scene

import granflow_env
from solvers import threading_layer

STEP_THEN_FORK = textwrap.dedent("""
    import sys
    import gymnasium as gym
    import numba
    import numpy as np
    sys.path.insert(0, {tests!r})
    import granflow_env
    from env_cases import SOLVER_CONFIGS, tiny_scene

    kwargs = {{"scene": tiny_scene(), "config": SOLVER_CONFIGS["continuum"]}}
    env = gym.make(granflow_env.CHUTE_ID, **kwargs)
    env.reset(seed=0)
    env.step(1)  # the parent runs parallel kernels before forking
    envs = gym.make_vec(granflow_env.CHUTE_ID, 2, vectorization_mode="async", **kwargs)
    envs.reset(seed=0)
    for _ in range(5):
        obs, rewards, *_ = envs.step(np.array([1, 1]))
    _, single, *_ = env.step(1)
    for _ in range(3):
        env.step(1)
    print(numba.threading_layer(), rewards.tolist(), obs["h"].sum())
    envs.close()
""")


def run_script(source: str, **env_vars) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    env.pop("NUMBA_THREADING_LAYER", None)
    env.update(env_vars)
    return subprocess.run([sys.executable, "-c", source], capture_output=True, text=True,
                          env=env, timeout=600)


def test_async_make_vec_forks_after_the_parent_stepped():
    """The default context (fork on Linux) after a step: granflow runs numba on TBB."""
    result = run_script(STEP_THEN_FORK.format(tests=str(ROOT / "tests" / "envs")))
    assert result.returncode == 0, result.stderr[-2000:]
    layer, rewards, mass = result.stdout.split(maxsplit=1)[0], *result.stdout.rsplit(maxsplit=1)
    assert layer == "tbb"
    assert float(mass) > 0.0 and "[0.0, 0.0]" not in rewards, "both workers delivered material"


def test_granflow_picks_tbb_from_the_wheel_unless_the_user_chose():
    assert threading_layer.tbb_library() is not None, "the tbb wheel is a granflow dependency"
    assert numba.config.THREADING_LAYER == threading_layer.FORK_SAFE_LAYER
    script = "import solvers, numba; print(numba.config.THREADING_LAYER)"
    chosen = run_script(script, NUMBA_THREADING_LAYER="workqueue")
    assert chosen.stdout.strip() == "workqueue", chosen.stderr


@pytest.fixture
def task_kwargs():
    return {"scene": tiny_scene().model_copy(update={"t_end": 0.05}),
            "config": SOLVER_CONFIGS["continuum"], "randomize": {"h0": (0.004, 0.008)}}


@pytest.mark.parametrize("vec_env", ["DummyVecEnv", "SubprocVecEnv"])
def test_sb3_ppo_learns_through_a_vec_env(vec_env, task_kwargs):
    """Two PPO updates on 2 envs. SubprocVecEnv's forkserver workers import nothing of the
    parent, so the id names its module ("granflow_env:granflow/Chute-v0", as docs/envs.md says)."""
    import stable_baselines3 as sb3
    from stable_baselines3.common import vec_env as vec
    from stable_baselines3.common.env_util import make_vec_env

    envs = make_vec_env(f"granflow_env:{granflow_env.CHUTE_ID}", n_envs=2, seed=0, env_kwargs=task_kwargs,
                        vec_env_cls=getattr(vec, vec_env))
    model = sb3.PPO("MultiInputPolicy", envs, n_steps=8, batch_size=8, n_epochs=1, seed=0)
    model.learn(total_timesteps=32)
    assert model.num_timesteps == 32
    obs = envs.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (2,) and set(actions.tolist()) <= {0, 1}
    envs.close()
