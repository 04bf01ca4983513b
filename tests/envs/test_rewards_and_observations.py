"""The pure parts of granflow_env: reward functions, observation conversion, scene overrides."""

from __future__ import annotations

import math

import numpy as np
import pytest
from env_cases import tiny_scene

from granflow_env import rewards
from granflow_env.observations import ObservationAdapter
from granflow_env.overrides import SceneOverrideError, override_scene
from solvers import Observation, SolverDivergedError
from solvers.diagnostics import obstacle_mask

SCENE = tiny_scene()
X, Y = SCENE.obs_axes()
SOLID = obstacle_mask(X, Y, SCENE)
CELL_AREA = 0.004 * 0.004


def snapshot(h, u=None, t=0.1, V_pa=0.5):
    h = np.where(SOLID, 0.0, h)
    u = np.zeros_like(h) if u is None else np.where(SOLID, 0.0, u)
    return Observation(t=t, h=h, u=u, v=np.zeros_like(h), V_pa=V_pa, x=X, y=Y, solid=SOLID)


def outcome(obs, diagnostics=None, previous_diagnostics=None):
    empty = snapshot(np.zeros(SCENE.obs_shape()), t=0.0)
    return rewards.StepOutcome(obs, diagnostics or {}, empty, previous_diagnostics or {}, SCENE)


def test_protect_zone_is_minus_the_mass_in_the_zone():
    h = np.full(SCENE.obs_shape(), 0.002)
    zone = (0.195, 0.21, 0.015, 0.025)
    cells = int(rewards.zone_mask(X, Y, zone).sum())
    assert cells == 4 * 2, "x centres 0.196 to 0.208 m, y centres 0.018 and 0.022 m"
    expected = -SCENE.material.density * 0.002 * cells * CELL_AREA
    assert rewards.protect_zone(outcome(snapshot(h)), zone=zone,
                                weights="centres") == pytest.approx(expected)
    h_outside = np.where(rewards.zone_mask(X, Y, zone), 0.0, 0.01)
    assert rewards.protect_zone(outcome(snapshot(h_outside)), zone=zone, weights="centres") == 0.0


def test_protect_zone_weights_cells_by_their_area_inside():
    """Cells 4 mm from x = 0.15 m: x in [0.195, 0.21] covers 3/4 of one column and 3 whole
    ones, y in [0.015, 0.025] a quarter of two rows and 2 whole ones: 3.75 x 2.5 cells."""
    h = np.full(SCENE.obs_shape(), 0.002)
    zone = (0.195, 0.21, 0.015, 0.025)
    expected = -SCENE.material.density * 0.002 * 3.75 * 2.5 * CELL_AREA
    assert rewards.protect_zone(outcome(snapshot(h)), zone=zone) == pytest.approx(expected, rel=1e-12)
    shifted = (0.195 + 1e-6, 0.21, 0.015, 0.025)
    change = rewards.protect_zone(outcome(snapshot(h)), zone=shifted) - expected
    assert change == pytest.approx(SCENE.material.density * 0.002 * 1e-6 * 0.01, rel=1e-6), \
        "continuous in the bounds: 1 um less zone, 1 um x 10 mm less material"


def test_default_zone_bounds_are_exact_and_symmetric():
    from solvers import load_scene
    scene = load_scene("paper-2022")
    zone = rewards.default_zone(scene)
    assert zone == (0.3975, 0.48, 0.075, 0.125)
    x, y = scene.obs_axes()
    w = rewards.zone_weights(x, y, zone)
    np.testing.assert_array_equal(w, w[::-1], "mirror-symmetric about the centre line y = 0.1 m")
    assert w.sum() == pytest.approx(0.0825 * 0.05 / 0.002**2, rel=1e-12)


def test_zone_must_hold_a_cell():
    with pytest.raises(ValueError, match="holds no observation cell"):
        rewards.zone_mask(X, Y, (0.3, 0.4, 0.0, 0.01))
    with pytest.raises(ValueError, match="x_hi > x_lo"):
        rewards.zone_mask(X, Y, (0.2, 0.19, 0.0, 0.01))


def test_peak_thickness_looks_only_near_the_obstacles():
    h = np.full(SCENE.obs_shape(), 0.001)
    h[0, -1] = 0.05  # far corner: not the obstacle's load
    near = (np.abs(X[None, :] - 0.171) < 0.002) & (np.abs(Y[:, None] - 0.02) < 0.003)
    h = np.where(near, 0.02, h)
    assert rewards.least_peak_thickness(outcome(snapshot(h))) == pytest.approx(-0.02)


def test_vacuum_area_reward_reads_the_diagnostic():
    obs = snapshot(np.zeros(SCENE.obs_shape()))
    assert rewards.largest_vacuum_area(outcome(obs, {"vacuum_area": 3e-4})) == 3e-4
    assert rewards.largest_vacuum_area(outcome(obs, {"vacuum_area": math.nan})) == 0.0


