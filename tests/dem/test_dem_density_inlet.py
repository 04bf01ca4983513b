"""The density convention (``docs/density.md``), the settled inlet and the parcel plan.

Tiny chutes (a few hundred 2 mm parcels at the full Table I stiffness); the flow-along-the-
chute measurements are benchmarks (``benchmarks/dem_inlet.py``, ``dem_density.py``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from solvers import InletSwitch, Scene, estimate_cost, make_solver
from solvers.dem import DEMConfig
from solvers.dem.inlet import InletStream
from solvers.dem.parcels import ParcelPlan
from solvers.lammps.solver import model_for
from solvers.scene import Chute, Inlet, Material, MaterialBlock

PAPER_MATERIAL = {"particle_scale": 2.0, "stiffness_scale": 1.0, "threads": 1}
LONG = Scene(
    name="dem-test-density",
    chute=Chute(x_min=0.0, x_max=0.5, y_min=0.0, y_max=0.04, lateral="wall"),
    inlet=Inlet(h0=0.004, u0=1.0),
    inlet_schedule=[InletSwitch(t=0.05, on=False)],
    t_end=0.1, output_interval=0.01, obs_dx=0.004,
)
BULK = LONG.model_copy(update={"material": Material(solid_fraction=0.5)})


def test_the_spheres_carry_rho_s_unless_a_solid_fraction_makes_it_a_bulk_density():
    assert Material().particle_density == Material().density == 811.54
    assert Material(solid_fraction=0.46).particle_density == pytest.approx(811.54 / 0.46,
                                                                          rel=1e-15)
    with pytest.raises(ValidationError, match="solid_fraction"):
        Material(solid_fraction=0.8)


def test_the_bulk_convention_keeps_the_mass_flow_and_carries_it_on_phi_times_the_parcels():
    config = DEMConfig(**PAPER_MATERIAL)
    solid, bulk = ParcelPlan.of(LONG, config), ParcelPlan.of(BULK, config)
    # the half domain (LONG is mirror-symmetric) carries half the scene's mass flow
    assert bulk.mass_flow == solid.mass_flow == pytest.approx(0.5 * LONG.mass_flow_rate(),
                                                              rel=1e-15)
    assert bulk.density == pytest.approx(2.0 * solid.density, rel=1e-15)
    assert bulk.expected_parcels == pytest.approx(0.5 * solid.expected_parcels, rel=1e-12)


def test_a_bulk_dem_run_delivers_the_scene_mass_flow_and_reads_h_as_mass_over_rho_s():
    solver = make_solver("dem", BULK, PAPER_MATERIAL)
    solver.reset(seed=2)
    obs = solver.step(0.04)
    sys_, stream = solver.system, solver.inlet_stream
    volume = math.pi / 6.0 * (2.0 * sys_.radii) ** 3
    assert np.allclose(sys_.mass[: sys_.n], 2.0 * 811.54 * volume, rtol=1e-12)
    n_row, a = len(stream.row_y), stream.spacing
    owed_rows = sys_._layer_phase / a * stream.layer_fill * n_row
    owed = stream.mean_mass * (owed_rows + sys_._layer_acc).sum()
    assert sys_.counts()["n_removed"] == 0
    inserted = sys_.mass[: sys_.n].sum()  # of the simulated half, as stream.mass_flow
    assert 2.0 * stream.mass_flow == pytest.approx(BULK.mass_flow_rate(), rel=1e-12)
    assert inserted + owed == pytest.approx(stream.mass_flow * solver.t, rel=1e-9)
    cell = BULK.obs_dx**2
    d = solver.diagnostics()
    assert (obs.h.sum() * cell * 811.54) == pytest.approx(d["mass"], rel=1e-6)
    # h is the depth at phi = 0.5: twice the solid volume per area
    assert (obs.h.sum() * cell) == pytest.approx(2.0 * d["mass"] / solver.parcel_density,
                                                 rel=1e-6)


def _zone_solid_fraction(config: dict) -> tuple[float, InletStream]:
    """Solid volume of the kinematic inlet zone's full layers over their volume."""
    solver = make_solver("dem", LONG, {**PAPER_MATERIAL, **config})
    solver.reset(seed=0)
    solver.step(0.02)
    sys_, s = solver.system, solver.inlet_stream
    full = len(s.layer_u) - 1
    pos, r = sys_.positions, sys_.radii
    zone = (~sys_.free & (pos[:, 0] >= s.x_spawn) & (pos[:, 0] < s.x_release)
            & (pos[:, 2] < full * s.spacing))
    solid = (4.0 / 3.0 * math.pi * r[zone] ** 3).sum()
    box = (s.x_release - s.x_spawn) * (s.y_span[1] - s.y_span[0]) * full * s.spacing
    return solid / box, s


