"""Initial material blocks in the DEM: a seeded packing holding the block's mass
(rho_s h area, as in the continuum) at its velocity; what the DEM cannot hold is refused."""

from __future__ import annotations

import numpy as np
import pytest

from solvers import Scene, SceneNotSupportedError, make_solver
from solvers.scene import Chute, Inlet, MaterialBlock, Obstacle

CONFIG = {"particle_scale": 2.0, "stiffness_scale": 1.0, "threads": 1}
BLOCKS = Scene(
    name="dem-test-blocks",
    chute=Chute(x_min=0.0, x_max=0.06, y_min=0.0, y_max=0.03, lateral="wall"),
    obstacles=[Obstacle(center=(0.045, 0.015), diameter=0.008)],
    inlet=Inlet(h0=0.003, u0=1.0, on_at_start=False),
    initial=[MaterialBlock(x_range=(0.01, 0.05), h=0.004, u=0.8, v=0.0),
             MaterialBlock(x_range=(0.02, 0.03), y_range=(0.01, 0.02), h=0.008, u=0.2)],
    t_end=0.05, output_interval=0.01, obs_dx=0.0025,
)


def _block_mass(scene: Scene) -> float:
    """rho_s h area of the blocks, later ones replacing earlier ones, minus the cylinder."""
    (b0, b1), rho = scene.initial, scene.material.density
    ob = scene.obstacles[0]
    area0 = (b0.x_range[1] - b0.x_range[0]) * scene.chute.width - np.pi * ob.radius**2
    area1 = (b1.x_range[1] - b1.x_range[0]) * (b1.y_range[1] - b1.y_range[0])
    return rho * (b0.h * (area0 - area1) + b1.h * area1)


def test_blocks_hold_their_mass_and_velocity_like_the_continuum():
    dem = make_solver("dem", BLOCKS, CONFIG)
    d = dem.diagnostics()
    parcel = dem.system.mass.max()
    assert d["n_particles"] > 300
    assert d["mass"] == pytest.approx(_block_mass(BLOCKS), abs=parcel + 0.01 * d["mass"])
    continuum = make_solver("continuum", BLOCKS).diagnostics()
    assert continuum["mass"] == pytest.approx(d["mass"], rel=0.01)
    pos, vel, m = dem.system.positions, dem.system.velocities, dem.system.masses_kg
    inner = (pos[:, 0] > 0.022) & (pos[:, 0] < 0.028) & (pos[:, 1] > 0.012) & (pos[:, 1] < 0.018)
    assert inner.sum() > 10 and np.allclose(vel[inner], [0.2, 0.0, 0.0])
    assert (vel[:, 0] >= 0.2 - 1e-12).all() and (vel[:, 0] <= 0.8 + 1e-12).all()
    assert np.all(vel[:, 1:] == 0.0)
    b1, rho = BLOCKS.initial[1], BLOCKS.material.density
    inner_mass = rho * b1.h * 0.01 * 0.01
    momentum = 0.8 * (_block_mass(BLOCKS) - inner_mass) + 0.2 * inner_mass
    assert (m * vel[:, 0]).sum() == pytest.approx(momentum, rel=0.015)
    gap = np.hypot(pos[:, 0] - 0.045, pos[:, 1] - 0.015) - 0.004
    assert (gap >= dem.system.radii - 1e-12).all()  # none inside the cylinder
    obs = dem.step(0.01)
    assert obs.h.sum() > 0 and np.isfinite(obs.u).all()


def test_the_packing_is_seeded():
    solver = make_solver("dem", BLOCKS, CONFIG)
    a = solver.reset(seed=1) and solver.system.positions
    b = solver.reset(seed=1) and solver.system.positions
    c = solver.reset(seed=2) and solver.system.positions
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_a_block_outside_the_simulated_strip_is_refused_by_name():
    wide = BLOCKS.model_copy(update={"obstacles": [], "initial": [
        MaterialBlock(x_range=(0.01, 0.02), y_range=(0.0, 0.005), h=0.004)]})
    with pytest.raises(SceneNotSupportedError, match=r"initial\[0\]\.y_range") as err:
        make_solver("dem", wide, {**CONFIG, "lateral_width": 0.01})
    assert err.value.field == "initial[0].y_range"


def test_blocks_beyond_max_particles_are_refused_by_name():
    deep = BLOCKS.model_copy(update={"initial": [MaterialBlock(x_range=(0.0, 0.06), h=0.5)]})
    with pytest.raises(SceneNotSupportedError, match="initial") as err:
        make_solver("dem", deep, {**CONFIG, "max_particles": 10_000})
    assert err.value.field == "initial"
