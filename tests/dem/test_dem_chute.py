"""DEM scenes through the Solver interface: inlet, outflow, bookkeeping, knobs, contract.

Tiny chutes only (a few hundred parcels): the paper's material on a 40 degree chute, 2 mm
parcels (particle_scale = 2) at the full Table I stiffness.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from solvers import InletSwitch, Scene, SolverDivergedError, StabilityLimitError, make_solver
from solvers.dem import DEMConfig, ParticleSystem
from solvers.scene import Chute, Inlet, Material, Obstacle

STRIP = Scene(
    name="dem-test-strip",
    chute=Chute(x_min=0.0, x_max=0.04, y_min=0.0, y_max=0.012, lateral="periodic"),
    inlet=Inlet(h0=0.004, u0=1.0),
    inlet_schedule=[InletSwitch(t=0.12, on=False)],
    t_end=0.2, output_interval=0.01, obs_dx=0.004,
)
PAPER_MATERIAL = {"particle_scale": 2.0, "stiffness_scale": 1.0, "threads": 1}


@pytest.fixture(scope="module")
def strip_history():
    solver = make_solver("dem", STRIP, PAPER_MATERIAL)
    frames = []
    for _ in range(20):
        obs = solver.step(0.01)
        frames.append((obs, solver.diagnostics()))
    return solver, frames


def test_counts_balance_exactly_at_every_frame(strip_history):
    _, frames = strip_history
    for _, d in frames:
        assert d["n_particles"] == d["n_entered"] - d["n_left"]
        assert d["n_simulated"] == d["n_inserted"] - d["n_removed"]
        assert abs(d["mass_balance"]) <= 1e-12 * max(d["mass_in"], 1e-30)


def test_inlet_reaches_a_steady_mass_with_outflow_equal_to_the_mass_flow(strip_history):
    _, frames = strip_history
    by_t = {round(obs.t, 3): d for obs, d in frames}
    masses = [by_t[t]["mass"] for t in (0.08, 0.1, 0.12)]
    assert max(masses) - min(masses) <= 0.05 * np.mean(masses)
    outflow = (by_t[0.12]["mass_out"] - by_t[0.08]["mass_out"]) / 0.04
    assert outflow == pytest.approx(STRIP.mass_flow_rate(), rel=0.05)


def test_domain_empties_after_the_inlet_stops(strip_history):
    _, frames = strip_history
    obs, d = frames[-1]
    assert not obs.inlet
    assert d["n_particles"] == 0
    assert d["mass"] == 0.0


def test_same_seed_is_bit_identical_for_any_thread_count():
    runs = []
    for seed, threads in ((5, 1), (5, 2), (6, 1)):
        solver = make_solver("dem", STRIP, {**PAPER_MATERIAL, "threads": threads})
        solver.reset(seed=seed)
        solver.step(0.03)
        runs.append(solver.system.positions)
    assert np.array_equal(runs[0], runs[1])
    assert runs[0].shape != runs[2].shape or not np.array_equal(runs[0], runs[2])


OBSTACLE = Scene(
    name="dem-test-cylinder",
    chute=Chute(x_min=0.0, x_max=0.05, y_min=0.0, y_max=0.03, lateral="wall"),
    obstacles=[Obstacle(center=(0.03, 0.015), diameter=0.008)],
    inlet=Inlet(h0=0.003, u0=1.0),
    t_end=0.05, output_interval=0.01, obs_dx=0.0025,
)


def test_auto_keeps_the_whole_width_when_an_obstacle_sits_on_the_mirror_line():
    auto = make_solver("dem", OBSTACLE, PAPER_MATERIAL)
    assert auto.describe()["sides"] == ["wall", "wall"]
    assert any("lies on the mirror line" in r for r in auto.describe()["reductions"])
    pair = OBSTACLE.model_copy(update={"obstacles": [Obstacle(center=(0.03, 0.007), diameter=0.006),
                                                     Obstacle(center=(0.03, 0.023), diameter=0.006)]})
    assert make_solver("dem", pair, PAPER_MATERIAL).describe()["sides"] == ["mirror", "wall"]


def test_observation_contract_with_an_obstacle_on_the_half_domain():
    solver = make_solver("dem", OBSTACLE, {**PAPER_MATERIAL, "fidelity": "half"})
    first = solver.diagnostics()
    obs = solver.step(0.05)
    d = solver.diagnostics()
    assert list(d) == list(first)
    assert obs.h.shape == obs.u.shape == obs.v.shape == OBSTACLE.obs_shape()
    for field in (obs.h, obs.u, obs.v):
        assert np.isfinite(field).all()
        assert (field[obs.solid] == 0.0).all()
    assert obs.solid.any()
    assert solver.describe()["sides"] == ["mirror", "wall"]
    # the mirror images make the field symmetric about the centre line
    assert np.allclose(obs.h, obs.h[::-1], atol=1e-12)
    assert d["mass"] > 0 and 0.0 < obs.V_pa < 5.0
    assert 0.2 < d["solid_fraction"] < 0.7
    # the particles never enter the cylinder
    p = solver.particle_positions()
    gap = np.hypot(p["positions"][:, 0] - 0.03, p["positions"][:, 1] - 0.015) - 0.004
    assert (gap > -0.5 * p["radii"]).all()
    view = solver.side_view()
    assert view["u"].shape == (len(view["z"]), len(view["x"]))


def test_speed_knobs_change_the_model_as_documented():
    coarse = make_solver("dem", STRIP, {**PAPER_MATERIAL, "particle_scale": 3.0})
    fine = make_solver("dem", STRIP, PAPER_MATERIAL)
    soft = make_solver("dem", STRIP, {**PAPER_MATERIAL, "stiffness_scale": 0.1})
    for s in (coarse, fine):
        assert s.describe()["inlet_mass_flow_kg_s"] == pytest.approx(STRIP.mass_flow_rate(),
                                                                      rel=1e-9)
    assert coarse.expected_particles == pytest.approx(fine.expected_particles * (2 / 3) ** 3,
                                                      rel=0.1)
    assert soft.system.dt == pytest.approx(fine.system.dt * math.sqrt(10.0), rel=1e-12)
    full = make_solver("dem", STRIP, {**PAPER_MATERIAL, "fidelity": "full"})
    assert full.describe()["sides"] == ["periodic", "periodic"]
    assert fine.describe()["sides"] == ["mirror", "mirror"]


def test_a_narrow_periodic_strip_stands_for_the_whole_width():
    wide = STRIP.model_copy(update={"chute": STRIP.chute.model_copy(update={"y_max": 0.2}),
                                    "obs_dx": 0.01})
    solver = make_solver("dem", wide, {**PAPER_MATERIAL, "lateral_width": 0.012,
                                       "fidelity": "full"})
    assert solver.describe()["sides"] == ["periodic", "periodic"]
    obs = solver.step(0.06)
    d = solver.diagnostics()
    assert np.allclose(obs.h, obs.h[0])  # every row is the strip's average
    assert d["mass_in"] == pytest.approx(d["n_entered"] * solver.system.mass[0] * 0.2 / 0.012,
                                         rel=1e-9)


def test_an_inlet_that_starts_off_delivers_nothing_until_switched_on():
    scene = STRIP.model_copy(update={"inlet": STRIP.inlet.model_copy(update={"on_at_start": False}),
                                     "inlet_schedule": []})
    solver = make_solver("dem", scene, PAPER_MATERIAL)
    solver.step(0.02)
    assert solver.diagnostics()["n_inserted"] == 0
    solver.step(0.02, inlet=True)
    assert solver.diagnostics()["n_entered"] > 0


def test_refuses_configurations_beyond_max_particles():
    with pytest.raises(ValueError, match="max_particles"):
        make_solver("dem", "paper-2022", {"particle_scale": 1.0, "stiffness_scale": 1.0})


def test_time_step_beyond_the_stability_limit_is_an_error():
    with pytest.raises(ValidationError, match="dt_fraction"):
        DEMConfig(dt_fraction=0.6)
    with pytest.raises(StabilityLimitError, match="Rayleigh"):
        ParticleSystem([[0, 0, 0]], [5e-4], Material(), dt=1e-4)


def test_too_soft_contacts_raise_with_time_and_place():
    soft = Material(youngs_modulus=1e4)
    system = ParticleSystem([[-6e-4, 0, 0], [6e-4, 0, 0]], [5e-4, 5e-4], soft,
                            velocities=[[1.0, 0, 0], [-1.0, 0, 0]])
    with pytest.raises(SolverDivergedError, match=r"max_overlap_fraction.*t=.*particle id"):
        system.advance(2e-3)


def test_a_step_that_would_tunnel_through_contacts_raises():
    softer = Material(youngs_modulus=1e3)
    system = ParticleSystem([[-6e-4, 0, 0], [6e-4, 0, 0]], [5e-4, 5e-4], softer,
                            velocities=[[5.0, 0, 0], [-5.0, 0, 0]])
    with pytest.raises(SolverDivergedError, match="lower dt_fraction"):
        system.advance(1e-3)


def test_still_air_drag_gives_the_schiller_naumann_terminal_velocity():
    from scipy.optimize import brentq

    material = Material()
    r, rho_air, mu_air = 5e-4, 1.204, 1.81e-5
    mass = material.density * 4 / 3 * math.pi * r**3
    system = ParticleSystem([[0, 0, 0]], [r], material, gravity=(0, 0, -9.8),
                            drag=(rho_air, mu_air), dt_fraction=0.5)
    system.advance(3.0)

    def excess(v):
        re = rho_air * v * 2 * r / mu_air
        return 3 * math.pi * mu_air * 2 * r * v * (1 + 0.15 * re**0.687) - mass * 9.8

    v_terminal = brentq(excess, 1e-3, 50.0)
    assert -system.velocities[0, 2] == pytest.approx(v_terminal, rel=0.01)


def test_size_dispersity_inserts_parcels_across_the_diameter_range():
    scene = STRIP.model_copy(update={"material": Material(size_dispersity=0.2)})
    solver = make_solver("dem", scene, PAPER_MATERIAL)
    solver.step(0.03)
    d = 2 * solver.system.radii / solver.parcel_diameter
    assert d.min() >= 0.8 and d.max() <= 1.2
    assert d.max() - d.min() > 0.3
    assert solver.describe()["inlet_mass_flow_kg_s"] == pytest.approx(scene.mass_flow_rate(),
                                                                      rel=1e-9)


def test_a_jam_backing_up_into_the_inlet_chokes_it_without_blowing_up():
    """A cylinder 6 mm downstream of x_min: the jam reaches the inlet zone, whose particles
    are released on touch instead of ramming it; the counts stay exact."""
    scene = OBSTACLE.model_copy(update={
        "obstacles": [Obstacle(center=(0.011, 0.015), diameter=0.01)], "t_end": 0.1})
    solver = make_solver("dem", scene, PAPER_MATERIAL)
    solver.step(0.1)
    d = solver.diagnostics()
    assert d["n_particles"] == d["n_entered"] - d["n_left"]
    assert d["n_simulated"] == d["n_inserted"] - d["n_removed"]
    assert d["mass_out"] < 0.9 * scene.mass_flow_rate() * 0.1


def test_bulk_solid_fraction_turns_the_free_surface_into_h_over_the_dense_flow():
    """phi_b = sum V / sum (A h_fs) over dense columns, so there sum h == phi_b sum h_fs
    exactly (on a scene without obstacle cells, whose particles count in phi_b but are masked)."""
    from solvers.dem.coarse_grain import DENSE_DEPTH

    solver = make_solver("dem", STRIP, PAPER_MATERIAL)
    obs = solver.step(0.04)
    phi_b = solver.diagnostics()["solid_fraction"]
    dense = obs.surface_height >= DENSE_DEPTH * solver.parcel_diameter
    assert dense.sum() >= 3
    assert 0.0 < phi_b < 0.75
    assert obs.h[dense].sum() == pytest.approx(phi_b * obs.surface_height[dense].sum(), rel=1e-9)