def test_the_settled_inlet_enters_at_its_solid_fraction_and_the_loose_one_at_a_third():
    settled, stream = _zone_solid_fraction({"inlet_solid_fraction": 0.46})
    loose, old = _zone_solid_fraction({})
    assert stream.entry_solid_fraction == pytest.approx(0.46, rel=1e-12)
    assert stream.mass_flow == pytest.approx(stream.target_mass_flow, rel=1e-12)
    assert settled == pytest.approx(0.46, rel=0.08)
    assert loose == pytest.approx(old.entry_solid_fraction, rel=0.08)
    assert old.entry_solid_fraction == pytest.approx(0.31, abs=0.02)
    for s in (stream, old):  # h0 of solid-equivalent depth at phi, up to one layer more
        assert s.h0 / s.entry_solid_fraction <= s.depth < s.h0 / s.entry_solid_fraction + s.spacing


def test_the_settled_inlet_refuses_a_fraction_its_rows_cannot_hold():
    with pytest.raises(ValueError, match=r"inlet_solid_fraction=0.5 .* at most 0\.4"):
        make_solver("dem", LONG, {**PAPER_MATERIAL, "inlet_solid_fraction": 0.5})
    with pytest.raises(ValidationError, match="inlet_solid_fraction"):
        DEMConfig(inlet_solid_fraction=0.6)


@pytest.mark.parametrize("scene", [LONG, BULK])
def test_solver_cost_and_lammps_model_read_one_parcel_plan(scene):
    solver = make_solver("dem", scene, PAPER_MATERIAL)
    plan = solver.plan
    assert solver.parcel_diameter == plan.diameter == 0.002
    assert solver.parcel_material.density == plan.density == scene.material.particle_density
    assert estimate_cost("dem", scene, PAPER_MATERIAL).particles == plan.expected_rows
    assert solver.expected_particles == math.ceil(plan.expected_parcels)
    model = model_for(solver, 0.01, 1)
    assert model.x_release == solver.inlet_stream.x_release
    assert list(model.walls) == solver.walls()  # base and the wall side (half domain)
    assert len(model.walls) == 2
    assert model.material.density == plan.density


def test_set_clock_follows_the_inlet_schedule():
    solver = make_solver("dem", LONG, PAPER_MATERIAL)
    solver.set_clock(0.06)
    assert solver.t == 0.06 and not solver.inlet_on
    solver.set_clock(0.01)
    assert solver.inlet_on


def test_initial_blocks_hold_the_bulk_mass_on_phi_times_the_parcels():
    """A block of bulk depth h holds rho_s h area in both readings (as the continuum), on
    phi times as many parcels in the bulk one."""
    block = MaterialBlock(x_range=(0.01, 0.05), h=0.004, u=0.5)
    solid = LONG.model_copy(update={"initial": [block], "inlet": Inlet(h0=0.004, u0=1.0,
                                                                        on_at_start=False)})
    bulk = solid.model_copy(update={"material": Material(solid_fraction=0.5)})
    expected = 811.54 * 0.004 * 0.04 * LONG.chute.width
    runs = [make_solver("dem", s, PAPER_MATERIAL) for s in (solid, bulk)]
    for dem in runs:
        parcel = dem.system.mass.max() * 2.0  # the half domain's parcels stand for two
        assert dem.diagnostics()["mass"] == pytest.approx(expected, abs=parcel)
    n_solid, n_bulk = (d.diagnostics()["n_particles"] for d in runs)
    assert n_bulk == pytest.approx(0.5 * n_solid, rel=0.02)
