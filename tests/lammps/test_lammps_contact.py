"""Single contacts through the lammps kind's translation agree with granflow's DEM.

Each impact runs twice at the same time step: in granflow's ParticleSystem and in LAMMPS
with the model the lammps kind writes (:class:`solvers.lammps.translate.LammpsModel`).
Normal restitution and contact time must agree within 1 % (the issue's tolerance); head-on
the translation is term by term and the trajectories agree to 1e-9 m. The tangential
rebound and spin of oblique impacts differ by up to 3 %, two model differences LAMMPS's
granular package cannot be told away: its rolling resistance acts on the relative rotation
omega_i - omega_j (granflow's, the paper's Eq. B8, on each particle's own omega, so two
spheres spinning alike resist in granflow and not in LAMMPS), and its lever arm of a wall
contact is R or R - delta/2 by version (granflow: R - delta, the wall surface). Those tests
bound the difference at 4 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.dem import ParticleSystem, PlaneWall
from solvers.lammps.config import LammpsConfig
from solvers.lammps.system import LammpsSystem
from solvers.lammps.translate import LammpsModel, lammps_restitution
from solvers.scene import Material

TABLE_I = Material()
R = 0.5 * TABLE_I.diameter
BOX = ((-0.01, 0.01), (-0.01, 0.01), (-0.001, 0.02))
STEPS = 700
DT_FRACTION = 0.01


def _granflow(pos, vel, omg, walls):
    system = ParticleSystem(pos, [R] * len(pos), TABLE_I, velocities=vel, angular_velocities=omg,
                            walls=walls, dt_fraction=DT_FRACTION)
    rows = []
    for _ in range(STEPS):
        system.advance(system.dt)
        order = np.argsort(system.ids)
        rows.append(np.concatenate([system.positions[order].ravel(),
                                    system.velocities[order].ravel(),
                                    system.angular_velocities[order].ravel()]))
    return system.dt, np.array(rows)


def _lammps(pos, vel, omg, walls, dt):
    model = LammpsModel(material=TABLE_I, walls=walls, gravity=(0.0, 0.0, 0.0), box=BOX,
                        periodic_y=False, x_release=None)
    system = LammpsSystem(model, dt, LammpsConfig().launch_command())
    try:
        n = len(pos)
        system.add(np.arange(1, n + 1), np.array(pos, float), np.array(vel, float),
                   np.array(omg, float), np.full(n, R))
        names = [f"{q}[{i}]" for i in range(1, n + 1) for q in ("x", "y", "z")]
        names += [f"{q}[{i}]" for i in range(1, n + 1) for q in ("vx", "vy", "vz")]
        rows = system.trace(STEPS, names)
        spin = system.gather(0.0)["omg"].ravel()  # LAMMPS variables cannot read omega by id
        return np.column_stack([rows, np.zeros((STEPS, len(spin)))]) + np.concatenate(
            [np.zeros(rows.shape[1]), spin])
    finally:
        system.close()


def _contact_time(gap, dt):
    """Duration of gap < 0, s, with the crossings interpolated linearly."""
    inside = np.nonzero(gap < 0)[0]
    a, b = inside[0], inside[-1]
    t_in = a - gap[a] / (gap[a] - gap[a - 1])
    t_out = b + gap[b] / (gap[b] - gap[b + 1])
    assert b + 1 < len(gap), "the contact did not end within the traced steps"
    return (t_out - t_in) * dt


def _rel(a, b):
    return abs(a - b) / abs(b)


def test_head_on_sphere_sphere_restitution_and_contact_time_match_granflow():
    pos = [[-R - 1e-6, 0, 0.01], [R + 1e-6, 0, 0.01]]
    vel = [[0.5, 0, 0], [-0.5, 0, 0]]
    omg = np.zeros((2, 3))
    dt, g = _granflow(pos, vel, omg, [])
    lam = _lammps(pos, vel, omg, [], dt)
    e_g, e_l = g[-1, 9] - g[-1, 6], lam[-1, 9] - lam[-1, 6]
    t_g = _contact_time(g[:, 3] - g[:, 0] - 2 * R, dt)
    t_l = _contact_time(lam[:, 3] - lam[:, 0] - 2 * R, dt)
    assert e_g == pytest.approx(0.55, rel=2e-3)  # granflow's own calibration at this dt
    assert _rel(e_l, e_g) < 0.01 and _rel(t_l, t_g) < 0.01
    assert t_g == pytest.approx(9.222e-5, rel=0.01)  # the Hertz contact time at 1 m/s
    np.testing.assert_allclose(lam[:, :12], g[:, :12], rtol=0, atol=1e-9)


def test_lammps_restitution_without_the_mapping_would_miss():
    """The e handed to LAMMPS differs from the scene's (see solvers.lammps.translate)."""
    assert lammps_restitution(0.55) == pytest.approx(0.4996, abs=2e-4)
    assert lammps_restitution(1.0) == 1.0


@pytest.mark.parametrize("spin", [0.0, -300.0])
def test_oblique_sphere_wall_impact_matches_granflow(spin):
    """45 degree impact on the frictional base (mu_w, rolling friction), with and without spin."""
    pos = [[0.0, 0.0, R + 1e-6]]
    vel = [[0.7, 0.0, -0.7]]
    omg = [[0.0, spin, 0.0]]
    walls = [PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))]
    dt, g = _granflow(pos, vel, omg, walls)
    lam = _lammps(pos, vel, omg, walls, dt)
    assert _rel(lam[-1, 5], g[-1, 5]) < 0.01  # normal restitution
    assert _rel(_contact_time(lam[:, 2] - R, dt), _contact_time(g[:, 2] - R, dt)) < 0.01
    assert g[-1, 5] / 0.7 == pytest.approx(0.55, rel=0.02)
    for col in (3, 7):  # tangential rebound vx and spin omega_y: within the known 4 %
        assert _rel(lam[-1, col], g[-1, col]) < 0.04


def test_oblique_sphere_sphere_impact_with_friction_and_rolling_matches_granflow():
    off = 0.6 * R
    pos = [[-math.sqrt((2 * R + 2e-6) ** 2 - off**2) / 2, -off / 2, 0.01],
           [math.sqrt((2 * R + 2e-6) ** 2 - off**2) / 2, off / 2, 0.01]]
    vel = [[0.5, 0.1, 0], [-0.5, -0.1, 0]]
    omg = [[0, 0, 200.0], [0, 0, -50.0]]
    dt, g = _granflow(pos, vel, omg, [])
    lam = _lammps(pos, vel, omg, [], dt)
    d = np.array(pos[1][:2]) - np.array(pos[0][:2])
    normal = d / np.linalg.norm(d)
    rel_g, rel_l = g[-1, 9:11] - g[-1, 6:8], lam[-1, 9:11] - lam[-1, 6:8]
    assert _rel(rel_l @ normal, rel_g @ normal) < 0.01  # normal restitution
    gap_g = np.linalg.norm(g[:, 3:5] - g[:, 0:2], axis=1) - 2 * R
    gap_l = np.linalg.norm(lam[:, 3:5] - lam[:, 0:2], axis=1) - 2 * R
    assert _rel(_contact_time(gap_l, dt), _contact_time(gap_g, dt)) < 0.01
    for col in (6, 7, 14):  # vx, vy and the fast sphere's spin: within the known 4 %
        assert _rel(lam[-1, col], g[-1, col]) < 0.04
