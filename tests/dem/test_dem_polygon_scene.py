"""Polygon obstacles in the DEM's scenes (issue 24): a wedge on a tiny chute through the
Solver interface, with the exact mass ledger and no parcel inside the prism."""

from __future__ import annotations

import numpy as np
import pytest

from solvers import InletSwitch, Scene, make_solver
from solvers.geometry import signed_distance
from solvers.scene import Chute, Inlet, Polygon

WEDGE = Polygon.wedge((0.024, 0.015), half_angle_deg=25.0, length=0.010)
WEDGE_SCENE = Scene(
    name="dem-test-wedge",
    chute=Chute(x_min=0.0, x_max=0.05, y_min=0.0, y_max=0.03),
    inlet=Inlet(h0=0.004, u0=1.0),
    obstacles=[WEDGE],
    inlet_schedule=[InletSwitch(t=0.12, on=False)],
    t_end=0.2, output_interval=0.01, obs_dx=0.004,
)
PAPER_MATERIAL = {"particle_scale": 2.0, "stiffness_scale": 1.0, "threads": 1}


@pytest.fixture(scope="module")
def wedge_run():
    solver = make_solver("dem", WEDGE_SCENE, PAPER_MATERIAL)
    frames = []
    for _ in range(8):
        obs = solver.step(0.01)
        frames.append((obs, solver.diagnostics()))
    return solver, frames


def test_the_wedge_is_a_prism_wall_of_the_whole_width_run(wedge_run):
    solver, _ = wedge_run
    walls = [type(w).__name__ for w in solver.walls()]
    assert walls.count("PrismWall") == 1
    # the wedge's apex line is the mirror line: 'auto' keeps the whole width (as for a cylinder)
    assert solver.describe()["sides"] == ["wall", "wall"]


def test_the_mass_ledger_is_exact_and_no_parcel_enters_the_wedge(wedge_run):
    solver, frames = wedge_run
    for obs, d in frames:
        assert abs(d["mass_balance"]) <= 1e-9 * max(d["mass_in"], 1e-12)
        assert (obs.h[obs.solid] == 0.0).all() and np.isfinite(obs.h).all()
    assert frames[-1][1]["mass_in"] > 0.0
    p = solver.particle_positions()
    d, _, _ = signed_distance(WEDGE, p["positions"][:, 0], p["positions"][:, 1])
    assert len(d) > 0
    assert (d > -0.5 * p["radii"]).all()  # overlaps stay a small fraction of a radius


def test_the_flow_reaches_the_wedge_and_is_deflected_around_its_apex(wedge_run):
    solver, frames = wedge_run
    obs, d = frames[-1]
    assert d["front_x"] > WEDGE.vertices[0][0]
    # parcels beside the wedge move away from its apex line (the faces turn the stream)
    p = solver.particle_positions()
    x, y = p["positions"][:, 0], p["positions"][:, 1]
    vy = p["velocities"][:, 1]
    beside = (x > 0.026) & (x < 0.034) & (np.abs(y - 0.015) > 0.002) & (np.abs(y - 0.015) < 0.01)
    assert beside.sum() >= 5
    assert np.mean(vy[beside] * np.sign(y[beside] - 0.015)) > 0.0
