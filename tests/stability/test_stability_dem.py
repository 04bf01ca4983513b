"""The DEM at the edges of what it accepts (issue 6): hard impacts, the largest time
step, dense packs at rest, particles wedged between a cylinder and a side wall.

The paper's Table I material (1 mm spheres, E = 5.17 MPa, e = 0.55) unless a case says
otherwise; the checks are physical: restitution within its bounds, no energy gained by
a pack at rest, no particle through a wall, or a clear error naming time and place.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import Chute, Inlet, Obstacle, Scene, SolverDivergedError, make_solver
from solvers.dem import CylinderWall, ParticleSystem, PlaneWall
from solvers.dem.config import DT_STABILITY_FRACTION
from solvers.scene import Material

TABLE_I = Material()
R = 0.5 * TABLE_I.diameter
G = 9.80


def hertz_energy(system: ParticleSystem) -> float:
    """Elastic energy stored in the particle-particle overlaps, J: (8/15) E* sqrt(R*) delta^2.5."""
    m = system.material
    e_star = m.youngs_modulus / (2.0 * (1.0 - m.poisson_ratio**2))
    pos, rad = system.positions, system.radii
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    overlap = rad[:, None] + rad[None, :] - d
    np.fill_diagonal(overlap, 0.0)
    i, j = np.nonzero(np.triu(overlap > 0.0))
    r_star = rad[i] * rad[j] / (rad[i] + rad[j])
    return float((8.0 / 15.0 * e_star * np.sqrt(r_star) * overlap[i, j] ** 2.5).sum())


@pytest.mark.parametrize("speed", [1.0, 5.0, 10.0])
@pytest.mark.parametrize("wall", ["plane", "cylinder"])
def test_impacts_up_to_10_m_per_s_rebound_with_the_material_restitution(speed, wall):
    """Normal impact on the base or on a 28 mm cylinder: e stays at 0.55 (the damping is
    calibrated on the Hertz law, so e does not depend on speed) and the overlap stays
    below half a radius even at 10 m/s with the paper's stiffness."""
    if wall == "plane":
        walls, start, velocity = [PlaneWall((0, 0, 0), (0, 0, 1))], [0, 0, R + 1e-6], [0, 0, -speed]
    else:
        walls = [CylinderWall((0.0, 0.0), 0.014)]
        start, velocity = [-0.014 - R - 1e-6, 0, 0], [speed, 0, 0]
    system = ParticleSystem([start], [R], TABLE_I, velocities=[velocity], walls=walls)
    axis = 2 if wall == "plane" else 0
    system.advance(20 * system.rayleigh_time)  # contact lasts about 3-5 Rayleigh times
    out = system.velocities[0]
    assert np.isfinite(out).all()
    e = abs(out[axis]) / speed
    assert e == pytest.approx(TABLE_I.restitution, abs=0.03)
    assert np.sign(out[axis]) == -np.sign(velocity[axis])


def test_a_10_m_per_s_impact_on_too_soft_contacts_is_a_clear_error():
    """The DEM default reduction (stiffness_scale 0.1) cannot take a 10 m/s impact: the
    overlap reaches about one radius, and the run stops naming time, particle and remedy."""
    soft = TABLE_I.model_copy(update={"youngs_modulus": 0.1 * TABLE_I.youngs_modulus})
    system = ParticleSystem([[0, 0, R + 1e-6]], [R], soft, velocities=[[0, 0, -10.0]],
                            walls=[PlaneWall((0, 0, 0), (0, 0, 1))])
    with pytest.raises(SolverDivergedError, match=r"max_overlap_fraction.*raise stiffness_scale.*t=.*particle id"):
        system.advance(20 * system.rayleigh_time)


def test_a_10_m_per_s_stream_on_a_cylinder_through_the_scene_solver():
    """Parcels at 10 m/s onto a cylinder: with the paper's stiffness the run stays sane;
    the default softened contacts stop with the documented error instead of tunnelling."""
    scene = Scene(chute=Chute(x_min=0.150, x_max=0.230, y_min=0.0, y_max=0.040),
                  obstacles=[Obstacle(center=(0.190, 0.020), diameter=0.014)],
                  inlet=Inlet(h0=0.006, u0=10.0), t_end=0.02, obs_dx=0.004)
    stiff = make_solver("dem", scene, {"stiffness_scale": 1.0, "fidelity": "full"})
    stiff.step(0.02)
    d = stiff.diagnostics()
    assert d["n_particles"] > 0 and np.isfinite(stiff.observe().h).all()
    assert abs(d["mass_balance"]) <= 1e-9 * d["mass_in"]
    speeds = np.linalg.norm(stiff.particle_positions()["velocities"], axis=1)
    assert speeds.max() < 10.0 + G * 0.02 + 1.0, "no particle gains energy in the impact"
    soft = make_solver("dem", scene, {"fidelity": "full"})
    with pytest.raises(SolverDivergedError, match="stiffness_scale"):
        soft.step(0.02)


