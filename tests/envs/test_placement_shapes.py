"""ObstaclePlacement's structures: wedges, walls, V-deflectors and polygon templates placed
and turned through the env, infeasible designs, seeding and check_env."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_cases import tiny_scene
from gymnasium.utils.env_checker import check_env

import granflow_env
from granflow_env.placement_shapes import centroid, make_structure
from solvers import Polygon

SMALL = {
    "wedge": {"length": 0.012},
    "wall": {"length": 0.012, "thickness": 0.004},
    "v_deflector": {"arm_length": 0.01, "thickness": 0.003},
}
"""Structures sized for the tiny 60 mm x 40 mm chute."""
L_TEMPLATE = [(0.0, 0.0), (0.008, 0.0), (0.008, 0.003), (0.003, 0.003), (0.003, 0.008), (0.0, 0.008)]
"""A concave L-shaped template, m (heading 0)."""


def short_scene():
    return tiny_scene().model_copy(update={"t_end": 0.06})


def make(structure, **extra):
    kwargs = {"scene": short_scene(), "config": {"dx": 0.002}, "structure": structure,
              "dimensions": SMALL.get(structure) if isinstance(structure, str) else None,
              **extra}
    return gym.make(granflow_env.PLACEMENT_V1, **kwargs)


def step(env, action, seed=0):
    env.reset(seed=seed)
    return env.step(np.asarray(action, dtype=np.float64))


def vertices(info) -> np.ndarray:
    (ob,) = info["obstacles"]
    return np.asarray(ob["vertices"])


@pytest.mark.parametrize("structure", ["wedge", "wall", "v_deflector"])
def test_each_structure_is_placed_by_its_centroid_and_turned_by_its_heading(structure):
    env = make(structure, normalized_actions=False, heading_range=(-30.0, 30.0))
    assert env.action_space.shape == (3,)
    x, y = 0.175, 0.02
    shapes = {}
    for heading in (0.0, 25.0):
        _, reward, terminated, _, info = step(env, [x, y, heading])
        assert terminated and "failure" not in info and math.isfinite(reward)
        v = vertices(info)
        np.testing.assert_allclose(centroid(v), (x, y), atol=1e-12)
        assert info["placement"][0][:3] == pytest.approx((x, y, heading))
        shapes[heading] = v - (x, y)
    a = math.radians(25.0)
    turn = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    np.testing.assert_allclose(shapes[25.0], shapes[0.0] @ turn.T, atol=1e-12)
    env.close()


def test_wedge_apex_points_upslope_at_heading_zero():
    env = make("wedge", normalized_actions=False)
    *_, info = step(env, [0.175, 0.02, 0.0])
    v = vertices(info)
    apex = v[np.argmin(v[:, 0])]
    np.testing.assert_allclose(apex, (0.175 - 2.0 / 3.0 * 0.012, 0.02), atol=1e-12)
    assert np.ptp(v[:, 1]) == pytest.approx(2 * 0.012 * math.tan(math.radians(20.0)))
    env.close()


def test_free_dimensions_are_action_components():
    env = make("wedge", dimensions=None, region=(0.165, 0.185, 0.015, 0.025),
               dimension_ranges={"half_angle_deg": (10.0, 30.0), "length": (0.008, 0.016)})
    assert env.action_space.shape == (5,) and env.unwrapped.structure.parameter_names == [
        "x", "y", "heading_deg", "half_angle_deg", "length"]
    obstacles, clipped = env.unwrapped.placement(np.array([0.0, 0.0, 0.0, 1.0, -1.0]))
    assert not clipped
    (x, y, heading, half_angle, length), = obstacles
    assert (heading, half_angle, length) == pytest.approx((0.0, 30.0, 0.008))
    _, reward, _, _, info = step(env, [0.0, 0.0, 0.0, 1.0, -1.0])
    assert "failure" not in info and math.isfinite(reward)
    assert np.ptp(vertices(info)[:, 0]) == pytest.approx(0.008)
    env.close()


def test_a_polygon_template_turns_about_its_centroid():
    env = make(Polygon(vertices=L_TEMPLATE), normalized_actions=False,
               dimension_ranges={"scale": (0.5, 1.5)})
    assert env.unwrapped.structure.kind == "polygon" and env.action_space.shape == (4,)
    _, reward, _, _, info = step(env, [0.175, 0.02, 45.0, 1.0])
    assert "failure" not in info and math.isfinite(reward)
    v = vertices(info)
    np.testing.assert_allclose(centroid(v), (0.175, 0.02), atol=1e-12)
    template = np.asarray(L_TEMPLATE) - centroid(np.asarray(L_TEMPLATE))
    a = math.radians(45.0)
    turn = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    np.testing.assert_allclose(v - (0.175, 0.02), template @ turn.T, atol=1e-12)
    env.close()


def test_cylinder_default_is_the_v1_action():
    env = make("cylinder")
    assert env.action_space.shape == (2,) and env.unwrapped.structure.heading_range is None
    default = gym.make(granflow_env.PLACEMENT_V1, scene=short_scene(), config={"dx": 0.002})
    action = np.float32([0.3, -0.2])
    (_, r_a, *_, info_a), (_, r_b, *_, info_b) = step(env, action), step(default, action)
    assert r_a == r_b and info_a["placement"] == info_b["placement"]
    env.close()
    default.close()


def test_infeasible_designs_end_with_the_finite_failure_reward():
    # out of the domain: a 30 mm wall across the 40 mm chute, its centre 5 mm from the edge
    wall = make("wall", dimensions={"length": 0.03, "thickness": 0.004}, normalized_actions=False,
                region=(0.16, 0.19, 0.005, 0.035), failure_reward=-1.0)
    _, reward, terminated, _, info = step(wall, [0.175, 0.006, 0.0])
    assert terminated and reward == -1.0 and info["failure"] == "infeasible"
    assert "must lie inside the domain" in info["termination"]
    # overlap: two wedges 4 mm apart
    two = make("wedge", n_obstacles=2, normalized_actions=False, failure_reward=-1.0)
    _, reward, _, _, info = step(two, [0.172, 0.02, 0.0, 0.176, 0.02, 0.0])
    assert reward == -1.0 and info["failure"] == "infeasible" and "overlaps" in info["termination"]
    # outside the region: the reference point inside, the footprint not
    fenced = make("wedge", normalized_actions=False, region=(0.165, 0.185, 0.015, 0.025),
                  region_contains="footprint")
    _, reward, _, _, info = step(fenced, [0.166, 0.02, 0.0])
    assert info["failure"] == "infeasible" and "outside the region" in info["termination"]
    assert math.isfinite(reward) and reward == fenced.unwrapped.failure_reward
    _, inside, _, _, info = step(fenced, [0.175, 0.02, 0.0])
    assert "failure" not in info and inside > reward, "one |r_ref| below a feasible design"
    for env in (wall, two, fenced):
        env.close()


def test_same_seed_gives_the_same_wedge_design_outcome():
    env = make("wedge")
    env.action_space.seed(3)
    action = env.action_space.sample()
    (obs_a, r_a, *_), (obs_b, r_b, *_) = step(env, action, seed=7), step(env, action, seed=7)
    assert r_a == r_b
    for key in obs_a:
        np.testing.assert_array_equal(obs_a[key], obs_b[key])
    other = make("wedge")
    assert step(other, action, seed=7)[1] == r_a, "a fresh env, the same outcome"
    env.close()
    other.close()


@pytest.mark.parametrize("structure", ["wedge", "wall", "v_deflector", "template"])
def test_check_env_passes_without_warnings_for_each_structure(structure):
    extra = ({"dimension_ranges": {"length": (0.008, 0.014)}} if structure == "wedge" else {})
    env = make(Polygon(vertices=L_TEMPLATE) if structure == "template" else structure, **extra)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    assert [str(w.message) for w in caught if "gymnasium" in w.filename] == []


def test_bad_structure_keywords_name_the_keyword():
    with pytest.raises(ValueError, match="structure must be one of"):
        make_structure("dam")
    with pytest.raises(ValueError, match=r"dimensions \['width'\] are not dimensions of the wedge"):
        make_structure("wedge", {"width": 0.01})
    with pytest.raises(ValueError, match=r"dimension_ranges\['half_angle_deg'\]"):
        make_structure("wedge", dimension_ranges={"half_angle_deg": (10.0, 95.0)})
    with pytest.raises(ValueError, match="heading_range"):
        make_structure("cylinder", heading_range=(-10.0, 10.0))
    with pytest.raises(ValueError, match="diameter and diameter_range are a cylinder's"):
        make("wedge", diameter=0.01)
    with pytest.raises(ValueError, match="region_contains"):
        make("wedge", region_contains="all")
