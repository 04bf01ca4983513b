"""Polygon obstacles in the continuum: the cut cells' exact geometry, the oblique jump at a
wedge against the exact shallow-water relations (``polygon_wedge``), its detachment at
theta_max, conservation, the staircase, and polygons in the envs and plots."""

from __future__ import annotations

import math

import numpy as np
import pytest
from polygon_wedge import H1, X_APEX, max_deflection, measure_jump, settle_time, standoff, weak_jump, wedge_scene

from solvers import geometry, make_solver, preset
from solvers.continuum.cutcell import build_cut_cells
from solvers.overrides import override_scene
from solvers.scene import Polygon

DX = 2e-3
"""Grid of the jump tests, m. At 2 mm benchmarks/oblique_shock.py measured jump angles
within 0.04 deg and depth ratios within 0.5 % of the exact ones for the pairs below (0.03
deg and 0.06 % at 1 mm), and the detachment at F = 2 between 19.5 and 20 deg (theta_max
19.57 deg; docs/obstacles.md). The tolerances are the issue's 1 deg and 2 %: the 2 mm
errors lie a factor 4 or more inside them, while the staircase's steps (F = 4, 15 deg)
put the jump 3.8 deg too steep and 10.7 % too deep at 2 mm (3.1 deg, 4.1 % at 1 mm)."""


PAPER_X = 0.150 + 1e-3 * (np.arange(330) + 0.5)
PAPER_Y = 1e-3 * (np.arange(200) + 0.5)
"""Cell centres (m) of the paper chute's interior on a 1 mm grid."""


def _paper_cut_cells(scene):
    """The cut cells of ``scene``'s obstacles on the paper chute's 1 mm grid (2 ghost cells)."""
    return build_cut_cells(scene, PAPER_X, PAPER_Y, 1e-3, 1e-3, 2)


def _sampled_fraction(ob, x0: float, y0: float, d: float, n: int = 300) -> float:
    """Fraction of the square cell [x0, x0 + d] x [y0, y0 + d] inside ``ob``, by n x n points."""
    s = (np.arange(n) + 0.5) / n * d
    X, Y = np.meshgrid(x0 + s, y0 + s)
    return float((geometry.signed_distance(ob, X, Y)[0] < 0.0).mean())


@pytest.mark.parametrize("ob", [Polygon.wedge((0.2013, 0.0517), 17.3, 0.0713, heading_deg=23.0),
                                Polygon.v_deflector((0.25, 0.1), 30.0, 0.05, 0.004, heading_deg=-11.0)])
def test_cut_cell_fractions_and_apertures_are_the_polygons(ob):
    # concave and convex, at angles to the grid: the areas sum to the polygon's, every cut
    # cell's fraction and a sample of face apertures agree with a 300 x 300 point count
    dx = 1e-3
    cut = _paper_cut_cells(preset("paper-2022").model_copy(update={"obstacles": [ob]}))
    v = np.asarray(ob.vertices)
    inner = (slice(2, -2), slice(2, -2))
    assert ((1.0 - cut.alpha[inner]).sum() * dx * dx == pytest.approx(geometry.signed_area(v), rel=1e-12))
    j, i = np.nonzero((cut.alpha[inner] > 0.0) & (cut.alpha[inner] < 1.0))
    rng = np.random.default_rng(1)
    for k in rng.choice(len(j), 25, replace=False):
        frac = _sampled_fraction(ob, 0.150 + dx * i[k], dx * j[k], dx)
        assert 1.0 - cut.alpha[2 + j[k], 2 + i[k]] == pytest.approx(frac, abs=2e-4)
    # x-face i of row j lies at x = x_edges[i]; its open fraction by sampling along it
    s = (np.arange(4000) + 0.5) / 4000 * dx
    for k in rng.choice(len(j), 10, replace=False):
        xe, ye = 0.150 + dx * i[k], dx * j[k]
        d = geometry.signed_distance(ob, np.full_like(s, xe), ye + s)[0]
        assert cut.ap_x[2 + j[k], 2 + i[k]] == pytest.approx((d > 0).mean(), abs=5e-4)


