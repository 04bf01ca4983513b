"""The DEM's fields: a seeded random inlet at the exact mass flow, a mass-conserving
coarse-graining kernel, and h with the continuum's meaning (mass / (rho_s area)).

The measurement of graininess and lanes on the paper run is a benchmark
(``benchmarks/dem_fields.py``), not a test; these tests assert the mechanisms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import InletSwitch, Scene, make_solver
from solvers.dem.coarse_grain import column_fields
from solvers.scene import Chute, Inlet, Material, Obstacle

PAPER_MATERIAL = {"particle_scale": 2.0, "stiffness_scale": 1.0, "threads": 1}
LONG = Scene(
    name="dem-test-inlet",
    chute=Chute(x_min=0.0, x_max=0.5, y_min=0.0, y_max=0.04, lateral="wall"),
    inlet=Inlet(h0=0.004, u0=1.0),
    t_end=0.1, output_interval=0.01, obs_dx=0.004,
)
CYLINDER = Scene(
    name="dem-test-cylinder",
    chute=Chute(x_min=0.0, x_max=0.05, y_min=0.0, y_max=0.03, lateral="wall"),
    obstacles=[Obstacle(center=(0.03, 0.015), diameter=0.008)],
    inlet=Inlet(h0=0.003, u0=1.0),
    t_end=0.05, output_interval=0.01, obs_dx=0.0025,
)


def _inlet_zone(seed: int, scene: Scene = LONG, duration: float = 0.02):
    solver = make_solver("dem", scene, PAPER_MATERIAL)
    solver.reset(seed=seed)
    solver.step(duration)
    return solver


def test_the_inlet_is_reproducible_by_seed_and_differs_between_seeds():
    a, b, c = (_inlet_zone(s).system.positions for s in (3, 3, 4))
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_inlet_positions_fill_the_span_instead_of_lattice_lanes():
    """Cross-slope positions are uniform over the span's interior: a lattice of rows would
    put every parcel within the jitter of its site (fraction 1 near the old sites)."""
    solver = _inlet_zone(0, duration=0.04)
    stream = solver.inlet_stream
    y = solver.system.positions[:, 1]
    lo, hi = stream.y_span
    n_row = len(stream.row_y)
    pitch = (hi - lo) / n_row
    offset = (y - lo) / pitch % 1.0  # 0.5 at the sites of a lattice of n_row per row
    near_sites = np.abs(offset - 0.5) < 0.1
    assert len(y) > 600
    assert near_sites.mean() == pytest.approx(0.2, abs=0.06)
    counts, _ = np.histogram(y, bins=4, range=(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)))
    assert counts.std() / counts.mean() < 0.15


@pytest.mark.parametrize("spread", [0.0, 0.2])
def test_the_inlet_delivers_the_scene_mass_flow_exactly(spread):
    """Inserted mass = m_dot t minus what the layers still owe (rows not yet due, the owed
    remainder), to round-off; and what they owe is under one row per layer."""
    solver = _inlet_zone(1, LONG.model_copy(update={"material": Material(size_dispersity=spread)}))
    sys_, stream = solver.system, solver.inlet_stream
    assert sys_.counts()["n_removed"] == 0
    inserted = sys_.mass[: sys_.n].sum()
    n_row, a = len(stream.row_y), stream.spacing
    owed_rows = sys_._layer_phase / a * stream.layer_fill * n_row
    owed = stream.mean_mass * (owed_rows + sys_._layer_acc).sum()
    m_dot = stream.mass_flow  # of the simulated half: the scene's is twice it
    assert solver.describe()["inlet_mass_flow_kg_s"] == pytest.approx(LONG.mass_flow_rate(),
                                                                      rel=1e-12)
    assert inserted + owed == pytest.approx(m_dot * solver.t, rel=1e-9)
    per_row = stream.mean_mass * n_row * (1.0 + spread) ** 3
    assert abs(owed) < per_row * len(stream.layer_u)
    if spread:
        d = 2.0 * sys_.radii / solver.parcel_diameter
        assert d.min() >= 0.8 - 1e-12 and d.max() <= 1.2 + 1e-12


def test_size_spread_is_a_config_option_wider_than_the_scene_dispersity():
    solver = make_solver("dem", LONG, {**PAPER_MATERIAL, "size_spread": 0.1})
    assert solver.describe()["size_spread"] == 0.1
    solver.step(0.02)
    d = 2.0 * solver.system.radii / solver.parcel_diameter
    assert d.min() >= 0.9 - 1e-12 and d.max() <= 1.1 + 1e-12 and d.max() - d.min() > 0.15


def _cloud(n=400, seed=0):
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(-0.001, 0.021, n), rng.uniform(0.0, 0.01, n),
                           rng.uniform(0.0, 0.005, n)])
    rad = rng.uniform(0.0004, 0.0006, n)
    mass = 900.0 * 4 / 3 * math.pi * rad**3
    vel = rng.normal(size=(n, 3))
    return pos, vel, rad, mass


@pytest.mark.parametrize("width", [0.0, 0.0005, 0.002, 0.02])
@pytest.mark.parametrize("periodic", [False, True])
def test_coarse_graining_conserves_mass_exactly_whatever_the_kernel(width, periodic):
    """Kernel tails beyond the grid are folded (or wrapped) back and columns inside a solid
    receive nothing, yet the columns hold the selected particles' mass to round-off."""
    pos, vel, rad, mass = _cloud()
    select = (pos[:, 0] >= 0.0) & (pos[:, 0] < 0.02)
    fluid = np.ones((5, 10), bool)
    fluid[2, 4:6] = False
    cols = column_fields(pos, vel, rad, mass, select, (0.0, 0.002, 10), (0.0, 0.002, 5),
                         width=width, periodic_y=periodic, fluid=fluid)
    assert cols.mass.sum() == pytest.approx(mass[select].sum(), rel=1e-13)
    assert cols.volume.sum() == pytest.approx((4 / 3 * math.pi * rad[select] ** 3).sum(), rel=1e-13)
    assert (cols.mass[~fluid] == 0.0).all()
    momentum = (cols.mass * cols.u).sum()
    assert momentum == pytest.approx((mass * vel[:, 0])[select].sum(), rel=1e-12)
    mirrored = column_fields(pos, vel, rad, mass, select, (0.0, 0.002, 10), (0.0, 0.002, 10),
                             mirror_y=0.01, width=width)
    assert mirrored.mass.sum() == pytest.approx(2 * mass[select].sum(), rel=1e-13)


