"""Single contacts through the lammps kind's translation against granflow's DEM.

Each impact runs at the same time step in granflow's ParticleSystem, in LAMMPS with the
model the lammps kind writes (:class:`solvers.lammps.translate.LammpsModel`), and in
:func:`_reference`: granflow's contact law (:func:`solvers.dem.contact.contact_force`) for
one contact, stepped in Python by the same velocity Verlet, with the choices LAMMPS makes
differently (:data:`solvers.lammps.translate.MODEL_DIFFERENCES`) as switches. With granflow's
choices it reproduces the ParticleSystem to round-off; with LAMMPS's it predicts LAMMPS to
1e-9. So every difference between the kinds is computed from the named model differences:
normal restitution and contact time agree within 1 % (to 1e-5 in fact); head-on the
trajectories agree to 1e-9 m; oblique impacts differ in their tangential rebound and spin
by the predicted lever-arm (delta / R) and slip-rule effects, and with rolling friction on
also by the rolling model's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.dem import ParticleSystem, PlaneWall
from solvers.dem.contact import contact_force, damping_coefficient, effective_moduli
from solvers.dem.kernels import _rolling
from solvers.lammps.config import LammpsConfig
from solvers.lammps.system import LammpsSystem
from solvers.lammps.translate import MODEL_DIFFERENCES, LammpsModel, lammps_restitution, rolling_spring
from solvers.scene import Material

TABLE_I = Material()
NO_ROLLING = TABLE_I.model_copy(update={"rolling_friction": 0.0})
R = 0.5 * TABLE_I.diameter
BOX = ((-0.01, 0.01), (-0.01, 0.01), (-0.001, 0.02))
STEPS = 700
DT_FRACTION = 0.01
BASE = PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))


def _granflow(pos, vel, omg, walls, material):
    system = ParticleSystem(pos, [R] * len(pos), material, velocities=vel,
                            angular_velocities=omg, walls=walls, dt_fraction=DT_FRACTION)
    rows = []
    for _ in range(STEPS):
        system.advance(system.dt)
        order = np.argsort(system.ids)
        rows.append(np.concatenate([system.positions[order].ravel(),
                                    system.velocities[order].ravel(),
                                    system.angular_velocities[order].ravel()]))
    return system.dt, np.array(rows)


def _lammps(pos, vel, omg, walls, dt, material):
    """Rows as :func:`_granflow`; the spins, which LAMMPS variables cannot read by id, only
    in the last row (the others hold the initial spins)."""
    model = LammpsModel(material=material, walls=walls, gravity=(0.0, 0.0, 0.0), box=BOX,
                        periodic_y=False, x_release=None)
    system = LammpsSystem(model, dt, LammpsConfig().launch_command())
    try:
        n = len(pos)
        system.add(np.arange(1, n + 1), np.array(pos, float), np.array(vel, float),
                   np.array(omg, float), np.full(n, R))
        names = [f"{q}[{i}]" for i in range(1, n + 1) for q in ("x", "y", "z")]
        names += [f"{q}[{i}]" for i in range(1, n + 1) for q in ("vx", "vy", "vz")]
        rows = system.trace(STEPS, names)
        spins = np.tile(np.ravel(omg), (STEPS, 1))
        spins[-1] = system.gather(0.0)["omg"].ravel()
        return np.column_stack([rows, spins])
    finally:
        system.close()


def _reference(pos, vel, omg, wall, dt, material, lammps=frozenset()):
    """One contact (a sphere on the base plane z = 0 if ``wall``, else spheres 0 and 1) with
    granflow's contact law, stepped like the DEM (half kick, drift, forces, half kick); rows
    as :func:`_granflow`. ``lammps`` names the MODEL_DIFFERENCES taken as LAMMPS has them:
    the lever arm R at walls and in the contact-point velocity, the slip rule, the rolling
    spring-dashpot-slider with the lammps kind's k_r, gamma_r and torque limit."""
    unknown = set(lammps) - set(MODEL_DIFFERENCES)
    assert not unknown, unknown
    pos, vel, omg = (np.array(a, float).reshape(-1, 3) for a in (pos, vel, omg))
    bodies = [0] if wall else [0, 1]
    mass = material.density * 4.0 / 3.0 * math.pi * R**3
    inv_inertia = np.full(len(pos), 1.0 / (0.4 * mass * R * R))
    e_star, g_star = effective_moduli(material.youngs_modulus, material.poisson_ratio)
    c = damping_coefficient(material.restitution)
    r_star, m_star = (R, mass) if wall else (0.5 * R, 0.5 * mass)
    mu = material.friction_wall if wall else material.friction_pp
    k_r, gamma_r = rolling_spring(material, R)
    limit_r = material.rolling_friction * R / r_star  # the lammps kind's mu_L
    xi, xi_r = np.zeros((1, 3)), np.zeros(3)
    frc, trq = np.zeros_like(pos), np.zeros_like(pos)
    rows = []
    for _ in range(STEPS):
        vel += 0.5 * dt * frc / mass
        omg += 0.5 * dt * trq * inv_inertia[:, None]
        pos += dt * vel
        if wall:
            n, delta = np.array([0.0, 0.0, -1.0]), R - pos[0, 2]
        else:
            d = pos[1] - pos[0]
            n, delta = d / np.linalg.norm(d), 2.0 * R - np.linalg.norm(d)
        frc[:], trq[:] = 0.0, 0.0
        if delta <= 0.0:
            xi[:], xi_r[:] = 0.0, 0.0
        else:
            arm = R - (delta if wall else 0.5 * delta)  # granflow's: to the contact point
            arm_v = R if {"wall_lever_arm" if wall else "contact_velocity_arm"} & lammps else arm
            arm_t = R if wall and "wall_lever_arm" in lammps else arm
            v = vel[0] - (0.0 if wall else vel[1]) + np.cross(sum(arm_v * omg[b] for b in bodies), n)
            f_n, *f_t = contact_force(*n, delta, *v, r_star, m_star, e_star, g_star, c, mu,
                                      xi, 0, 0, dt)
            f_t = np.array(f_t)
            slipped = np.linalg.norm(f_t) >= mu * f_n * (1.0 - 1e-12) and f_n > 0.0
            if "slip_displacement" in lammps and slipped:
                s_t = 8.0 * g_star * math.sqrt(r_star * delta)  # spring + dashpot = mu f_n
                xi[0] -= c * math.sqrt(m_star * s_t) * (v - (v @ n) * n) / s_t
            frc[0] = f_t - f_n * n
            if not wall:
                frc[1] = -frc[0]
            for b in bodies:
                trq[b] = arm_t * np.cross(n, f_t)
            if "rolling_resistance" in lammps:
                roll = _rolling_sds(xi_r, omg, n, wall, f_n, r_star, k_r, gamma_r, limit_r, dt)
                trq[0] += roll
                if not wall:
                    trq[1] -= roll
            else:
                for b in bodies:
                    trq[b] += _rolling(b, omg, *n, f_n, arm, material.rolling_friction,
                                       inv_inertia, dt)
        vel += 0.5 * dt * frc / mass
        omg += 0.5 * dt * trq * inv_inertia[:, None]
        rows.append(np.concatenate([pos.ravel(), vel.ravel(), omg.ravel()]))
    return np.array(rows)


