"""granflow/ObstaclePlacement-v0: conformance, admissible actions and the design objectives."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_cases import SOLVER_KINDS
from gymnasium.utils.env_checker import check_env

import granflow_env
from granflow_env import placement
from granflow_env.rewards import PLACEMENT_WORST, supplied_mass
from solvers import SolverDivergedError

ACTION_SCALE_WARNING = "symmetric and normalized space"
"""check_env's advice for Box actions; placements are in metres on purpose."""

WIDE_REGION = (0.16, 0.19, 0.005, 0.035)
"""Admissible centres (m) reaching close to the side wall y = 0 of the tiny chute."""
ZONE = (0.195, 0.21, 0.015, 0.025)
"""Protected rectangle (m): the last 15 mm of the tiny chute, 10 mm wide on its centre line."""


def make(env_kwargs, kind="continuum", **extra):
    return gym.make(granflow_env.PLACEMENT_ID, **env_kwargs(kind, **extra))


def gym_warnings_of_check_env(env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    return [str(w.message) for w in caught if "gymnasium" in w.filename]


@pytest.mark.parametrize("kind", SOLVER_KINDS)
def test_check_env_passes_with_the_defaults(kind):
    """paper-2022, the solver's default config for the env, nothing else given."""
    env = gym.make(granflow_env.PLACEMENT_ID, **({} if kind == "continuum" else {"solver": kind}))
    warned = gym_warnings_of_check_env(env)
    assert all(ACTION_SCALE_WARNING in w for w in warned), warned


def test_check_env_has_no_advice_for_normalized_actions(env_kwargs, tiny_scene):
    short = tiny_scene.model_copy(update={"t_end": 0.05})
    env = make(env_kwargs, scene=short, normalized_actions=True, render_mode="rgb_array")
    assert gym_warnings_of_check_env(env) == []


def test_action_space_is_the_admissible_region(env_kwargs):
    env = make(env_kwargs, region=WIDE_REGION, n_obstacles=2, diameter_range=(0.004, 0.012))
    space = env.action_space
    assert space.dtype == np.float32 and space.shape == (6,)
    np.testing.assert_allclose(space.low, np.float32([0.16, 0.005, 0.004] * 2))
    np.testing.assert_allclose(space.high, np.float32([0.19, 0.035, 0.012] * 2))


def test_actions_outside_the_region_are_clipped(env_kwargs):
    env = make(env_kwargs, region=WIDE_REGION)
    env.reset(seed=0)
    obs_out, reward_out, terminated, truncated, info = env.step(np.float32([0.30, -0.02]))
    assert terminated and not truncated
    assert info["clipped"]
    (x, y, d), = info["placement"]
    assert (x, y) == pytest.approx((0.19, 0.005), abs=1e-7) and d == 0.01
    env.reset(seed=0)
    corner = np.array([WIDE_REGION[1], WIDE_REGION[2]])
    obs_in, reward_in, *_, info_in = env.step(corner)
    assert not info_in["clipped"] and info_in["placement"] == info["placement"]
    assert reward_in == reward_out
    np.testing.assert_array_equal(obs_in["h"], obs_out["h"])


def test_float64_actions_on_the_region_bounds_are_not_clipped(env_kwargs):
    env = make(env_kwargs, region=WIDE_REGION)
    for action in (np.array([0.19, 0.005]), np.array([0.16, 0.035]),
                   np.array([env.action_space.low[0], env.action_space.high[1]])):
        env.reset(seed=0)
        *_, info = env.step(action)
        assert not info["clipped"], action
        (x, y, _), = info["placement"]
        assert WIDE_REGION[0] <= x <= WIDE_REGION[1] and WIDE_REGION[2] <= y <= WIDE_REGION[3]
    assert info["placement"][0][:2] == (0.16, 0.035), "float32 bounds land on the region's"
    env.close()


def test_normalized_actions_map_onto_the_region(env_kwargs):
    env = make(env_kwargs, region=WIDE_REGION, n_obstacles=2, diameter_range=(0.004, 0.012),
               normalized_actions=True)
    space = env.action_space
    assert space.shape == (6,) and np.all(space.low == -1.0) and np.all(space.high == 1.0)
    obstacles, clipped = env.unwrapped.placement(np.array([-1.0, -1.0, -1.0, 1.0, 0.0, 1.0]))
    assert not clipped
    assert obstacles == [pytest.approx((0.16, 0.005, 0.004)), pytest.approx((0.19, 0.02, 0.012))]
    _, clipped = env.unwrapped.placement(np.array([2.0, 0, 0, 0, 0, 0]))
    assert clipped
    with pytest.raises(ValueError, match=r"in \[-1, 1\]"):
        env.unwrapped.placement(np.full(6, np.nan))
    env.close()


def test_overlapping_placements_end_the_episode_with_a_finite_penalty(env_kwargs, tiny_scene):
    """Uniform in-Box actions for 2 obstacles: the overlapping ones score failure_reward."""
    short = tiny_scene.model_copy(update={"t_end": 0.03})
    env = make(env_kwargs, scene=short, n_obstacles=2)
    worst = -supplied_mass(short)
    assert env.unwrapped.failure_reward == worst == PLACEMENT_WORST["protect_zone"](short)
    env.action_space.seed(4)
    outcomes = []
    for _ in range(40):
        action = env.action_space.sample()
        env.reset(seed=0)
        _, reward, terminated, truncated, info = env.step(action)
        gap = math.dist(action[:2], action[2:]) - 0.01
        assert terminated and not truncated and math.isfinite(reward)
        assert (info.get("failure") == "infeasible") == (gap <= 0.0), (action, info)
        if gap <= 0.0:
            assert reward == worst and "overlaps" in info["termination"]
        else:
            assert reward > worst and "termination" not in info
        outcomes.append(gap <= 0.0)
    assert 0 < sum(outcomes) < 40, "the sample holds both kinds"
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite array of shape"):
        env.step(np.float32([0.17, np.nan, 0.17, 0.02]))
    with pytest.raises(ValueError, match="region"):
        make(env_kwargs, region=(0.1, 0.2, 0.0, 0.04))


def _objective(env_kwargs, action, **extra):
    env = make(env_kwargs, region=WIDE_REGION, **extra)
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.float32(action))
    assert terminated and "termination" not in info
    env.close()
    return reward, info


