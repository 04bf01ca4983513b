"""Tiny run files for the animation and export tests: a continuum run and a DEM run with
particles, and both past a wedge.

Both use a 60 mm x 40 mm window of the paper's chute with a 10 mm cylinder, 4 mm
observation cells (15 x 10), the inlet switched off before the end.
"""

from __future__ import annotations

from pathlib import Path

from solvers import Chute, InletSwitch, Obstacle, Polygon, Scene, make_solver
from solvers.run import run_to_file

SCENE = Scene(
    name="viz-window",
    chute=Chute(x_min=0.15, x_max=0.21, y_min=0.0, y_max=0.04),
    obstacles=[Obstacle(center=(0.19, 0.02), diameter=0.01)],
    inlet_schedule=[InletSwitch(t=0.08, on=False)],
    t_end=0.1, output_interval=0.01, obs_dx=0.004,
)
DEM_SCENE = SCENE.model_copy(update={"name": "viz-window-dem", "t_end": 0.04,
                                      "inlet_schedule": [InletSwitch(t=0.03, on=False)]})

# the same window with a wedge, a V-deflector and an oblique wall, 2 mm observation cells
POLYGON_SCENE = SCENE.model_copy(update={
    "name": "viz-window-polygons", "t_end": 0.02, "obs_dx": 0.002, "inlet_schedule": [],
    "obstacles": [Polygon.wedge((0.165, 0.012), half_angle_deg=25.0, length=0.012),
                  Polygon.v_deflector((0.165, 0.030), half_angle_deg=35.0, arm_length=0.008, thickness=0.002),
                  Polygon.wall((0.190, 0.008), (0.200, 0.030), thickness=0.002)]})


def continuum_run(path: Path) -> Path:
    """11 frames of the continuum solver (dx = 2 mm)."""
    run_to_file(make_solver("continuum", SCENE, {"dx": 2e-3}), path, progress=False)
    return path


def polygon_run(path: Path) -> Path:
    """3 frames of the continuum solver (dx = 2 mm) around the three polygon obstacles."""
    run_to_file(make_solver("continuum", POLYGON_SCENE, {"dx": 2e-3}), path, progress=False)
    return path


def dem_run(path: Path):
    """5 frames of the DEM (3 mm parcels) with particle positions, velocities and radii;
    returns the path and the solver (at the last frame)."""
    solver = make_solver("dem", DEM_SCENE, {"particle_scale": 3.0, "threads": 1})
    run_to_file(solver, path, progress=False, particles=True)
    return path, solver


WEDGE_SCENE = SCENE.model_copy(update={
    "name": "viz-window-wedge", "t_end": 0.04, "inlet_schedule": [InletSwitch(t=0.03, on=False)],
    "obstacles": [Polygon.wedge(apex=(0.175, 0.02), half_angle_deg=20.0, length=0.02)]})


def wedge_runs(directory: Path) -> tuple[Path, Path]:
    """5 frames each of the continuum (dx = 2 mm) and the DEM (3 mm parcels, particles
    stored) past a 20 degree wedge of 20 mm with its apex upstream on the window's centre line."""
    continuum, dem = directory / "wedge.h5", directory / "wedge-dem.h5"
    run_to_file(make_solver("continuum", WEDGE_SCENE, {"dx": 2e-3}), continuum, progress=False)
    run_to_file(make_solver("dem", WEDGE_SCENE, {"particle_scale": 3.0, "threads": 1}), dem, progress=False,
                particles=True)
    return continuum, dem
