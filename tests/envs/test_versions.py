"""Every registered id: check_env with its defaults, same-seed rollouts, v1's conventions, and
ObstaclePlacement-v1's objective (exact zone, smooth below the cell size, scoring window)."""

from __future__ import annotations

import math
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_cases import ROOT, SOLVER_CONFIGS, SOLVER_KINDS, tiny_scene
from gymnasium.utils.env_checker import check_env

import granflow_env
from granflow_env.placement import scoring_end
from solvers import InletSwitch, load_scene

sys.path.insert(0, str(ROOT / "benchmarks"))
from placement_ripple import smoothness  # noqa: E402


def warnings_of_check_env(env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    return [str(w.message) for w in caught if "gymnasium" in w.filename]


@pytest.mark.parametrize("env_id", [granflow_env.CHUTE_V1, granflow_env.PLACEMENT_V1,
                                    *granflow_env.TASK_IDS])
def test_check_env_passes_without_warnings_for_v1_defaults(env_id):
    """paper-2022 (the tasks: their own scenes) and every default of the id (v0's:
    tests/envs/test_chute.py, test_placement.py)."""
    assert warnings_of_check_env(gym.make(env_id)) == []


@pytest.mark.parametrize("env_id", granflow_env.IDS)
@pytest.mark.parametrize("kind", SOLVER_KINDS)
def test_same_seed_gives_the_same_rollout_for_every_id(env_id, kind):
    kwargs = {"scene": tiny_scene().model_copy(update={"t_end": 0.06}), "solver": kind,
              "config": SOLVER_CONFIGS[kind]}
    if env_id in granflow_env.CHUTE_IDS:
        kwargs["randomize"] = {"h0": (0.003, 0.009)}

    def rollout(seed):
        env = gym.make(env_id, **kwargs)
        env.action_space.seed(5)
        obs, _ = env.reset(seed=seed)
        frames, rewards, done = [obs], [], False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            frames.append(obs)
            rewards.append(reward)
            done = terminated or truncated
        env.close()
        return frames, rewards

    (frames_a, rewards_a), (frames_b, rewards_b) = rollout(11), rollout(11)
    assert rewards_a == rewards_b and len(frames_a) == len(frames_b)
    for a, b in zip(frames_a, frames_b, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])


def test_chute_v1_spec_has_the_episode_length():
    assert gym.spec(granflow_env.CHUTE_V1).max_episode_steps == 130 == granflow_env.episode_steps(1.3, 0.01)
    assert gym.spec(granflow_env.PLACEMENT_V1).max_episode_steps == 1
    env = gym.wrappers.TimeAwareObservation(gym.make(granflow_env.CHUTE_V1, config={"dx": 0.004}),
                                             flatten=False)
    obs, _ = env.reset(seed=0)
    assert obs["time"].shape == (1,), "TimeAwareObservation needs no max_episode_steps by hand"
    short = gym.make_vec(granflow_env.CHUTE_V1, 1, vectorization_mode="vector_entry_point",
                         scene=tiny_scene(), config={"dx": 0.002}, control_dt=0.001)
    with pytest.raises(ValueError, match="pass max_episode_steps=200"):
        short.reset(seed=0)


@pytest.mark.parametrize("env_id", granflow_env.IDS)
def test_close_releases_the_solver(env_id):
    env = gym.make(env_id, scene=tiny_scene(), config={"dx": 0.002})
    env.reset(seed=0)
    env.close()
    assert env.unwrapped._solver is None
    with pytest.raises(RuntimeError, match="closed"):
        env.unwrapped.step(env.action_space.sample())
    with pytest.raises(RuntimeError, match="closed"):
        env.unwrapped.reset(seed=0)


def test_v1_placement_defaults():
    env = gym.make(granflow_env.PLACEMENT_V1, scene=tiny_scene(), config={"dx": 0.002}).unwrapped
    assert env.normalized_actions and env.lattice and env.stop_at_shutoff
    assert env.action_space.low.tolist() == [-1.0, -1.0]
    v0 = gym.make(granflow_env.PLACEMENT_ID, scene=tiny_scene(), config={"dx": 0.002}).unwrapped
    assert not (v0.normalized_actions or v0.lattice or v0.stop_at_shutoff)


def placement_v1(**extra):
    kwargs = {"scene": tiny_scene(), "config": {"dx": 0.002}, "normalized_actions": False, **extra}
    return gym.make(granflow_env.PLACEMENT_V1, **kwargs)


