"""Cut-cell obstacles: exact geometry, smooth in the obstacle's position, no mass through the wall,
a layer at rest stays at rest around an off-grid cylinder."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from solvers import Chute, CoulombFriction, Inlet, MaterialBlock, Obstacle, Scene, make_solver
from solvers.continuum.cutcell import MERGE_BELOW, build_cut_cells

CUT = {"scheme": "muscl-hancock", "obstacles": "cut-cell"}


def scene_with(center, diameter=0.014, **update) -> Scene:
    base = Scene(chute=Chute(x_min=0.15, x_max=0.27, y_min=0.0, y_max=0.06),
                 obstacles=[Obstacle(center=center, diameter=diameter)], t_end=0.2, obs_dx=0.004)
    return base.model_copy(update=update)


def geometry(scene: Scene, dx: float):
    c = scene.chute
    x = c.x_min + dx * (np.arange(round(c.length / dx)) + 0.5)
    y = c.y_min + dx * (np.arange(round(c.width / dx)) + 0.5)
    return build_cut_cells(scene, x, y, dx, dx, 2)


def test_fractions_and_apertures_are_the_circles_and_close_the_boundary():
    dx = 2e-3
    scene = scene_with((0.2103, 0.0291))
    cut = geometry(scene, dx)
    solid_area = (1.0 - cut.alpha).sum() * dx * dx
    assert solid_area == pytest.approx(math.pi * 0.007**2, rel=1e-6)
    # each cut cell: the open faces and the wall close its boundary (divergence theorem), and
    # the wall's length is the arc inside the cell, so the normals sum to the circle's
    wx = (cut.ap_x[:, 1:] - cut.ap_x[:, :-1]) * dx
    wy = (cut.ap_y[1:, :] - cut.ap_y[:-1, :]) * dx
    assert abs(wx.sum()) < 1e-12 and abs(wy.sum()) < 1e-12
    assert np.hypot(wx, wy).sum() == pytest.approx(2 * math.pi * 0.007, rel=0.01)
    small = (cut.alpha > 0) & (cut.alpha < MERGE_BELOW)
    assert small.any() and (cut.target[small] >= 0).all()
    assert (cut.alpha.ravel()[cut.target[small]] >= MERGE_BELOW).all()


def test_geometry_moves_continuously_with_the_obstacle():
    dx = 2e-3
    a = geometry(scene_with((0.2100, 0.0300)), dx)
    b = geometry(scene_with((0.2100, 0.0300 + 1e-6)), dx)
    # a shift of 1e-6 m changes each fraction by at most ~ 2 r shift / dx^2 of a cell
    assert np.abs(a.alpha - b.alpha).max() < 2e-3
    assert np.abs(a.ap_x - b.ap_x).max() < 2e-3
    assert 0 < np.abs(a.alpha - b.alpha).max()


def test_no_mass_through_the_wall_and_a_closed_balance():
    scene = scene_with((0.2103, 0.0291))
    solver = make_solver("continuum", scene, {**CUT, "dx": 2e-3})
    solver.step(0.15)
    d = solver.diagnostics()
    assert abs(d["mass_balance"]) <= 1e-10 * d["mass_in"]
    cut = solver._layout.cut
    # faces that are closed carry no flux; cells without fluid hold nothing
    fx, fy = solver._ws.fx, solver._ws.fy
    assert not fx[0][cut.ap_x == 0.0].any() and not fy[0][cut.ap_y == 0.0].any()
    assert not solver._ws.U[0][cut.solid].any()
    assert solver.observe().h.min() >= 0.0


def test_a_layer_at_rest_stays_at_rest_around_an_off_grid_cylinder():
    """Lake at rest: the wall's pressure balances the open faces' in every cut cell."""
    scene = scene_with((0.2103, 0.0291), chute=Chute(inclination_deg=0.0, x_min=0.15, x_max=0.27,
                                                      y_min=0.0, y_max=0.06),
                       inlet=Inlet(on_at_start=False), friction=CoulombFriction(delta_deg=0.0),
                       initial=[MaterialBlock(x_range=(0.15, 0.27), h=0.01)])
    solver = make_solver("continuum", scene, {**CUT, "dx": 2e-3, "fidelity": "full"})
    solver.step(0.05)
    h, m, n = (a[solver.grid.interior] for a in solver._ws.U)
    fluid = ~solver._layout.cut.solid[solver.grid.interior]
    assert np.abs(h[fluid] - 0.01).max() < 1e-12
    assert np.abs(m).max() < 1e-12 and np.abs(n).max() < 1e-12


def test_cut_cells_need_the_one_stage_scheme():
    with pytest.raises(ValidationError, match="obstacles = 'cut-cell' needs scheme"):
        make_solver("continuum", scene_with((0.21, 0.03)), {"scheme": "kp-rk2", "obstacles": "cut-cell"})


def test_obstacles_auto_is_cut_cells_with_muscl_hancock_and_the_staircase_with_kp_rk2():
    scene = scene_with((0.2103, 0.0317))
    default = make_solver("continuum", scene, {})
    assert default.config.obstacles == "auto" and default.config.geometry == "cut-cell"
    assert default.describe()["obstacles"].startswith("cut cells")
    kp = make_solver("continuum", scene, {"scheme": "kp-rk2"})
    assert kp.config.geometry == "staircase" and kp.describe()["obstacles"].startswith("slip walls on the staircase")
    staircase = make_solver("continuum", scene, {"obstacles": "staircase"})
    assert staircase.describe()["obstacles"].startswith("slip walls on the staircase")
    assert default._layout.cut is not None and kp._layout.cut is None and staircase._layout.cut is None