def test_a_wide_kernel_keeps_a_wall_bounded_uniform_layer_uniform():
    """Mirrored tails: a uniform layer between walls stays uniform up to the walls."""
    d = 1e-3
    i, j, k = np.meshgrid(np.arange(40), np.arange(20), np.arange(3), indexing="ij")
    pos = (np.stack([i, j, k], axis=-1).reshape(-1, 3) + 0.5) * d
    rad = np.full(len(pos), 0.5 * d)
    mass = 1000.0 * 4 / 3 * math.pi * rad**3
    cols = column_fields(pos, np.zeros_like(pos), rad, mass, np.ones(len(pos), bool),
                         (0.0, 2 * d, 20), (0.0, 2 * d, 10), width=1.5 * d)
    assert np.allclose(cols.volume, cols.volume.mean(), rtol=1e-4)
    sharp = column_fields(pos, np.zeros_like(pos), rad, mass, np.ones(len(pos), bool),
                          (0.0, 2 * d, 20), (0.0, 2 * d, 10), width=0.0)
    assert np.allclose(sharp.volume, cols.volume, rtol=1e-4)


@pytest.mark.parametrize("config", [{}, {"fidelity": "half"}, {"cg_width": 0.0},
                                    {"cg_width": 2.0}])
def test_h_carries_the_dem_mass_as_in_the_continuum(config):
    """rho_s sum(h) cell area is the DEM's mass in the domain (Eq. 15 convention), with an
    obstacle's cells left empty; the free-surface height and solid fraction ride along."""
    solver = make_solver("dem", CYLINDER, {**PAPER_MATERIAL, **config})
    obs = solver.step(0.04)
    d = solver.diagnostics()
    cell = (obs.x[1] - obs.x[0]) * (obs.y[1] - obs.y[0])
    assert d["mass"] > 0.0
    assert CYLINDER.material.density * obs.h.sum() * cell == pytest.approx(d["mass"], rel=1e-12)
    assert (obs.h[obs.solid] == 0).all() and (obs.surface_height[obs.solid] == 0).all()
    wet = obs.h > 0
    assert np.allclose(obs.solid_fraction[wet] * obs.surface_height[wet], obs.h[wet], rtol=1e-12)
    assert (obs.solid_fraction <= 1.0).all()
    continuum = make_solver("continuum", CYLINDER).observe()
    assert continuum.surface_height is None and continuum.solid_fraction is None


def test_a_periodic_strip_standing_for_the_whole_width_carries_its_mass():
    scene = LONG.model_copy(update={"chute": Chute(x_min=0.0, x_max=0.04, y_min=0.0, y_max=0.2,
                                                   lateral="periodic"),
                                    "inlet_schedule": [InletSwitch(t=1.0, on=False)],
                                    "obs_dx": 0.01})
    solver = make_solver("dem", scene, {**PAPER_MATERIAL, "lateral_width": 0.012,
                                        "fidelity": "full"})
    obs = solver.step(0.05)
    cell = (obs.x[1] - obs.x[0]) * (obs.y[1] - obs.y[0])
    assert scene.material.density * obs.h.sum() * cell == pytest.approx(
        solver.diagnostics()["mass"], rel=1e-12)