def score(env, x, y):
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([x, y]))
    return reward, info


def test_placement_reward_is_smooth_and_symmetric_below_the_cell_size():
    """The cheap version of benchmarks/placement_ripple.py's line: the tiny chute's 10 mm
    cylinder at x = 0.175 m, y from 16 to 24 mm in 0.1 mm steps (2 mm cells): one maximum,
    no finite difference against the fitted slope where it is significant, the fit's axis
    on the centre line y = 20 mm within 0.1 mm, the line mirror-symmetric."""
    env = placement_v1()
    y = np.round(np.arange(0.016, 0.024 + 1e-9, 0.0001), 7)
    r = np.array([score(env, 0.175, v)[0] for v in y])
    crit = smoothness(y, r, cell=0.002)
    assert crit["local_maxima"] <= 2, crit
    assert crit["fd_checked"] > 20 and crit["fd_wrong_sign"] == 0, crit
    assert abs(crit["axis"] - 0.020) <= 1e-4, crit
    assert crit["mirror"] < 1e-9, crit


def test_lattice_interpolates_runs_on_cell_centres():
    env = placement_v1()
    on_lattice, info = score(env, 0.175, 0.019)
    assert len(info["lattice"]) == 1, "x = 0.175 and y = 0.019 m are cell centres: one run"
    other, _ = score(env, 0.175, 0.021)
    between, info = score(env, 0.175, 0.0195)
    assert [w for _, w in info["lattice"]] == pytest.approx([0.75, 0.25])
    assert between == pytest.approx(0.75 * on_lattice + 0.25 * other, rel=1e-12)
    near, _ = score(env, 0.175, 0.0195 + 1e-6)
    assert abs(near - between) <= abs(other - on_lattice) * 1e-6 / 0.002 * 1.001, "continuous"
    raw = placement_v1(lattice=False)
    assert score(raw, 0.175, 0.019)[0] == on_lattice, "a lattice point is the single run"


def test_every_objective_is_in_info_and_the_reward_is_one_of_them():
    env = placement_v1()
    reward, info = score(env, 0.17, 0.02)
    assert set(info["objectives"]) == {"protect_zone", "least_peak_thickness", "largest_vacuum_area"}
    assert info["objectives"]["protect_zone"] == reward
    peak = placement_v1(reward="least_peak_thickness")
    assert score(peak, 0.17, 0.02)[0] == pytest.approx(info["objectives"]["least_peak_thickness"],
                                                      rel=1e-12)


def test_failure_reward_is_one_objective_range_below_the_reference_design():
    env = placement_v1(n_obstacles=2)
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.array([0.17, 0.02, 0.171, 0.021]))
    assert terminated and info["failure"] == "infeasible"
    reference = env.unwrapped.reference_design()
    assert len(reference) == 2 and reference[0][0] < reference[1][0]
    ok = placement_v1(n_obstacles=2, lattice=False)
    ok.reset(seed=0)
    _, r_ref, *_ = ok.step(np.array([p for x, y, _ in reference for p in (x, y)]))
    assert reward == pytest.approx(2.0 * r_ref, rel=1e-12), "r_ref - 1 * |r_ref|, r_ref < 0"
    v0 = gym.make(granflow_env.PLACEMENT_ID, scene=tiny_scene(), config={"dx": 0.002}).unwrapped
    assert abs(v0.failure_reward) > 20 * abs(reward), "v0's worst case dwarfs the objective"


def test_scoring_stops_before_the_inlet_shut_off():
    paper = load_scene("paper-2022")
    assert scoring_end(paper) == 1.0
    assert scoring_end(paper.model_copy(update={"inlet_schedule": []})) == 1.3
    off_on = [InletSwitch(t=0.1, on=False), InletSwitch(t=0.2, on=True), InletSwitch(t=0.5, on=False)]
    assert scoring_end(paper.model_copy(update={"inlet_schedule": off_on})) == 0.1
    scene = tiny_scene().model_copy(update={"t_end": 0.3, "inlet_schedule": [InletSwitch(t=0.12, on=False)]})
    env = placement_v1(scene=scene, steady_tol=1e-9, lattice=False)
    _, info = score(env, 0.17, 0.02)
    assert not info["steady"] and math.isclose(info["t"], 0.12), "the window [0.02, 0.12] s"
