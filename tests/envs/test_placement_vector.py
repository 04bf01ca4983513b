"""ObstaclePlacement-v1's native vector env: N placements evaluated together, each as the
single env scores it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from env_cases import SOLVER_CONFIGS, tiny_scene
from gymnasium.vector import AutoresetMode
from test_native_vector import assert_same

import granflow_env
from granflow_env.placement_vector import PlacementVectorEnv
from solvers.scene import InletSwitch


def placement_kwargs():
    """The tiny chute with an inlet shut-off at 0.08 s (scored before it): short runs."""
    scene = tiny_scene().model_copy(update={
        "t_end": 0.12, "inlet_schedule": [InletSwitch(t=0.08, on=False)]})
    return {"scene": scene, "config": SOLVER_CONFIGS["continuum"], "steady_window": 0.02,
            "check_interval": 0.02}


def test_batched_placements_equal_single_envs():
    """4 placements (one shared by two candidates, each between cell centres: 4 lattice runs
    apiece) in two same-step calls: rewards, observations and infos bitwise equal to
    SyncVectorEnv's 4 gym.make envs seeded seed + i."""
    native = gym.make_vec(granflow_env.PLACEMENT_V1, num_envs=4,
                          vectorization_mode="vector_entry_point", autoreset_mode="same_step",
                          **placement_kwargs())
    assert isinstance(native, PlacementVectorEnv) and native.batched
    sync = gym.make_vec(granflow_env.PLACEMENT_V1, num_envs=4, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
                        **placement_kwargs())
    rng = np.random.default_rng(4)
    assert_same(native.reset(seed=7), sync.reset(seed=7))
    for _ in range(2):
        actions = rng.uniform(-0.9, 0.9, size=(4, 2)).astype(np.float32)
        actions[3] = actions[1]
        batched, independent = native.step(actions), sync.step(actions)
        assert_same(batched, independent)
        assert batched[2].all() and np.isfinite(batched[1]).all()
        assert all(len(lattice) == 4 for lattice in batched[4]["final_info"]["lattice"])


def test_evaluate_is_reset_and_step():
    """The ask/tell call: the same candidate twice scores twice the same."""
    envs = PlacementVectorEnv(2, autoreset_mode="same_step", **placement_kwargs())
    rewards, infos = envs.evaluate(np.zeros((2, 2), dtype=np.float32))
    assert rewards[0] == rewards[1] and np.isfinite(rewards).all()
    placements = infos["final_info"]["placement"]
    assert placements[0] == placements[1]
