"""granflow/Chute-v1's native vector env: the same trajectories as N independent envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from env_cases import SOLVER_CONFIGS, SOLVER_KINDS, tiny_scene

import granflow_env
from granflow_env.rewards import CHUTE_REWARDS
from granflow_env.vector import MODES, ChuteVectorEnv, batched_infos
from solvers.continuum.batch import DIAGNOSTIC_NAMES

RANDOMIZE = {"h0": (0.003, 0.010), "u0": (0.6, 1.4), "delta_deg": (16.0, 20.0),
             "obstacle_jitter": 0.004}
"""Every per-scene parameter the batch carries: inlet, friction, obstacle position."""


def kwargs(kind="continuum", t_end=0.05):
    return {"scene": tiny_scene().model_copy(update={"t_end": t_end}), "solver": kind,
            "config": SOLVER_CONFIGS[kind], "randomize": RANDOMIZE}


def rollout(envs, steps, seed=3):
    rng = np.random.default_rng(0)
    obs, info = envs.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(steps):
        out.append(envs.step(rng.integers(0, 2, size=envs.num_envs)))
    return out


def assert_same(a, b):
    """Bitwise: the same kernels on the same arrays in the same order."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_same(a[key], b[key])
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_same(x, y)
    elif isinstance(a, np.ndarray) and a.dtype == object:
        for x, y in zip(a, b, strict=True):
            assert_same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