def test_protect_zone_prefers_an_obstacle_right_upstream_of_the_zone(env_kwargs):
    kwargs = {"reward": "protect_zone", "reward_kwargs": {"zone": ZONE}}
    upstream, _ = _objective(env_kwargs, [0.175, 0.020], **kwargs)
    aside, _ = _objective(env_kwargs, [0.175, 0.006], **kwargs)
    assert upstream < 0.0 or aside < 0.0, "material reaches the zone in at least one design"
    assert upstream > aside, (upstream, aside)
    assert -upstream < 0.5 * -aside, "the shelter at least halves the mass in the zone"


def test_a_larger_cylinder_shelters_a_larger_vacuum(env_kwargs):
    kwargs = {"reward": "largest_vacuum_area", "diameter_range": (0.004, 0.012)}
    # 3 cells of the 2 mm grid across: a 5 mm cylinder's cut-cell wake closes on this grid
    small, _ = _objective(env_kwargs, [0.175, 0.02, 0.006], **kwargs)
    large, _ = _objective(env_kwargs, [0.175, 0.02, 0.012], **kwargs)
    assert large > small > 0.0


def test_peak_thickness_objective_is_minus_the_load_near_the_obstacle(env_kwargs):
    """The bow shock piles the h0 = 6 mm, Fr ~ 4.7 inflow several times higher."""
    reward, info = _objective(env_kwargs, [0.175, 0.02], reward="least_peak_thickness")
    assert -reward > 2.0 * 0.006
    assert -reward > 0.5 * info["diagnostics"]["h2"], "same shock as the (finer) solver grid sees"


def test_runs_stop_at_steady_state(env_kwargs, tiny_scene):
    long = tiny_scene.model_copy(update={"t_end": 1.0})
    reward, info = _objective(env_kwargs, [0.175, 0.02], scene=long)
    assert info["steady"] and info["t"] < 0.6, info["t"]


def test_the_reward_is_read_over_the_steady_window(env_kwargs, tiny_scene):
    long = tiny_scene.model_copy(update={"t_end": 1.0})
    at_check, info_check = _objective(env_kwargs, [0.175, 0.02], scene=long, steady_window=0.0)
    windowed, info = _objective(env_kwargs, [0.175, 0.02], scene=long)
    assert info["steady"] and info["t"] == pytest.approx(info_check["t"] + 0.1)
    # the mean of the two checks after the detecting one: past the detection, so within the
    # steady tolerance of the value at the detecting check, and its diagnostics the window's
    assert windowed != at_check and abs(windowed - at_check) < 0.02 * abs(at_check)
    assert math.isfinite(info["diagnostics"]["h2"])


def test_the_default_continuum_config_uses_cut_cells(tiny_scene):
    env = gym.make(granflow_env.PLACEMENT_ID, scene=tiny_scene, solver="continuum")
    assert env.unwrapped.config.geometry == "cut-cell"
    assert env.unwrapped.config.scheme == "muscl-hancock"
    env.close()


def test_a_diverging_run_gets_the_failure_reward(env_kwargs, monkeypatch):
    def diverge(solver, *args, **kwargs):
        raise SolverDivergedError("negative thickness", t=0.05, where="cell (i=1, j=2)")

    monkeypatch.setattr(placement, "run_to_steady", diverge)
    env = make(env_kwargs, failure_reward=-1.0)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert reward == -1.0 and terminated and not truncated
    assert info["failure"] == "diverged" and "t=0.05 s" in info["termination"]
    assert env.observation_space.contains(obs)


def test_failure_rewards_default_to_the_worst_design(env_kwargs, tiny_scene):
    assert make(env_kwargs).unwrapped.failure_reward == -supplied_mass(tiny_scene)
    peak = make(env_kwargs, reward="least_peak_thickness").unwrapped
    assert peak.failure_reward == -peak.observation_space["h"].high.max() == pytest.approx(
        PLACEMENT_WORST["least_peak_thickness"](tiny_scene))
    assert make(env_kwargs, reward="largest_vacuum_area").unwrapped.failure_reward == 0.0
    with pytest.raises(ValueError, match="failure_reward must be given"):
        make(env_kwargs, reward=lambda outcome: 0.0)
    with pytest.raises(ValueError, match="failure_reward must be a finite"):
        make(env_kwargs, failure_reward=-math.inf)