def test_a_polygon_on_grid_lines_cuts_no_cell():
    # a square whose edges lie on cell faces (to round-off: 0.150 + 140 * 0.001 is not 0.290):
    # whole cells solid, every face open or closed
    scene = preset("paper-2022").model_copy(update={"obstacles": [
        Polygon(vertices=[(0.290, 0.090), (0.310, 0.090), (0.310, 0.110), (0.290, 0.110)])]})
    cut = _paper_cut_cells(scene)
    for fractions in (cut.alpha, cut.ap_x, cut.ap_y):
        assert (np.minimum(fractions, 1.0 - fractions) < 1e-12).all()
    assert cut.solid.sum() == 400
    assert not cut.merged[0].size


@pytest.mark.parametrize("ob", [Polygon.wedge((0.2013, 0.0517), 17.3, 0.0713, heading_deg=23.0),
                                Polygon.v_deflector((0.2503, 0.1007), 30.0, 0.05, 0.004, heading_deg=-11.0)])
def test_a_corner_cell_keeps_each_edges_wall(ob):
    # the edges cut into cells hold the whole perimeter; a cell holding a vertex has one
    # piece per edge there, along that edge's outward normal; every split cell's pieces sum to
    # its summed normal (the apertures' imbalance); a straight wall keeps its single normal.
    # No vertex on a grid line (there its two edges start in different cells)
    dx = 1e-3
    cut = _paper_cut_cells(preset("paper-2022").model_copy(update={"obstacles": [ob]}))
    v = np.asarray(ob.vertices)
    edges = np.roll(v, -1, axis=0) - v
    assert np.hypot(cut.pieces[:, 1], cut.pieces[:, 2]).sum() == pytest.approx(
        np.hypot(edges[:, 0], edges[:, 1]).sum(), rel=1e-12)
    start, pieces = cut.wall_pieces(dx, dx)
    walls = cut.wall_normals(dx, dx).reshape(3, -1)
    split = np.flatnonzero(np.diff(start) > 0)
    summed = np.array([pieces[:2, start[f]:start[f + 1]].sum(axis=1) for f in split]).T
    assert np.abs(summed - walls[:2, split]).max() < 1e-9 / dx
    nx_tot = cut.alpha.shape[1]
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.hypot(edges[:, 0], edges[:, 1])[:, None]
    for k, (vx, vy) in enumerate(v):
        f = (int((vy - 0.0) // dx) + 2) * nx_tot + int((vx - 0.150) // dx) + 2
        if cut.solid.ravel()[f]:
            continue
        assert f in split
        unit = pieces[:2, start[f]:start[f + 1]] / pieces[2, start[f]:start[f + 1]]
        for e in (k - 1, k):  # the edges ending and starting at vertex k
            assert np.abs(unit - normals[e][:, None]).sum(axis=0).min() < 1e-9
    assert len(split) < 0.5 * np.count_nonzero(walls[2] > 0)


def test_a_cylinder_keeps_one_wall_normal_per_cell():
    paper = preset("paper-2022")
    dx = 1e-3
    cut = _paper_cut_cells(paper)
    start, pieces = cut.wall_pieces(dx, dx)
    assert not cut.pieces.size and not pieces.size and not start.any()


def test_the_256_gon_cuts_the_cells_of_its_cylinder():
    # vertices on the circle: per cell the solid area differs by the segments between the
    # polygon and the circle, r (1 - cos(pi / 256)) = 1.05 um deep: under 1.5 um x 1 mm a cell
    paper = preset("paper-2022")
    ob = paper.obstacles[0]
    phi = 2 * math.pi * np.arange(256) / 256
    gon = Polygon(vertices=[(ob.center[0] + ob.radius * math.cos(p), ob.center[1] + ob.radius * math.sin(p))
                            for p in phi])
    a = _paper_cut_cells(paper)
    b = _paper_cut_cells(paper.model_copy(update={"obstacles": [gon]}))
    assert np.abs(a.alpha - b.alpha).max() < 1.5e-3
    assert (a.solid == b.solid).all()


@pytest.mark.parametrize(("f", "theta_deg"), [(3.0, 10.0), (4.0, 15.0), (5.0, 20.0)])
def test_attached_oblique_jump_matches_the_exact_relation(f, theta_deg):
    theta = math.radians(theta_deg)
    beta, ratio = weak_jump(f, theta)
    solver = make_solver("continuum", wedge_scene(f, theta_deg, DX), {"dx": DX})
    assert solver.grid.mode == "half" and solver.config.geometry == "cut-cell"
    solver.step(settle_time(f))
    o = solver.observe()
    m = measure_jump(o.h, o.x, o.y, o.solid, theta)
    assert abs(m["beta_deg"] - math.degrees(beta)) < 1.0, (m, math.degrees(beta))
    assert m["ratio"] == pytest.approx(ratio, rel=0.02), (m, ratio)
    assert standoff(o.h, o.x, o.y) <= 2 * DX
    d = solver.diagnostics()
    # the wall passes no mass: the domain's mass is what came in minus what left
    assert abs(d["mass_balance"]) < 1e-12 * d["mass_in"]


def test_the_jump_detaches_past_the_maximum_deflection():
    # F = 2: theta_max = 19.57 deg; attached 1.5 deg below it, standing off the apex 1.5 deg above
    f = 2.0
    theta_max = math.degrees(max_deflection(f)[0])
    assert theta_max == pytest.approx(19.566, abs=1e-3)
    offs = {}
    for theta_deg in (theta_max - 1.5, theta_max + 1.5):
        solver = make_solver("continuum", wedge_scene(f, theta_deg, DX), {"dx": DX})
        solver.step(settle_time(f, 24.0))
        o = solver.observe()
        offs[theta_deg] = standoff(o.h, o.x, o.y)
    below, above = offs[theta_max - 1.5], offs[theta_max + 1.5]
    assert below <= 2 * DX < 3 * DX <= above, offs


def test_the_staircase_holds_a_polygon():
    # kp-rk2 (staircase only): cells whose centres lie in the wedge are solid, mass exact
    solver = make_solver("continuum", wedge_scene(4.0, 15.0, DX), {"dx": DX, "scheme": "kp-rk2"})
    assert solver.config.geometry == "staircase"
    solver.step(settle_time(4.0, 1.0))
    o = solver.observe()
    scene = wedge_scene(4.0, 15.0, DX)
    assert (o.solid == geometry.obstacle_mask(o.x, o.y, scene)).all() and o.solid.sum() > 100
    assert not o.h[o.solid].any()
    # the stream ahead of the apex untouched, thickened along the faces
    ahead = o.x < X_APEX - 3 * DX
    assert np.abs(o.h[:, ahead] / H1 - 1.0).max() < 1e-9
    assert o.h.max() > 1.5 * H1
    d = solver.diagnostics()
    assert abs(d["mass_balance"]) < 1e-12 * d["mass_in"]


def test_diagnostics_read_the_wedge_on_its_apex_line():
    st = geometry.stagnation(preset("paper-2022-wedge").obstacles[0])
    assert (st.x_front, st.y_line, st.x_rear) == pytest.approx((0.286, 0.100, 0.326))
    assert st.width == pytest.approx(0.08 * math.tan(math.radians(20.0)))
    # a wall across the slope: its upstream face's middle
    wall = Polygon.wall((0.3, 0.05), (0.3, 0.12), 0.004)
    assert geometry.stagnation(wall).y_line == pytest.approx(0.085)


def test_the_dem_takes_the_wedge_preset_as_a_prism_wall():
    solver = make_solver("dem", preset("paper-2022-wedge"))
    assert [type(w).__name__ for w in solver.walls()].count("PrismWall") == 1


def test_envs_place_polygons_and_jitter_them_whole():
    gym = pytest.importorskip("gymnasium")
    import granflow_env
    from granflow_env.overrides import SceneOverrideError
    from granflow_env.placement_shapes import centroid
    from granflow_env.randomization import SceneRandomization

    scene = preset("paper-2022-wedge")
    env = gym.make(granflow_env.PLACEMENT_V1, scene=scene, config={"dx": 4e-3}, structure="wedge")
    (x, y, *_), = env.unwrapped.reference_design()
    assert (x, y) == pytest.approx(tuple(centroid(np.asarray(scene.obstacles[0].vertices))))
    jitter = SceneRandomization(obstacle_jitter=0.003)
    jitter.check(scene)
    wedge = np.asarray(scene.obstacles[0].vertices)
    offsets = []
    for seed in range(6):
        drawn = override_scene(scene, jitter.draw(scene, np.random.default_rng(seed)))
        moved = np.asarray(drawn.obstacles[0].vertices)
        offset = moved - wedge
        assert np.ptp(offset, axis=0) == pytest.approx([0.0, 0.0], abs=1e-15), "moved whole"
        assert np.all(np.abs(offset) <= 0.003)
        offsets.append(offset[0])
    assert len({tuple(o) for o in offsets}) == 6, "every seed its own place"
    # alone in the chute, the wedge's clearance is its bounding box's distance to the nearest
    # edge, and a jitter must stay below it over sqrt(2)
    x0, y0, x1, y1 = (wedge[:, 0].min(), wedge[:, 1].min(), wedge[:, 0].max(), wedge[:, 1].max())
    c = scene.chute
    largest = min(x0 - c.x_min, c.x_max - x1, y0 - c.y_min, c.y_max - y1) / np.sqrt(2.0)
    with pytest.raises(SceneOverrideError, match=r"obstacle_jitter .* must be below"):
        gym.make(granflow_env.CHUTE_V1, scene=scene, config={"dx": 4e-3},
                 randomize={"obstacle_jitter": 1.01 * largest})


def test_plots_draw_the_polygon_and_shade_its_span():
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle
    from matplotlib.patches import Polygon as PolygonPatch

    from solvers.plotting import draw_obstacles

    scene = preset("paper-2022-wedge")
    ax = Figure().add_subplot()
    draw_obstacles(ax, scene)
    (drawn,) = ax.patches
    assert isinstance(drawn, PolygonPatch)
    assert drawn.get_xy()[:3] == pytest.approx(1e3 * np.array(scene.obstacles[0].vertices))
    ax = Figure().add_subplot()
    draw_obstacles(ax, preset("paper-2022"))
    assert isinstance(ax.patches[0], Circle)
    # the side view along the apex line spans the wedge's whole length; off it, its chord
    ob = scene.obstacles[0]
    assert geometry.span_on_line(ob, 0.100) == pytest.approx((0.286, 0.326))
    lo, hi = geometry.span_on_line(ob, 0.105)
    assert lo == pytest.approx(0.286 + 0.005 / math.tan(math.radians(20.0))) and hi == pytest.approx(0.326)
    assert geometry.span_on_line(ob, 0.13) is None


def test_near_face_is_the_cylinders_old_neighbourhood_and_a_polygons_offset():
    X, Y = np.meshgrid(np.linspace(0.2, 0.4, 81), np.linspace(0.0, 0.2, 81))
    cyl = preset("paper-2022").obstacles[0]
    assert (geometry.near_face(cyl, X, Y)
            == (np.hypot(X - cyl.center[0], Y - cyl.center[1]) <= cyl.radius + cyl.diameter)).all()
    wedge = preset("paper-2022-wedge").obstacles[0]
    near = geometry.near_face(wedge, X, Y)
    d = geometry.signed_distance(wedge, X, Y)[0]
    width = geometry.stagnation(wedge).width
    assert near[d < 0].all() and near[d <= width].all() and not near[d > width].any()
