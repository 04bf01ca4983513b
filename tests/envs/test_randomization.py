"""Seeded scene randomisation: the seed decides the scene, within the declared ranges."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import granflow_env
from granflow_env.overrides import SceneOverrideError
from granflow_env.randomization import SceneRandomization
from solvers.bounds import speed_bound, thickness_bound
from solvers.overrides import override_scene
from solvers.scene import SavageHutterPressure

RANGES = {"h0": (0.004, 0.008), "u0": (0.6, 1.4), "delta_deg": (16.0, 20.0),
          "obstacle_jitter": 0.003}


def make(env_kwargs, **extra):
    return gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum", randomize=RANGES, **extra))


def scene_values(env):
    s = env.unwrapped.scene
    return (s.inlet.h0, s.inlet.u0, s.friction.delta_deg, *s.obstacles[0].center)


def test_the_seed_decides_the_scene_within_the_ranges(env_kwargs, tiny_scene):
    env = make(env_kwargs)
    drawn = []
    for seed in range(12):
        env.reset(seed=seed)
        drawn.append(scene_values(env))
    env.reset(seed=3)
    assert scene_values(env) == drawn[3], "same seed, same scene"
    drawn = np.array(drawn)
    assert len(np.unique(drawn[:, 0])) == 12, "every seed its own inlet"
    x0, y0 = tiny_scene.obstacles[0].center
    for column, (lo, hi) in enumerate([(0.004, 0.008), (0.6, 1.4), (16.0, 20.0),
                                       (x0 - 0.003, x0 + 0.003), (y0 - 0.003, y0 + 0.003)]):
        values = drawn[:, column]
        assert np.all((values >= lo) & (values <= hi))
        assert values.max() - values.min() > 0.5 * (hi - lo), "the draws span the range"
    env.close()


def test_rollouts_of_one_seed_are_identical_and_seeds_differ(env_kwargs):
    def rollout(seed):
        env = make(env_kwargs)
        obs, _ = env.reset(seed=seed)
        for _ in range(8):
            obs, *_ = env.step(1)
        env.close()
        return obs["h"]

    np.testing.assert_array_equal(rollout(5), rollout(5))
    assert not np.array_equal(rollout(5), rollout(6)), "the continuum's seed now matters"


def test_options_apply_on_top_of_the_draw(env_kwargs):
    env = make(env_kwargs)
    env.reset(seed=1, options={"inlet": {"h0": 0.005}})
    h0, u0, *_ = scene_values(env)
    assert h0 == 0.005 and 0.6 <= u0 <= 1.4
    env.reset(seed=1, options={"randomize": {"u0": (0.9, 0.9)}})
    assert scene_values(env)[:3] == (0.006, 0.9, 18.0), "ranges replaced for one episode"
    env.close()


def test_bounds_cover_the_thickest_fastest_scene(env_kwargs, tiny_scene):
    env = make(env_kwargs)
    extreme = tiny_scene.model_validate({**tiny_scene.model_dump(), "inlet": {"h0": 0.008, "u0": 1.4},
                                         "friction": {"law": "coulomb", "delta_deg": 16.0}})
    space = env.observation_space
    assert space["h"].high.max() == pytest.approx(thickness_bound(extreme), rel=1e-6)
    assert space["u"].high.max() == pytest.approx(speed_bound(extreme), rel=1e-6)
    env.close()


@pytest.mark.parametrize("ranges, match", [
    ({"h0": (0.008, 0.004)}, "lo <= hi"),
    ({"h0": (0.004, 2.0)}, r"inlet\.h0"),
    ({"spin": (0.0, 1.0)}, "spin"),
    ({"obstacle_jitter": 0.02}, "obstacle_jitter .* must be below"),
])
def test_bad_ranges_fail_naming_the_field(env_kwargs, ranges, match):
    with pytest.raises(SceneOverrideError, match=match):
        gym.make(granflow_env.CHUTE_ID, **env_kwargs("continuum", randomize=ranges))


def test_friction_angle_needs_a_coulomb_law(tiny_scene):
    mu_ib = tiny_scene.model_validate({**tiny_scene.model_dump(), "friction": {"law": "mu_ib"}})
    with pytest.raises(ValueError, match="Coulomb"):
        SceneRandomization(delta_deg=(16.0, 20.0)).check(mu_ib)


def test_a_drawn_friction_angle_keeps_the_scenes_earth_pressure(tiny_scene):
    scene = tiny_scene.model_validate({**tiny_scene.model_dump(), "friction": {
        "law": "coulomb", "delta_deg": 18.0, "earth_pressure": {"internal_deg": 26.0}}})
    drawn = SceneRandomization(delta_deg=(16.0, 20.0)).draw(scene, np.random.default_rng(3))
    friction = override_scene(scene, drawn).friction
    assert 16.0 <= friction.delta_deg <= 20.0 and friction.delta_deg != 18.0
    assert friction.earth_pressure == SavageHutterPressure(internal_deg=26.0)
