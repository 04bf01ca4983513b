"""The continuum solver at the edges of the parameter space (issue 6).

Every case runs a small scene on a coarse grid for a short time and checks the
invariants that must hold whatever the input: finite fields, h >= 0, solid cells
empty, the mass balance closed to round-off (relative to the mass that came in or
was there), and a physically sane result: a block on a plane gains momentum at
g (sin zeta - mu cos zeta) while all of it slides, and stops below the friction angle.
Out-of-range input is refused with a message naming the field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from solvers import (
    Chute,
    CoulombFriction,
    Inlet,
    InletSwitch,
    MaterialBlock,
    MuIbFriction,
    Obstacle,
    Scene,
    make_solver,
)
from solvers.diagnostics import VACUUM_THICKNESS

G = 9.80
SMALL_CHUTE = Chute(x_min=0.150, x_max=0.270, y_min=0.0, y_max=0.060)
"""120 x 60 mm: room for a shock in front of a 14 mm cylinder."""
CYLINDER = Obstacle(center=(0.210, 0.030), diameter=0.014)


NUMERICS = {"kp-rk2": {"scheme": "kp-rk2"},
            "muscl-hancock": {"scheme": "muscl-hancock", "obstacles": "staircase"},
            "cut-cell": {"scheme": "muscl-hancock", "obstacles": "cut-cell"}}
"""The continuum discretisations under test: both schemes, and cut-cell obstacles."""


@pytest.fixture(params=list(NUMERICS))
def scheme(request) -> dict:
    """The continuum config entries of the discretisation under test."""
    return NUMERICS[request.param]


def small_scene(**update) -> Scene:
    """The paper's physics on a 120 x 60 mm chute with a 14 mm cylinder (obs grid 4 mm)."""
    base = Scene(name="stability", chute=SMALL_CHUTE, obstacles=[CYLINDER], t_end=0.2,
                 output_interval=0.01, obs_dx=0.004)
    return base.model_copy(update=update)


def check_invariants(solver) -> dict[str, float]:
    """Finite, non-negative, empty obstacles, closed mass balance; returns the diagnostics."""
    obs = solver.observe()
    for name in ("h", "u", "v"):
        field = getattr(obs, name)
        assert np.isfinite(field).all(), f"{name} has non-finite values at t={obs.t}"
    assert (obs.h >= 0.0).all()
    assert not obs.h[obs.solid].any() and not obs.u[obs.solid].any()
    assert math.isfinite(obs.V_pa) and obs.V_pa >= 0.0
    d = solver.diagnostics()
    scale = d["mass_in"] + solver._mass0
    assert scale > 0.0
    assert abs(d["mass_balance"]) <= 1e-9 * scale, d
    assert d["mass"] >= 0.0 and d["mass_out"] >= -1e-12 * scale
    return d


def mean_velocity(solver) -> float:
    """Mass-weighted downslope velocity of the material in the domain, m/s."""
    obs = solver.observe()
    return float((obs.h * obs.u).sum() / obs.h.sum())


def sliding_block(zeta_deg: float, delta_deg: float, u: float, length: float = 0.30) -> Scene:
    """A 10 mm thick block, 20 mm long, across the whole width of a 1D chute ``length`` m long, no inlet."""
    chute = Chute(inclination_deg=zeta_deg, x_min=0.0, x_max=length, y_min=0.0, y_max=0.02)
    return Scene(chute=chute, inlet=Inlet(on_at_start=False),
                 initial=[MaterialBlock(x_range=(0.05, 0.07), h=0.010, u=u)],
                 friction=CoulombFriction(delta_deg=delta_deg), t_end=1.0, obs_dx=0.002)


@pytest.mark.parametrize("zeta_deg, delta_deg", [(40, 0), (40, 18), (40, 40), (60, 18), (80, 18)])
def test_a_sliding_block_gains_momentum_at_the_coulomb_rate(zeta_deg, delta_deg, scheme):
    u0, t = 1.0, 0.04
    solver = make_solver("continuum", sliding_block(zeta_deg, delta_deg, u0), {**scheme, "dx": 1e-3})
    solver.step(t)
    check_invariants(solver)
    zeta, mu = math.radians(zeta_deg), math.tan(math.radians(delta_deg))
    expected = u0 + G * (math.sin(zeta) - mu * math.cos(zeta)) * t
    # earth pressure only redistributes momentum; the dry threshold drops a little at the edges
    assert mean_velocity(solver) == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize("zeta_deg", [0, 10])