def _rolling_sds(xi_r, omg, n, wall, f_n, r_star, k_r, gamma_r, limit, dt):
    """Torque on sphere 0 of a rolling spring-dashpot-slider on the relative rolling
    displacement ``xi_r`` (updated in place), as LAMMPS's ``rolling sds``."""
    if limit <= 0.0:
        return np.zeros(3)
    rel = omg[0] - (0.0 if wall else omg[1])
    v_roll = r_star * np.cross(rel, -n)  # LAMMPS's normal points from the partner to sphere 0
    xn = xi_r @ n
    if abs(xn) * k_r > 1e-10 * limit * f_n:
        length = np.linalg.norm(xi_r)
        xi_r -= xn * n
        xi_r *= length / np.linalg.norm(xi_r)
    xi_r += dt * v_roll
    f_r = -k_r * xi_r - gamma_r * v_roll
    if np.linalg.norm(f_r) > limit * f_n:
        f_r *= limit * f_n / np.linalg.norm(f_r)
        xi_r[:] = -(f_r + gamma_r * v_roll) / k_r
    return r_star * np.cross(-n, f_r)


def _contact_time(gap, dt):
    """Duration of gap < 0, s, with the crossings interpolated linearly."""
    inside = np.nonzero(gap < 0)[0]
    a, b = inside[0], inside[-1]
    assert b + 1 < len(gap), "the contact did not end within the traced steps"
    t_in = a - gap[a] / (gap[a] - gap[a - 1])
    t_out = b + gap[b] / (gap[b] - gap[b + 1])
    return (t_out - t_in) * dt


def _impact(rows, wall, dt):
    """Restitution and rebound of one impact from its rows (first row: before contact):
    normal restitution, tangential restitution of the contact point's velocity and of the
    centres' velocity, rebound angle from the normal (rad), rebound spin and spin change of
    sphere 0 (rad/s), contact time (s)."""
    k = 1 if wall else 2
    pos, vel, omg = rows[:, :3 * k], rows[:, 3 * k:6 * k], rows[:, 6 * k:9 * k]
    if wall:
        gap = pos[:, 2] - R
        n = np.array([0.0, 0.0, -1.0])
        v_rel, w_sum = vel, omg
    else:
        gap = np.linalg.norm(pos[:, 3:] - pos[:, :3], axis=1) - 2.0 * R
        d = (pos[:, 3:] - pos[:, :3])[np.argmin(gap)]
        n = d / np.linalg.norm(d)
        v_rel, w_sum = vel[:, :3] - vel[:, 3:], omg[:, :3] + omg[:, 3:]
    out = {}
    for when, i in (("in", 0), ("out", -1)):
        v = v_rel[i]
        v_c = v + R * np.cross(w_sum[i], n)  # contact-point velocity, the spheres apart
        out[when] = (v @ n, v - (v @ n) * n, v_c - (v_c @ n) * n)
    (vn0, vt0, vc0), (vn1, vt1, vc1) = out["in"], out["out"]
    return {"normal restitution": -vn1 / vn0,
            "tangential restitution": -(vc1 @ vc0) / (vc0 @ vc0),
            "tangential velocity ratio": (vt1 @ vt0) / (vt0 @ vt0),
            "rebound angle": math.atan2(np.linalg.norm(vt1), abs(vn1)),
            "rebound spin": float(np.linalg.norm(omg[-1, :3])),
            "spin change": float(np.linalg.norm(omg[-1, :3] - omg[0, :3])),
            "contact time": _contact_time(gap, dt)}