def test_shock_penalty_is_the_relative_excess():
    obs = snapshot(np.zeros(SCENE.obs_shape()))

    def penalty(h2, **limit):
        return rewards.shock_height_penalty(outcome(obs, {"h2": h2}), **limit)

    assert penalty(0.03, limit=0.02) == pytest.approx(-0.5)
    assert penalty(0.01, limit=0.02) == 0.0
    assert penalty(math.nan, limit=0.02) == 0.0
    assert penalty(4 * SCENE.inlet.h0) == pytest.approx(-1.0), "default limit: 2 h0"


def test_rewards_are_selected_by_name_or_given_as_callables():
    fn = rewards.resolve_reward("protect_zone", rewards.PLACEMENT_REWARDS,
                                {"zone": (0.195, 0.21, 0.015, 0.025)})
    assert fn.func is rewards.protect_zone
    mine = rewards.resolve_reward(lambda o, scale: scale * o.obs.t, {}, {"scale": 2.0})
    assert mine(outcome(snapshot(np.zeros(SCENE.obs_shape()), t=0.25))) == 0.5
    with pytest.raises(ValueError, match="protect_zone"):
        rewards.resolve_reward("protect", rewards.PLACEMENT_REWARDS, None)


def test_block_averaging_keeps_volume_and_momentum():
    rng = np.random.default_rng(0)
    h = rng.uniform(0.0, 0.01, SCENE.obs_shape())
    u = rng.uniform(0.0, 2.0, SCENE.obs_shape())
    obs = snapshot(h, u)
    adapter = ObservationAdapter(SCENE.obs_shape(), (5, 3), h_max=1.0, speed_max=10.0)
    out, clipped = adapter(obs)
    assert clipped == 0 and out["h"].shape == (5, 3) and out["h"].dtype == np.float32
    coarse_area = (SCENE.chute.length / 3) * (SCENE.chute.width / 5)
    volume = out["h"].astype(float).sum() * coarse_area
    assert volume == pytest.approx(obs.h.sum() * CELL_AREA, rel=1e-6)
    momentum = (out["h"].astype(float) * out["u"]).sum() * coarse_area
    assert momentum == pytest.approx((obs.h * obs.u).sum() * CELL_AREA, rel=1e-5)


def test_coarse_shapes_must_divide_the_grid():
    with pytest.raises(ValueError, match=r"ny in \[1, 2, 5, 10\] and nx in \[1, 3, 5, 15\]"):
        ObservationAdapter(SCENE.obs_shape(), (4, 6), h_max=1.0, speed_max=10.0)


def test_values_beyond_the_bounds_are_clipped_and_counted():
    h = np.zeros(SCENE.obs_shape())
    h[3, 3] = 2.0
    adapter = ObservationAdapter(SCENE.obs_shape(), None, h_max=1.0, speed_max=10.0)
    out, clipped = adapter(snapshot(h))
    assert clipped == 1 and out["h"].max() == 1.0
    assert adapter.space.contains(out)


def test_non_finite_fields_are_a_divergence():
    h = np.zeros(SCENE.obs_shape())
    h[2, 5] = np.nan
    adapter = ObservationAdapter(SCENE.obs_shape(), None, h_max=1.0, speed_max=10.0)
    with pytest.raises(SolverDivergedError, match=r"row 2, column 5"):
        adapter(snapshot(h))


def test_overrides_merge_and_validate():
    scene = override_scene(SCENE, {"inlet": {"u0": 0.5}, "friction": {"law": "pouliquen"}})
    assert scene.inlet.u0 == 0.5 and scene.inlet.h0 == SCENE.inlet.h0
    assert scene.friction.law == "pouliquen"
    assert override_scene(SCENE, None) is SCENE
    # the obstacle union's tag is part of the field's path
    with pytest.raises(SceneOverrideError, match=r"obstacles\.0\.cylinder\.diameter"):
        override_scene(SCENE, {"obstacles": [{"center": [0.18, 0.02], "diameter": -1.0}]})


def test_envs_are_typed_and_their_physics_lives_in_solvers():
    import typing

    import gymnasium as gym

    from granflow_env import chute, observations, placement, solver_env
    from solvers import bounds, steady

    assert typing.get_args(chute.ChuteEnv.__orig_bases__[0]) == (np.int64,)
    assert typing.get_args(placement.ObstaclePlacementEnv.__orig_bases__[0]) == (np.ndarray,)
    env_base = solver_env.SolverEnv.__orig_bases__[0]
    assert typing.get_origin(env_base) is gym.Env
    assert typing.get_args(env_base)[0] == dict[str, np.ndarray]
    assert placement.run_to_steady is steady.run_to_steady
    assert solver_env.speed_bound is bounds.speed_bound
    assert not hasattr(observations, "speed_bound") and not hasattr(observations, "thickness_bound")
