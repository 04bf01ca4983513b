"""The scene schema: presets, scene files, and clear errors for invalid scenes."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from pydantic import ValidationError

from solvers import PRESETS, Scene, load_scene, preset
from solvers.overrides import SceneOverrideError, override_scene
from solvers.scene import TRUSTED


def test_presets_hold_the_papers_conditions(paper):
    scene = preset("paper-2022")
    assert scene.chute.inclination_deg == 40.0
    assert scene.friction.law == "coulomb" and scene.friction.delta_deg == 18.0
    assert [(s.t, s.on) for s in scene.inlet_schedule] == [(1.0, False)]
    assert scene.obstacles[0].center == (0.3, 0.1) and scene.obstacles[0].diameter == 0.028
    assert scene.mass_flow_rate() == pytest.approx(paper["inlet"]["mass_flow_kg_per_s"], rel=1e-4)
    mu_ib = preset("paper-2022-mu-ib").friction
    fig22 = paper["mu_Ib_rheology"]["fig22"]
    assert (mu_ib.mu1, mu_ib.mu2, mu_ib.I_b1, mu_ib.I_b2) == (
        fig22["mu1"], fig22["mu2"], fig22["I_b1"], fig22["I_b2"])
    assert preset("paper-2022-no-obstacle").obstacles == []
    assert preset("paper-2022").mirror_line() == pytest.approx(0.1)
    assert preset("paper-2022-no-obstacle").is_one_dimensional()
    assert set(PRESETS) >= {"paper-2022", "paper-2022-mu-ib", "paper-2022-no-obstacle"}


def test_toml_and_json_scene_files_load_into_the_same_model(tmp_path):
    toml = tmp_path / "scene.toml"
    toml.write_text(
        'name = "two-cylinders"\nt_end = 0.5\n'
        '[chute]\ninclination_deg = 35.0\nlateral = "periodic"\n'
        '[[obstacles]]\ncenter = [0.3, 0.05]\ndiameter = 0.02\n'
        '[[obstacles]]\ncenter = [0.3, 0.15]\ndiameter = 0.02\n'
        '[friction]\nlaw = "mu_ib"\nmu1 = 0.4877\nI_b1 = 0.6\nI_b2 = 0.6\n'
        '[[inlet_schedule]]\nt = 0.3\non = false\n'
    )
    from_toml = load_scene(toml)
    js = tmp_path / "scene.json"
    js.write_text(json.dumps(from_toml.model_dump()))
    assert load_scene(js) == from_toml
    assert from_toml.friction.law == "mu_ib" and len(from_toml.obstacles) == 2
    assert from_toml.mirror_line() == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("update", "field", "words"),
    [
        ({"chute": {"inclination_deg": 90}}, "chute.inclination_deg", "less than 90"),
        ({"chute": {"inclination_deg": -1}}, "chute.inclination_deg", "greater than or equal to 0"),
        ({"inlet": {"h0": 0.0}}, "inlet.h0", "greater than 0"),
        ({"inlet": {"u0": math.nan}}, "inlet.u0", "finite number"),
        ({"t_end": math.inf}, "t_end", "finite number"),
        ({"t_end": -1.0}, "t_end", "greater than 0"),
        ({"inlet_schedule": [{"t": -0.1, "on": False}]}, "inlet_schedule.0.t", "greater than or equal to 0"),
        ({"inlet_schedule": [{"t": 0.5, "on": False}, {"t": 0.2, "on": True}]}, "inlet_schedule",
         "sorted"),
        ({"obstacles": [{"center": (0.6, 0.1)}]}, "obstacles[0].center", "inside the domain"),
        ({"obstacles": [{"center": (0.3, 0.1)}, {"center": (0.31, 0.1)}]}, "obstacles[1]", "overlaps"),
        ({"friction": {"law": "mu_ib", "I_b1": 1.2, "I_b2": 1.0}}, "friction.I_b2", ">= friction.I_b1"),
        ({"friction": {"law": "viscous"}}, "friction", "coulomb"),
        ({"chute": {"x_min": 0.5, "x_max": 0.4}}, "chute.x_max", "greater than"),
        ({"gravity": 9.8}, "gravity", "Extra inputs are not permitted"),
        ({"obs_dx": 5e-324}, "obs_dx", "must be at least"),
        ({"obs_dx": 1e-5}, "obs_dx", "more than 1e+07"),
        ({"chute": {"x_max": 1e300}}, "chute.x_max", "less than or equal to 1000"),
        ({"chute": {"y_min": -1e300}}, "chute.y_min", "greater than or equal to -1000"),
        ({"name": ""}, "name", "at least 1 character"),
        ({"name": "x" * 101}, "name", "at most 100 characters"),
        ({"obstacles": [{"center": (0.3, 0.1)}] * 1001}, "obstacles", "at most 1000 items"),
        ({"inlet_schedule": [{"t": 0.5, "on": False}] * 1001}, "inlet_schedule", "at most 1000 items"),
        ({"inlet_schedule": [{"t": 1e5, "on": False}]}, "inlet_schedule.0.t", "less than or equal to 10000"),
    ],
)
def test_invalid_scenes_name_the_field_and_range(update, field, words):
    data = preset("paper-2022").model_dump() | update
    with pytest.raises(ValidationError) as err:
        Scene.model_validate(data)
    text = str(err.value)
    assert field.split(".")[0] in text and words in text, text


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(FileNotFoundError, match="paper-2022"):
        load_scene("paper-2021")


def _pins(centres, diameters) -> list[dict]:
    return [{"center": tuple(map(float, c)), "diameter": float(d)} for c, d in zip(centres, diameters, strict=True)]


def _first_overlap_by_pairs(obstacles) -> tuple[int, int] | None:
    """The plain O(N^2) definition: the first k, then first j < k, whose cylinders touch."""
    for k, a in enumerate(obstacles):
        for j in range(k):
            b = obstacles[j]
            if math.dist(a["center"], b["center"]) - 0.5 * (a["diameter"] + b["diameter"]) <= 0.0:
                return k, j
    return None


@pytest.mark.parametrize("seed", range(6))
def test_overlap_check_finds_the_pair_the_pairwise_definition_finds(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 300))
    centres = np.column_stack([rng.uniform(0.16, 0.47, n), rng.uniform(0.01, 0.19, n)])
    diameters = rng.uniform(0.0005, 0.004, n) * (1 + 3 * (rng.random(n) < 0.05))
    obstacles = _pins(centres, diameters)
    expected = _first_overlap_by_pairs(obstacles)
    data = preset("paper-2022").model_dump() | {"obstacles": obstacles}
    if expected is None:
        assert len(Scene.model_validate(data).obstacles) == n
    else:
        with pytest.raises(ValidationError, match=rf"obstacles\[{expected[0]}\] overlaps obstacles\[{expected[1]}\]"):
            Scene.model_validate(data)


def test_touching_obstacles_count_as_overlapping():
    # binary-exact numbers: the gap is exactly 0
    data = preset("paper-2022").model_dump() | {"obstacles": [{"center": (0.25, 0.1), "diameter": 0.125},
                                                              {"center": (0.375, 0.1), "diameter": 0.125}]}
    with pytest.raises(ValidationError, match=r"obstacles\[1\] overlaps obstacles\[0\] \(gap 0 m\)"):
        Scene.model_validate(data)


@pytest.mark.parametrize(
    ("ys", "symmetric"),
    [((0.1,), True), ((0.05, 0.15), True), ((0.05, 0.1, 0.15), True), ((0.05,), False), ((0.05, 0.14), False)],
)
def test_mirror_line_needs_a_twin_for_every_obstacle_off_the_line(ys, symmetric):
    scene = preset("paper-2022").model_copy(update={"obstacles": []})
    scene = Scene.model_validate(scene.model_dump() | {"obstacles": [{"center": (0.3, y)} for y in ys]})
    assert (scene.mirror_line() is not None) == symmetric


def test_mirror_twins_must_have_the_same_diameter():
    data = preset("paper-2022").model_dump() | {"obstacles": [{"center": (0.3, 0.05), "diameter": 0.02},
                                                              {"center": (0.3, 0.15), "diameter": 0.03}]}
    assert Scene.model_validate(data).mirror_line() is None


def test_trusted_scenes_skip_only_the_geometry():
    data = preset("paper-2022").model_dump(mode="json")
    data["obstacles"] = [{"center": [0.3, 0.1], "diameter": 0.02}] * 2
    assert len(Scene.model_validate(data, context=TRUSTED).obstacles) == 2
    with pytest.raises(ValidationError, match="overlaps"):
        Scene.model_validate(data)
    data["t_end"] = -1.0
    with pytest.raises(ValidationError, match="greater than 0"):
        Scene.model_validate(data, context=TRUSTED)


# -- scene overrides: the one function jobs, sweeps, envs and the CLI use ------------------


def test_overrides_merge_mappings_and_follow_dotted_paths():
    base = preset("paper-2022")
    scene = override_scene(base, {"inlet": {"h0": 0.01}, "obstacles.0.center": [0.25, 0.1], "t_end": 0.5})
    assert scene.inlet.h0 == 0.01 and scene.inlet.u0 == base.inlet.u0
    assert scene.obstacles[0].center == (0.25, 0.1) and scene.obstacles[0].diameter == 0.028
    assert scene.t_end == 0.5
    assert override_scene(base, {"friction": {"law": "mu_ib"}}).friction.law == "mu_ib"
    assert override_scene(base, None) is base


@pytest.mark.parametrize(
    ("overrides", "says"),
    [
        ({"inlet.h1": 0.01}, "'inlet.h1' is not a scene field"),
        ({"obstacles.3.center": [0.2, 0.1]}, "'obstacles.3': no item 3 in a list of 1"),
        ({"inlet.h0": -1.0}, "inlet.h0"),
    ],
)
def test_bad_overrides_name_the_path(overrides, says):
    with pytest.raises(SceneOverrideError, match=re.escape(says)):
        override_scene(preset("paper-2022"), overrides, "point 0")


@pytest.mark.parametrize("value", ["0.01", True])
def test_strict_overrides_refuse_other_types(value):
    base = preset("paper-2022")
    assert override_scene(base, {"inlet.h0": 1}).inlet.h0 == 1.0
    with pytest.raises(SceneOverrideError) as err:
        override_scene(base, {"inlet.h0": value}, strict=True)
    assert [e["loc"] for e in err.value.errors] == [("inlet", "h0")]


# -- obstacles of any shape ------------------------------------------------------

def _with(obstacles: list) -> dict:
    return preset("paper-2022").model_dump() | {"obstacles": obstacles}


def test_an_obstacle_without_shape_is_the_cylinder_it_always_was():
    scene = Scene.model_validate(_with([{"center": (0.3, 0.1), "diameter": 0.028}]))
    assert scene.obstacles[0].shape == "cylinder"
    # dumps (scene files, run files, job records) are what they were before shapes existed
    assert scene.model_dump()["obstacles"] == [{"center": (0.3, 0.1), "diameter": 0.028}]
    assert preset("paper-2022").model_dump_json() == Scene.model_validate_json(
        preset("paper-2022").model_dump_json()).model_dump_json()
    explicit = Scene.model_validate(_with([{"shape": "cylinder", "center": (0.3, 0.1), "diameter": 0.028}]))
    assert explicit == scene


def test_polygon_vertices_are_stored_counter_clockwise():
    from solvers import Polygon
    from solvers.geometry import signed_area

    cw = [(0.2, 0.1), (0.2, 0.12), (0.23, 0.12), (0.23, 0.1)]
    ob = Polygon(vertices=cw)
    assert ob.vertices == cw[::-1]
    assert signed_area(np.array(ob.vertices)) == pytest.approx(0.03 * 0.02)
    back = Scene.model_validate_json(Scene.model_validate(_with([ob.model_dump()])).model_dump_json())
    assert back.obstacles[0] == ob


def test_structure_constructors_build_the_documented_polygons():
    from solvers import Polygon
    from solvers.geometry import signed_area

    w = Polygon.wedge((0.28, 0.1), 20.0, 0.04)
    assert w.vertices[0] == (0.28, 0.1)
    assert signed_area(np.array(w.vertices)) == pytest.approx(0.04**2 * math.tan(math.radians(20)))
    turned = Polygon.wedge((0.28, 0.1), 20.0, 0.04, heading_deg=90.0)
    assert max(y for _, y in turned.vertices) == pytest.approx(0.14)
    wall = Polygon.wall((0.2, 0.05), (0.3, 0.15), 0.005)
    assert signed_area(np.array(wall.vertices)) == pytest.approx(0.005 * 0.1 * math.sqrt(2))
    v = Polygon.v_deflector((0.25, 0.1), 30.0, 0.05, 0.004)
    assert len(v.vertices) == 6
    # each arm the quadrilateral (apex, outer end, inner end, inner apex): L t - t^2 / (2 tan theta)
    assert signed_area(np.array(v.vertices)) == pytest.approx(
        2 * 0.05 * 0.004 - 0.004**2 / math.tan(math.radians(30.0)), rel=1e-12)
    with pytest.raises(ValueError, match="half_angle_deg"):
        Polygon.wedge((0.28, 0.1), 95.0, 0.04)


@pytest.mark.parametrize(("obstacles", "message"), [
    ([{"shape": "polygon", "vertices": [(0.2, 0.05), (0.3, 0.15), (0.3, 0.05), (0.2, 0.15)]}],
     r"obstacles\.0\.polygon\.vertices[\s\S]*intersects itself: edge 0"),
    ([{"shape": "polygon", "vertices": [(0.2, 0.05), (0.25, 0.05), (0.3, 0.05)]}],
     r"obstacles\.0\.polygon\.vertices[\s\S]*area must be positive"),
    ([{"shape": "polygon", "vertices": [(0.2, 0.05), (0.2, 0.05), (0.3, 0.1)]}],
     r"obstacles\.0\.polygon\.vertices[\s\S]*coincide"),
    ([{"shape": "polygon", "vertices": [(0.2, 0.05)] * 2}],
     r"obstacles\.0\.polygon\.vertices[\s\S]*at least 3"),
    ([{"shape": "polygon", "vertices": [(0.3 + 0.01 * math.cos(p), 0.1 + 0.01 * math.sin(p))
                                        for p in np.linspace(0, 2 * math.pi, 600, endpoint=False)]}],
     r"obstacles\.0\.polygon\.vertices[\s\S]*at most 512"),
    ([{"shape": "polygon", "vertices": [(0.2, 0.05), (0.25, 0.05), (0.3, 0.25)]}],
     r"obstacles\[0\]\.vertices\[2\] \(0\.3, 0\.25\) must lie inside the domain"),
    ([{"shape": "polygon", "vertices": [(0.2, 0.05), (0.25, 0.05), (0.25, 0.1)]},
      {"center": (0.25, 0.1), "diameter": 0.01}], r"obstacles\[1\] overlaps obstacles\[0\]"),
    ([{"shape": "polygon", "vertices": [(0.2, 0.05), (0.25, 0.05), (0.25, 0.1)]},
      {"shape": "polygon", "vertices": [(0.24, 0.06), (0.3, 0.06), (0.3, 0.1)]}],
     r"obstacles\[1\] overlaps obstacles\[0\]"),
    # crossing edges, no vertex of either inside the other
    ([{"shape": "polygon", "vertices": [(0.2, 0.09), (0.3, 0.09), (0.3, 0.11), (0.2, 0.11)]},
      {"shape": "polygon", "vertices": [(0.24, 0.05), (0.26, 0.05), (0.26, 0.15), (0.24, 0.15)]}],
     r"obstacles\[1\] overlaps obstacles\[0\] \(gap 0 m\)"),
    ([{"shape": "hexagon", "center": (0.3, 0.1)}], r"obstacles\.0[\s\S]*'cylinder', 'polygon'"),
])
def test_bad_polygons_are_refused_naming_the_field(obstacles, message):
    with pytest.raises(ValidationError, match=message):
        Scene.model_validate(_with(obstacles))


def test_scene_vertex_budget_is_enforced():
    from solvers.scene import MAX_SCENE_VERTICES

    n = MAX_SCENE_VERTICES // 500 + 1
    gons = [{"shape": "polygon", "vertices": [(0.16 + 0.015 * (k % 20) + 0.005 * math.cos(p),
                                               0.01 + 0.02 * (k // 20) + 0.005 * math.sin(p))
                                              for p in np.linspace(0, 2 * math.pi, 500, endpoint=False)]}
            for k in range(n)]
    with pytest.raises(ValidationError, match=rf"{n * 500} polygon vertices in all, more than {MAX_SCENE_VERTICES}"):
        Scene.model_validate(_with(gons))


@pytest.mark.parametrize(("seed", "n"), [(0, 15), (1, 15), (2, 15), (3, 15), (1, 60)])
def test_mixed_overlap_check_finds_the_pair_the_pairwise_definition_finds(seed, n):
    # triangles (polygons) and cylinders at random (seeds 1 and 2 of 15 overlap nowhere):
    # the tree's first pair is the first pair by the O(N^2) scan of the exact gaps
    from solvers import geometry

    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(n):
        x, y, s = rng.uniform(0.17, 0.46), rng.uniform(0.02, 0.18), rng.uniform(0.002, 0.008)
        if rng.random() < 0.5:
            obstacles.append({"center": (x, y), "diameter": 2 * s})
        else:
            a = rng.uniform(0, math.pi)
            obstacles.append({"shape": "polygon", "vertices": [
                (x + s * math.cos(a + q), y + s * math.sin(a + q)) for q in (0, 2.1, 4.2)]})
    items = [Scene.model_validate(_with([ob])).obstacles[0] for ob in obstacles]
    expected = next(((k, j) for k in range(n) for j in range(k) if geometry.gap(items[k], items[j]) <= 0.0), None)
    if expected is None:
        assert len(Scene.model_validate(_with(obstacles)).obstacles) == n
    else:
        with pytest.raises(ValidationError, match=rf"obstacles\[{expected[0]}\] overlaps obstacles\[{expected[1]}\]"):
            Scene.model_validate(_with(obstacles))


def test_gap_between_polygons_and_cylinders():
    from solvers import Obstacle, Polygon, geometry

    square = Polygon(vertices=[(0.0, 0.0), (0.01, 0.0), (0.01, 0.01), (0.0, 0.01)])
    assert geometry.gap(square, Obstacle(center=(0.02, 0.005), diameter=0.01)) == pytest.approx(0.005)
    # off the corner: the distance to the corner, not to the face's plane
    assert geometry.gap(square, Obstacle(center=(0.02, 0.02), diameter=0.002)) == pytest.approx(
        math.hypot(0.01, 0.01) - 0.001)
    other = Polygon(vertices=[(0.013, 0.0), (0.02, 0.0), (0.02, 0.01)])
    assert geometry.gap(square, other) == pytest.approx(0.003)
    d, nx, ny = geometry.signed_distance(square, np.array([0.005, 0.02]), np.array([0.004, 0.02]))
    assert d == pytest.approx([-0.004, math.hypot(0.01, 0.01)])
    assert (nx[0], ny[0]) == pytest.approx((0.0, -1.0))
    assert (nx[1], ny[1]) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))


@pytest.mark.parametrize(("apex_y", "symmetric"), [(0.1, True), (0.09, False)])
def test_a_wedge_on_the_centre_line_is_mirror_symmetric(apex_y, symmetric):
    from solvers import Polygon

    scene = Scene.model_validate(_with([Polygon.wedge((0.28, apex_y), 20.0, 0.04).model_dump()]))
    assert (scene.mirror_line() is not None) == symmetric
    pair = [Polygon.wall((0.25, 0.05), (0.3, 0.07), 0.004), Polygon.wall((0.25, 0.15), (0.3, 0.13), 0.004)]
    assert Scene.model_validate(_with([p.model_dump() for p in pair])).mirror_line() == pytest.approx(0.1)
    assert Scene.model_validate(_with([pair[0].model_dump()])).mirror_line() is None


def test_polygon_presets_load():
    for name in ("paper-2022-wedge", "paper-2022-deflecting-wall"):
        scene = preset(name)
        assert scene.obstacles[0].shape == "polygon"
        assert Scene.model_validate_json(scene.model_dump_json()) == scene