def test_below_the_friction_angle_the_flow_comes_to_complete_rest(zeta_deg, scheme):
    delta_deg, u0 = 18.0, 0.5
    # the thin front spreads at u + 2 sqrt(g h cos zeta) and decelerates at the friction
    # rate: it runs out about (u0 + 2c)^2 / (2 decel) = 0.44 m at 10 degrees
    solver = make_solver("continuum", sliding_block(zeta_deg, delta_deg, u0, length=0.8),
                         {**scheme, "dx": 2e-3})
    zeta, mu = math.radians(zeta_deg), math.tan(math.radians(delta_deg))
    decel = G * (mu * math.cos(zeta) - math.sin(zeta))
    solver.step(0.05)
    assert mean_velocity(solver) == pytest.approx(u0 - decel * 0.05, rel=0.03)
    solver.step(1.0)  # well past (u0 + 2c) / decel (0.35 s at 0 deg, 0.8 s at 10 deg)
    d = check_invariants(solver)
    obs = solver.observe()
    assert not obs.u.any() and not obs.v.any(), "material must be at rest below the friction angle"
    assert d["mass_out"] == 0.0 and d["mass"] == pytest.approx(solver._mass0, rel=1e-12)
    assert obs.V_pa == 0.0


def test_run_out_below_the_friction_angle_leaves_a_deposit_at_rest(scheme):
    chute = SMALL_CHUTE.model_copy(update={"inclination_deg": 10.0})
    scene = small_scene(chute=chute, inlet_schedule=[InletSwitch(t=0.1, on=False)], t_end=1.0)
    solver = make_solver("continuum", scene, {**scheme, "dx": 2e-3})
    solver.step(1.0)
    d = check_invariants(solver)
    assert d["mass_in"] == pytest.approx(scene.mass_flow_rate() * 0.1, rel=0.05)
    assert solver.diagnostics()["V_pa"] == 0.0
    # fed at 1.15 m/s and braked at 1.4 m/s^2 most material runs out of the 120 mm chute;
    # what the cylinder dams stays, at rest
    assert 0.0 < d["mass"] < d["mass_in"]
    assert d["h2"] > VACUUM_THICKNESS


@pytest.mark.parametrize("zeta_deg", [0, 10, 40, 60, 80])
def test_inlet_flow_around_a_cylinder_at_any_inclination(zeta_deg, scheme):
    chute = SMALL_CHUTE.model_copy(update={"inclination_deg": float(zeta_deg)})
    solver = make_solver("continuum", small_scene(chute=chute), {**scheme, "dx": 2e-3})
    solver.step(0.15)
    d = check_invariants(solver)
    assert d["mass"] > 0.0
    # the inlet delivers h0 u0 per unit width while supercritical, a little more at rest
    assert d["mass_in"] >= 0.95 * solver.scene.mass_flow_rate() * 0.15


@pytest.mark.parametrize("h0", [0.001, 0.015, 0.050])
@pytest.mark.parametrize("u0", [0.1, 1.1521, 5.0])
def test_inlet_thickness_and_speed_extremes(h0, u0, scheme):
    fr0 = u0 / math.sqrt(G * math.cos(math.radians(40)) * h0)
    solver = make_solver("continuum", small_scene(inlet=Inlet(h0=h0, u0=u0)), {**scheme, "dx": 2e-3})
    solver.step(0.1)
    d = check_invariants(solver)
    if fr0 > 1.0:  # supercritical inflow: the flux through the inlet is h0 u0 exactly
        assert d["mass_in"] == pytest.approx(solver.scene.mass_flow_rate() * 0.1, rel=0.01)
    obs = solver.observe()
    assert obs.u.max() < u0 + G * 0.1 + 2.0 * math.sqrt(G * h0), "no spurious acceleration"


@pytest.mark.parametrize("delta_deg", [0.0, 18.0, 40.0])
def test_basal_friction_from_zero_to_tan_40(delta_deg, scheme):
    solver = make_solver("continuum", small_scene(friction=CoulombFriction(delta_deg=delta_deg)),
                         {**scheme, "dx": 2e-3})
    solver.step(0.15)
    check_invariants(solver)


