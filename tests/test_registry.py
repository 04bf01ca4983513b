"""The solver registry: one entry per kind, cost estimates from each solver's own sizing."""

from __future__ import annotations

import pytest

from solvers import SOLVER_KINDS, Scene, estimate_cost, make_solver, preset
from solvers.continuum.config import ContinuumConfig
from solvers.continuum.grid import build_grid
from solvers.dem.config import DEMConfig
from solvers.registry import SOLVERS, SolverKind, config_model, solver_kind

TINY = Scene(
    name="tiny",
    chute={"x_min": 0.15, "x_max": 0.21, "y_min": 0.0, "y_max": 0.04},
    obstacles=[{"center": (0.19, 0.01), "diameter": 0.01}],
    t_end=0.05,
    output_interval=0.01,
    obs_dx=0.004,
)


def test_every_kind_has_a_config_a_solver_and_a_cost():
    assert SOLVER_KINDS == tuple(SOLVERS) and {"continuum", "dem"} <= set(SOLVER_KINDS)
    for kind in SOLVER_KINDS:
        entry = solver_kind(kind)
        assert entry.config_model() is config_model(kind)
        assert entry.solver_class().kind == kind
        assert callable(entry.cost_function())


def test_unknown_kind_lists_the_known_ones():
    with pytest.raises(ValueError, match=r"solver kind must be one of \('continuum', 'dem'"):
        make_solver("lattice-boltzmann", TINY)


def test_a_kind_is_one_entry(monkeypatch):
    monkeypatch.setitem(SOLVERS, "coarse", SolverKind(
        name="coarse", config="solvers.continuum.config:ContinuumConfig",
        solver="solvers.continuum.solver:ContinuumSolver", cost="solvers.continuum.cost:estimate_cost"))
    assert estimate_cost("coarse", TINY, {"dx": 0.004}).cells == 15 * 10
    assert make_solver("coarse", TINY, {"dx": 0.004}).t == 0.0


@pytest.mark.parametrize(("scene", "dx"), [(TINY, 0.002), (preset("paper-2022"), 0.004),
                                           (preset("paper-2022-no-obstacle"), 0.004)])
def test_continuum_cells_are_the_grid_builders(scene, dx):
    config = ContinuumConfig(dx=dx)
    grid = build_grid(scene, config)
    assert estimate_cost("continuum", scene, config).cells == grid.nx * grid.ny_full


def test_continuum_cost_of_an_absurd_grid_is_a_number_not_an_allocation():
    cost = estimate_cost("continuum", preset("paper-2022"), {"dx": 1e-9})
    assert cost.cells == pytest.approx(0.33e9 * 0.2e9, rel=1e-6)


@pytest.mark.parametrize("config", [{}, {"particle_scale": 3.0}, {"particle_scale": 2.0, "lateral_width": 0.02}])
def test_dem_parcels_are_the_solvers_own_count(config):
    # TINY's obstacle is off the centre line: no mirror, the whole span is simulated
    solver = make_solver("dem", TINY, config)
    assert estimate_cost("dem", TINY, DEMConfig(**config)).particles == pytest.approx(
        solver.expected_particles, abs=1.0)


def test_dem_parcels_scale_as_particle_scale_cubed():
    paper = preset("paper-2022")
    coarse = estimate_cost("dem", paper, {"particle_scale": 4.0}).particles
    fine = estimate_cost("dem", paper, {"particle_scale": 1.0}).particles
    assert fine / coarse == pytest.approx(64.0, rel=1e-12)
    # Eq. 15 over the domain: h0 W L / (pi d^3 / 6) parcels of d = 4 mm
    assert coarse == pytest.approx(0.015 * 0.2 * 0.33 / (3.141592653589793 / 6 * 0.004**3), rel=1e-12)