def _cubic_pack(n_side: int, spacing: float) -> np.ndarray:
    k = np.arange(n_side)
    grid = np.stack(np.meshgrid(k, k, k, indexing="ij"), axis=-1).reshape(-1, 3)
    return (grid + 0.5) * spacing


def _box_walls(size: float) -> list[PlaneWall]:
    return [PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((0, 0, 0), (1, 0, 0)),
            PlaneWall((size, 0, 0), (-1, 0, 0)), PlaneWall((0, 0, 0), (0, 1, 0)),
            PlaneWall((0, size, 0), (0, -1, 0))]


def test_a_dense_pack_at_rest_at_the_largest_step_gains_no_energy():
    """A 6 x 6 x 6 cubic pack touching its neighbours, in a box under gravity, stepped at
    the largest allowed dt (0.5 Rayleigh times): it settles by a tiny compression and
    never holds more kinetic energy than the potential energy that settling releases."""
    n_side, spacing = 6, 2 * R
    pos = _cubic_pack(n_side, spacing)
    system = ParticleSystem(pos, np.full(len(pos), R), TABLE_I, walls=_box_walls(n_side * spacing),
                            gravity=(0, 0, -G), dt_fraction=DT_STABILITY_FRACTION)
    mass = system.masses_kg
    peak = 0.0
    for _ in range(40):
        system.advance(0.0025)
        peak = max(peak, system.kinetic_energy())
    p = system.positions[np.argsort(system.ids)]  # arrays are re-sorted by cell as it runs
    z0 = pos[:, 2]
    released = float((mass * G * (z0 - p[:, 2])).sum())
    assert np.isfinite(p).all()
    assert 0.0 < released and peak <= released, (peak, released)
    assert np.abs(p - pos).max() < 0.2 * R, "the pack must not rearrange or explode"
    assert system.kinetic_energy() < 0.05 * peak, "contact damping dissipates the settling"


def test_a_compressed_pack_releases_at_most_its_stored_elastic_energy():
    """A pack overlapping by 2 % of a diameter, no gravity, in a box that fits it loosely:
    its kinetic energy never exceeds the Hertz energy it started with, and damping eats it."""
    n_side, spacing = 5, 2 * R * 0.98
    pos = _cubic_pack(n_side, spacing) + R * 0.02
    system = ParticleSystem(pos, np.full(len(pos), R), TABLE_I,
                            walls=_box_walls(n_side * 2 * R * 1.2), dt_fraction=DT_STABILITY_FRACTION)
    stored = hertz_energy(system)
    assert stored > 0.0
    peak = 0.0
    for _ in range(40):
        system.advance(10 * system.rayleigh_time)
        peak = max(peak, system.kinetic_energy())
    assert np.isfinite(system.positions).all()
    assert peak <= stored
    assert system.kinetic_energy() + hertz_energy(system) < 0.5 * stored


def test_particles_wedged_between_a_cylinder_and_a_side_wall():
    """Spheres driven by the 40 degree slope into a gap of 0.8 d between a cylinder and a
    side wall jam there: no particle goes through the wall or into the cylinder, nothing
    gains speed beyond free sliding, and the run stays finite."""
    zeta = math.radians(40.0)
    rc, gap = 0.005, 0.8 * 2 * R
    centre = (0.0, gap + rc)
    walls = [PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((0, 0, 0), (0, 1, 0)),
             CylinderWall(centre, rc)]
    k = np.arange(30)
    pos = np.stack([-0.006 - 2.05 * R * (k // 3), R * 1.01 + 2.05 * R * (k % 3), np.full(30, R)], axis=1)
    pos[:, 2] += 1e-6
    system = ParticleSystem(pos, np.full(len(pos), R), TABLE_I, walls=walls,
                            gravity=(G * math.sin(zeta), 0.0, -G * math.cos(zeta)))
    t = 0.3
    system.advance(t)
    p, v = system.positions, system.velocities
    assert np.isfinite(p).all() and np.isfinite(v).all()
    assert (p[:, 1] > 0.5 * R).all() and (p[:, 2] > 0.5 * R).all(), "no particle through a wall"
    to_axis = np.hypot(p[:, 0] - centre[0], p[:, 1] - centre[1])
    assert (to_axis > rc + 0.5 * R).all(), "no particle inside the cylinder"
    assert np.linalg.norm(v, axis=1).max() < G * math.sin(zeta) * t, "no energy from the wedge"
    jammed = (np.abs(p[:, 0]) < rc) & (p[:, 1] < gap + R)
    assert not jammed.all(), "only the leading spheres reach the gap"