def test_finest_grid_spacing_on_a_small_chute(scheme):
    """dx = 0.25 mm: 160 x 80 cells around a 6 mm cylinder (a 6 mm inlet so the shock fits)."""
    chute = Chute(x_min=0.150, x_max=0.190, y_min=0.0, y_max=0.020)
    scene = small_scene(chute=chute, obstacles=[Obstacle(center=(0.170, 0.010), diameter=0.006)],
                        inlet=Inlet(h0=0.006, u0=1.1521), obs_dx=0.002)
    solver = make_solver("continuum", scene, {**scheme, "dx": 0.25e-3})
    solver.step(0.04)
    d = check_invariants(solver)
    assert d["front_x"] == pytest.approx(chute.x_max) and d["h2"] > 0.006


def test_coarsest_grid_spacing(scheme):
    """dx = 5 mm: the 14 mm cylinder is a few cells, the flow still dams in front of it."""
    solver = make_solver("continuum", small_scene(), {**scheme, "dx": 5e-3})
    solver.step(0.15)
    d = check_invariants(solver)
    assert d["front_x"] == pytest.approx(SMALL_CHUTE.x_max)


@pytest.mark.parametrize("obstacle", [
    Obstacle(center=(0.210, 0.007), diameter=0.014),   # touches the side wall y = 0
    Obstacle(center=(0.210, 0.003), diameter=0.014),   # cut by the side wall
    Obstacle(center=(0.157, 0.030), diameter=0.014),   # touches the inlet x = x_min
    Obstacle(center=(0.152, 0.030), diameter=0.014),   # stands in the inlet
], ids=["touching-side", "cut-by-side", "touching-inlet", "in-inlet"])
def test_obstacles_touching_a_side_or_the_inlet(obstacle, scheme):
    solver = make_solver("continuum", small_scene(obstacles=[obstacle]), {**scheme, "dx": 2e-3})
    solver.step(0.15)
    check_invariants(solver)


@pytest.mark.parametrize("gap", [0.5e-3, 1e-3, 3e-3], ids=["gap-0.5mm", "gap-1mm", "gap-3mm"])
def test_several_obstacles_with_narrow_gaps(gap, scheme):
    d = 0.014
    pitch = d + gap
    obstacles = [Obstacle(center=(0.200, 0.030 + k * pitch), diameter=d) for k in (-1, 0, 1)]
    obstacles.append(Obstacle(center=(0.200 + pitch, 0.030 + 0.5 * pitch), diameter=d))
    solver = make_solver("continuum", small_scene(obstacles=obstacles), {**scheme, "dx": 2e-3})
    solver.step(0.15)
    diag = check_invariants(solver)
    assert diag["h2"] > solver.scene.inlet.h0, "the row of cylinders dams the flow"


@pytest.mark.parametrize("ib1, ib2", [(0.6, 0.6), (1.0, 1.1)], ids=["step", "ramp"])
def test_mu_ib_with_a_step_change(ib1, ib2, scheme):
    friction = MuIbFriction(mu1=0.4877, mu2=0.0, I_b1=ib1, I_b2=ib2)
    solver = make_solver("continuum", small_scene(friction=friction), {**scheme, "dx": 2e-3})
    solver.step(0.15)
    check_invariants(solver)


@pytest.mark.parametrize("kind, config, field", [
    ("continuum", {"dx": 0.0}, "dx"),
    ("continuum", {"dx": 0.06}, "dx"),
    ("continuum", {"scheme": "kp-rk2", "cfl": 0.6}, "cfl"),
    ("continuum", {"cfl": 1.2}, "cfl"),
    ("continuum", {"scheme": "upwind"}, "scheme"),
    ("dem", {"dt_fraction": 0.51}, "dt_fraction"),
    ("dem", {"particle_scale": 0.5}, "particle_scale"),
])
def test_numerical_settings_out_of_range_are_refused_by_name(kind, config, field):
    with pytest.raises(ValidationError, match=field):
        make_solver(kind, small_scene(), config)


@pytest.mark.parametrize("update, field", [
    ({"chute": {"inclination_deg": 90.0}}, "inclination_deg"),
    ({"inlet": {"h0": 0.0}}, "h0"),
    ({"inlet": {"u0": 60.0}}, "u0"),
    ({"friction": {"law": "coulomb", "delta_deg": 90.0}}, "delta_deg"),
    ({"friction": {"law": "mu_ib", "I_b1": 0.6, "I_b2": 0.5}}, "I_b2"),
])
def test_scene_out_of_range_is_refused_by_name(update, field):
    data = small_scene().model_dump()
    for key, value in update.items():
        data[key] = value if key == "friction" else {**data[key], **value}
    with pytest.raises(ValidationError, match=field):
        Scene.model_validate(data)