def _rel(a, b):
    return abs(a - b) / abs(b)


WALL_45 = ([[0.0, 0.0, R + 1e-6]], [[0.7, 0.0, -0.7]])
_OFF = 0.6 * R
_X = math.sqrt((2 * R + 2e-6) ** 2 - _OFF**2) / 2
PAIR = ([[-_X, -_OFF / 2, 0.01], [_X, _OFF / 2, 0.01]], [[0.5, 0.1, 0], [-0.5, -0.1, 0]])
IMPACTS = {
    "wall, no spin": (*WALL_45, [[0.0, 0.0, 0.0]], True),
    "wall, backspin": (*WALL_45, [[0.0, -300.0, 0.0]], True),
    "sphere-sphere": (*PAIR, [[0, 0, 200.0], [0, 0, -50.0]], False),
}


def test_head_on_sphere_sphere_restitution_and_contact_time_match_granflow():
    pos = [[-R - 1e-6, 0, 0.01], [R + 1e-6, 0, 0.01]]
    vel = [[0.5, 0, 0], [-0.5, 0, 0]]
    omg = np.zeros((2, 3))
    dt, g = _granflow(pos, vel, omg, [], TABLE_I)
    lam = _lammps(pos, vel, omg, [], dt, TABLE_I)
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


@pytest.mark.parametrize("material", [NO_ROLLING, TABLE_I], ids=["no rolling", "rolling"])
@pytest.mark.parametrize("case", list(IMPACTS))
def test_reference_contact_is_granflows_dem(case, material):
    """The Python reference with granflow's choices is the DEM kernel, to round-off."""
    pos, vel, omg, wall = IMPACTS[case]
    dt, g = _granflow(pos, vel, omg, [BASE] if wall else [], material)
    ref = _reference(pos, vel, omg, wall, dt, material)
    np.testing.assert_allclose(ref, g, rtol=1e-9, atol=1e-9)


TANGENTIAL = ("tangential restitution", "tangential velocity ratio", "rebound angle",
              "rebound spin", "spin change")
WELL_CONDITIONED = ("tangential velocity ratio", "rebound angle", "rebound spin")
"""Measures not the small remainder of a larger quantity (the contact point nearly sticks
at the end of these impacts: its tangential restitution is 0.1-0.2; the spin change between
the spheres is 24 rad/s on 200 rad/s)."""


@pytest.mark.parametrize("material", [NO_ROLLING, TABLE_I], ids=["no rolling", "rolling"])
@pytest.mark.parametrize("case", list(IMPACTS))
def test_oblique_impact_differs_from_granflow_by_the_named_model_differences(case, material):
    """Normal restitution and contact time within 1 %. LAMMPS's whole impact is granflow's
    contact law with LAMMPS's lever arms, slip rule and rolling model (to 1e-9), so its
    tangential measures differ from granflow's by no more than the computed effect of those
    model differences. Between spheres with rolling off (only the contact-point velocity's
    arm and the slip rule differ) the well-conditioned measures agree within 1 %."""
    pos, vel, omg, wall = IMPACTS[case]
    walls = [BASE] if wall else []
    dt, g = _granflow(pos, vel, omg, walls, material)
    lam = _lammps(pos, vel, omg, walls, dt, material)
    predicted = _reference(pos, vel, omg, wall, dt, material, lammps=set(MODEL_DIFFERENCES))
    k = 6 * len(pos)
    np.testing.assert_allclose(lam[:, :k], predicted[:, :k], rtol=0, atol=1e-9)
    np.testing.assert_allclose(lam[-1, k:], predicted[-1, k:], rtol=1e-7)
    m_g, m_l, m_p = (_impact(rows, wall, dt) for rows in (g, lam, predicted))
    assert _rel(m_l["normal restitution"], m_g["normal restitution"]) < 0.01
    assert _rel(m_l["contact time"], m_g["contact time"]) < 0.01
    for name in TANGENTIAL:
        measured, effect = _rel(m_l[name], m_g[name]), _rel(m_p[name], m_g[name])
        assert measured <= effect + 1e-6, name
        if not wall and material.rolling_friction == 0.0 and name in WELL_CONDITIONED:
            assert measured < 0.01, name