def test_batched_infos_are_gymnasiums_add_info():
    """Every value kind, nested dicts, final_obs, keys some sub-envs lack and a sub-env given
    twice: the same keys, values, dtypes and masks as _add_info called entry by entry."""
    entries = [
        (0, {"t": 0.1, "inlet": True, "clipped_cells": 3, "diagnostics": {"h2": 0.01}}),
        (2, {"t": 0.2, "inlet": False, "clipped_cells": 0, "diagnostics": {"h2": 0.02, "u1": 1.5},
             "termination": "diverged", "spin": np.float32(2.0), "row": np.arange(3.0)}),
        (1, {"final_obs": {"h": np.ones(2)}, "final_info": {"t": 0.3}}),
        (1, {"t": 0.0, "inlet": True, "clipped_cells": 1, "diagnostics": {}}),
        (0, {"t": 0.4}),
    ]
    reference: dict = {}
    dummy = gym.vector.VectorEnv()
    dummy.num_envs = 3
    for i, info in entries:
        reference = dummy._add_info(reference, info, i)
    ours = batched_infos(entries, 3)

    def same(a, b):
        assert list(a) == list(b)
        for key in a:
            if isinstance(a[key], dict):
                same(a[key], b[key])
            else:
                assert a[key].dtype == b[key].dtype, key
                assert_same(a[key], b[key])

    same(ours, reference)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_native_trajectories_equal_independent_envs(mode):
    """3 randomised scenes (each its own inlet, friction and obstacle offset) over 12 steps of
    5-step episodes, autoresets included: observations, rewards, flags and infos bitwise equal
    to SyncVectorEnv's N gym.make envs seeded seed + i."""
    native = gym.make_vec(granflow_env.CHUTE_V1, num_envs=3, vectorization_mode="vector_entry_point",
                          autoreset_mode=mode, **kwargs())
    assert isinstance(native, ChuteVectorEnv)
    assert native.metadata["autoreset_mode"] == MODES[mode]
    sync = gym.make_vec(granflow_env.CHUTE_V1, num_envs=3, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": MODES[mode]}, **kwargs())
    assert native.single_observation_space == sync.single_observation_space
    assert native.action_space == sync.action_space
    a, b = rollout(native, 12), rollout(sync, 12)
    assert_same(a, b)
    h0 = {round(float(env.scene.inlet.h0), 9) for env in native.unwrapped.envs}
    assert len(h0) == 3, "the scenes of one batch differ"
    assert any(step[3].any() for step in a[1:]), "an episode ended within the rollout"
    native.close()
    with pytest.raises(RuntimeError, match="closed"):
        native.step(np.ones(3, dtype=np.int64))


def _delivered_per_wet_cell(outcome):
    """A user's reward: kg delivered per wet observation cell (reads the observation)."""
    wet = int((outcome.obs.h > 0.0).sum())
    return (outcome.diagnostics["mass_out"] - outcome.previous_diagnostics["mass_out"]) / max(wet, 1)


REWARD_CASES = {**{name: {"reward": name} for name in CHUTE_REWARDS},
                "shock_limit_kwargs": {"reward": "delivery_with_shock_limit",
                                       "reward_kwargs": {"limit": 0.004}},
                "callable": {"reward": _delivered_per_wet_cell}}
"""Every built-in reward (batched on StepOutcomes), one with kwargs, and a callable one (the
sub-envs' own _end_step)."""


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("reward", list(REWARD_CASES))
def test_native_rewards_and_clipped_coarse_observations_equal_independent_envs(reward, mode):
    """Each reward path over 12 steps of 5-step episodes on a coarse observation grid (5 x 5
    blocks of the 10 x 15 cells) with bounds low enough that values are clipped: observations,
    rewards, flags and infos (clipped_cells included) bitwise SyncVectorEnv's."""
    case = {**kwargs(), **REWARD_CASES[reward], "obs_shape": (5, 5), "h_max": 0.004,
            "speed_max": 1.0}
    native = gym.make_vec(granflow_env.CHUTE_V1, num_envs=3, vectorization_mode="vector_entry_point",
                          autoreset_mode=mode, **case)
    sync = gym.make_vec(granflow_env.CHUTE_V1, num_envs=3, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": MODES[mode]}, **case)
    assert native.unwrapped._batched_end == (reward != "callable")
    a, b = rollout(native, 12), rollout(sync, 12)
    assert_same(a, b)
    assert any(step[4]["clipped_cells"].any() for step in a[1:]), "values were clipped"
    assert any(step[1].any() for step in a[1:]), "some reward is nonzero"


def test_report_timing_steps_each_sub_env_on_its_own():
    """With report_timing the steps end in each sub-env's _end_step: wall times per sub-env."""
    native = gym.make_vec(granflow_env.CHUTE_V1, num_envs=2, vectorization_mode="vector_entry_point",
                          report_timing=True, **kwargs())
    assert not native.unwrapped._batched_end
    native.reset(seed=0)
    *_, info = native.step(np.ones(2, dtype=np.int64))
    assert info["_wall_time"].all() and (info["wall_time"] >= info["solver_wall_time"]).all()


@pytest.mark.parametrize("kind", SOLVER_KINDS)
def test_native_matches_single_envs_on_both_solvers(kind):
    """Sub-env i equals gym.make reset with seed + i (the DEM loops over its sub-envs)."""
    native = gym.make_vec(granflow_env.CHUTE_V1, num_envs=2, vectorization_mode="vector_entry_point",
                          **kwargs(kind, t_end=0.03))
    obs, _ = native.reset(seed=7)
    singles = [gym.make(granflow_env.CHUTE_V1, **kwargs(kind, t_end=0.03)) for _ in range(2)]
    for i, env in enumerate(singles):
        single_obs, _ = env.reset(seed=7 + i)
        np.testing.assert_array_equal(obs["h"][i], single_obs["h"])
    for step in range(3):
        actions = np.array([1, step % 2])
        obs, rewards, *_ = native.step(actions)
        for i, env in enumerate(singles):
            single_obs, reward, *_ = env.step(int(actions[i]))
            np.testing.assert_array_equal(obs["h"][i], single_obs["h"])
            assert rewards[i] == reward


def test_native_vector_env_checks_its_arguments():
    with pytest.raises(ValueError, match="num_envs must be"):
        ChuteVectorEnv(0, **kwargs())
    with pytest.raises(ValueError, match="autoreset_mode must be"):
        ChuteVectorEnv(2, autoreset_mode="disabled", **kwargs())
    with pytest.raises(ValueError, match="num_envs must be at most"):
        ChuteVectorEnv(10**6, **kwargs())
    envs = ChuteVectorEnv(2, **kwargs())
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="actions must have shape"):
        envs.step(np.ones(3, dtype=np.int64))
    with pytest.raises(ValueError, match="action must be 0"):
        envs.step(np.array([1.5, 0.0]))


def test_a_diverging_scene_terminates_alone_with_time_and_place():
    """A non-finite thickness in scene 1's state: its sub-env terminates with the solver's
    message (time and cell), reward 0; scene 0 goes on as if alone."""
    native = gym.make_vec(granflow_env.CHUTE_V1, num_envs=2, vectorization_mode="vector_entry_point",
                          **kwargs(t_end=0.1))
    single = gym.make(granflow_env.CHUTE_V1, **kwargs(t_end=0.1))
    native.reset(seed=0)
    single.reset(seed=0)
    for _ in range(3):
        native.step(np.ones(2, dtype=np.int64))
        single.step(1)
    solver = native.unwrapped.envs[1].solver
    solver._ws.U[0][solver._ws.U[0] > 0.0] = np.nan
    obs, rewards, terminated, truncated, info = native.step(np.ones(2, dtype=np.int64))
    single_obs, single_reward, *_ = single.step(1)
    assert terminated.tolist() == [False, True] and rewards[1] == 0.0
    assert info["_termination"].tolist() == [False, True]
    assert "non-finite or negative thickness at t=0.03" in info["termination"][1]
    assert "cell (i=" in info["termination"][1]
    np.testing.assert_array_equal(obs["h"][0], single_obs["h"])
    assert rewards[0] == single_reward


def test_sb3_adapter_steps_like_dummy_vec_env():
    """SB3VecEnv over the native env (same-step autoreset) against SB3's DummyVecEnv over
    gym.make envs: the same observations, rewards, dones and terminal observations for the
    same seeds and actions; and PPO trains on it."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from granflow_env.sb3 import SB3VecEnv

    native = SB3VecEnv(gym.make_vec(granflow_env.CHUTE_V1, num_envs=2,
                                    vectorization_mode="vector_entry_point",
                                    autoreset_mode="same_step", **kwargs()))
    dummy = DummyVecEnv([lambda: gym.make(granflow_env.CHUTE_V1, **kwargs()) for _ in range(2)])
    native.seed(4)
    dummy.seed(4)
    assert_same(native.reset(), dummy.reset())
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(8):
        actions = rng.integers(0, 2, size=2)
        native.step_async(actions)
        dummy.step_async(actions)
        (obs_a, rew_a, done_a, info_a), (obs_b, rew_b, done_b, info_b) = native.step_wait(), dummy.step_wait()
        assert_same(obs_a, obs_b)
        assert_same(rew_a, rew_b)
        assert_same(done_a, done_b)
        ended += int(done_a.sum())
        for a, b in zip(info_a, info_b, strict=True):
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                assert_same(a["terminal_observation"], b["terminal_observation"])
    assert ended == 2, "both 5-step episodes ended within the 8 steps"
    model = PPO("MultiInputPolicy", native, n_steps=16, batch_size=16, n_epochs=1, seed=0)
    model.learn(total_timesteps=32)
    assert model.num_timesteps >= 32
    native.close()


@pytest.mark.parametrize("scene", ["tiny", "paper"])
def test_batched_readings_equal_each_solvers(scene):
    """SolverBatch.readings over 3 randomised scenes gives each solver's observe() and
    diagnostics() bit for bit (NaN where it has NaN), on a whole-width grid with cut cells
    and a mirrored half grid."""
    if scene == "tiny":
        envs = ChuteVectorEnv(3, **kwargs(t_end=0.2))
    else:
        envs = ChuteVectorEnv(3, scene="paper-2022", config={"dx": 0.008},
                              randomize={"h0": (0.006, 0.010), "u0": (1.0, 1.5)})
    modes, shocks = set(), 0
    rng = np.random.default_rng(1)
    envs.reset(seed=5)
    for _ in range(12):
        envs.step(rng.integers(0, 2, size=3))
        fields, table = envs._batch.readings()
        np.testing.assert_array_equal(envs._batch.t, [env.solver.t for env in envs.envs])
        for k, env in enumerate(envs.envs):
            own = env.solver.diagnostics()
            assert list(own) == list(DIAGNOSTIC_NAMES)
            np.testing.assert_array_equal(table[k], np.array(list(own.values())))
            observation = env.solver._observation(
                fields[k], float(table[k, DIAGNOSTIC_NAMES.index("V_pa")]), env.solver.t,
                env.solver.inlet_on)
            assert_same(vars(observation), vars(env.solver.observe()))
            modes.add(env.solver.grid.mode)
            shocks += np.isfinite(table[k, DIAGNOSTIC_NAMES.index("h1_upstream")])
    assert shocks > 0
    assert modes == {"full" if scene == "tiny" else "half"}


def test_pairwise_sum_is_numpys():
    """Means in the batched diagnostics use numpy's own summation order."""
    from solvers.continuum.batch_diagnostics import pairwise_sum

    rng = np.random.default_rng(2)
    for n in [*range(1, 140), 255, 1000, 4099]:
        a = rng.random(n + 3) * 10.0 ** rng.uniform(-6, 3, n + 3)
        assert pairwise_sum(a, 3, n) == np.add.reduce(a[3:])


def test_numpy_order_sum_is_numpys():
    """The continuum's thickness sums (masses) add as numpy's sum does: a strided interior
    view in blocks of whole rows, a contiguous product in one pairwise sum, rows wider than
    numpy's buffer one by one."""
    from solvers.continuum.batch_readings import NUMPY_BUFFER, numpy_order_sum

    rng = np.random.default_rng(3)
    for ny, nx in [(1, 7), (3, 1), (20, 30), (64, 127), (90, 200), (2, 9000), (300, 41)]:
        state = rng.random((ny + 4, nx + 4)) * 10.0 ** rng.uniform(-8, 0, (ny + 4, nx + 4))
        view = state[2:-2, 2:-2]
        product = view * rng.random(view.shape)
        assert numpy_order_sum(view, False, NUMPY_BUFFER) == view.sum()
        assert numpy_order_sum(product, True, NUMPY_BUFFER) == product.sum()


def test_a_batch_books_its_solvers_and_lets_a_replaced_one_go_with_its_own_books():
    """A bound solver's time and step counts are its row of the batch's table: a batch step
    moves them as solver.step does; a solver replaced by bind keeps its own."""
    from solvers import make_solver
    from solvers.continuum.batch import SolverBatch

    scene = tiny_scene().model_copy(update={"t_end": 0.05})
    a, b, alone = (make_solver("continuum", scene, SOLVER_CONFIGS["continuum"]) for _ in range(3))
    batch = SolverBatch([a, b])
    batch.advance(np.full(2, 0.01), np.ones(2, dtype=bool))
    alone.step(0.01, inlet=True)
    for solver in (a, b):
        assert (solver.t, solver.steps, solver.cell_updates, solver.inlet_on) == (
            alone.t, alone.steps, alone.cell_updates, True)
        np.testing.assert_equal(solver.diagnostics(), alone.diagnostics())
    batch.bind(1, alone)
    batch.advance(np.full(2, 0.01), np.zeros(2, dtype=bool))
    assert b.t == 0.01 and a.t == alone.t == 0.02 and not alone.inlet_on and b.inlet_on
    np.testing.assert_array_equal(batch.t, [0.02, 0.02])
