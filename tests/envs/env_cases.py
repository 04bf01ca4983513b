"""Tiny scenes and cheap solver settings shared by the Gymnasium env tests.

The chute is 60 mm x 40 mm (x from 0.15 to 0.21 m) on a 4 mm observation grid
(15 x 10 cells) with one 10 mm cylinder on its centre line; the continuum runs at
dx = 2 mm. Episodes last a few tenths of a second.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from solvers import Chute, CoulombFriction, Inlet, Obstacle, Scene

ROOT = Path(__file__).resolve().parents[2]
DEM_LANDED = (ROOT / "solvers" / "dem" / "solver.py").exists()

SOLVER_KINDS = [
    "continuum",
    pytest.param("dem", marks=pytest.mark.skipif(
        not DEM_LANDED, reason="the DEM solver (solvers/dem/solver.py) has not landed yet")),
]
"""Parametrise a test over both solvers."""

SOLVER_CONFIGS = {
    "continuum": {"dx": 0.002},
    "dem": {},
}
"""Cheap settings of each solver for the tiny scenes."""

TINY_CHUTE = Chute(x_min=0.15, x_max=0.21, y_min=0.0, y_max=0.04)
TINY_CYLINDER = Obstacle(center=(0.18, 0.02), diameter=0.01)


def tiny_scene() -> Scene:
    """40 degree chute, delta = 18 degree Coulomb friction, 10 mm cylinder, 0.2 s."""
    return Scene(
        name="tiny-chute",
        chute=TINY_CHUTE,
        obstacles=[TINY_CYLINDER],
        inlet=Inlet(h0=0.006, u0=1.0),
        friction=CoulombFriction(delta_deg=18.0),
        t_end=0.2,
        output_interval=0.01,
        obs_dx=0.004,
    )
