"""Single-contact verification of the DEM (Chung and Ooi 2011 style), Table I material.

The reference contact ODE is integrated here with scipy, independently of granflow's
kernels and of its damping calibration: m* d2(delta)/dt2 = -max(0, k delta^1.5 + eta(delta) v),
k = 4/3 E* sqrt(R*), eta = c sqrt(m* 2 E* sqrt(R* delta)), c found here by root finding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from solvers.dem import ParticleSystem, PlaneWall
from solvers.scene import Material

TABLE_I = Material()
R = 0.5 * TABLE_I.diameter


def _moduli(m: Material) -> tuple[float, float]:
    e, nu = m.youngs_modulus, m.poisson_ratio
    g = e / (2 * (1 + nu))
    return e / (2 * (1 - nu**2)), g / (2 * (2 - nu))


def _reference_impact(m_star: float, r_star: float, e_star: float, speed: float, c: float):
    """(restitution, contact time) of the damped Hertz ODE at impact speed ``speed``."""
    k = 4.0 / 3.0 * e_star * math.sqrt(r_star)

    def rhs(_t, s):
        d, v = s
        d = max(d, 0.0)
        eta = c * math.sqrt(m_star * 2.0 * e_star * math.sqrt(r_star * d))
        return (v, -max(0.0, k * d**1.5 + eta * v) / m_star)

    def apart(_t, s):
        return s[0]

    apart.terminal, apart.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 1e-2), (0.0, speed), events=apart, rtol=1e-10, atol=1e-16,
                    max_step=1e-7)
    return -sol.y_events[0][0][1] / speed, float(sol.t_events[0][0])


def _reference(m_star, r_star, e_star, speed, restitution):
    c = brentq(lambda c: _reference_impact(m_star, r_star, e_star, speed, c)[0] - restitution,
               0.0, 3.0, xtol=1e-8)
    return _reference_impact(m_star, r_star, e_star, speed, c)


def _crossing(ts, gaps, closing: bool):
    """Time at which the gap closes (or opens) through zero, by linear interpolation."""
    for k in range(len(gaps) - 1):
        a, b = gaps[k], gaps[k + 1]
        if (a > 0 >= b) if closing else (a <= 0 < b):
            return ts[k] + (ts[k + 1] - ts[k]) * a / (a - b)
    raise AssertionError("the gap never crossed zero")


def _record(system: ParticleSystem, gap_of, steps: int):
    ts, gaps = [system.t], [gap_of(system)]
    for _ in range(steps):
        system.advance(system.dt)
        ts.append(system.t)
        gaps.append(gap_of(system))
    return np.array(ts), np.array(gaps)


def test_head_on_sphere_sphere_matches_the_contact_ode():
    speed = 1.0  # closing speed, each sphere at 0.5 m/s
    gap0 = 2e-6
    system = ParticleSystem([[-R - gap0 / 2, 0, 0], [R + gap0 / 2, 0, 0]], [R, R], TABLE_I,
                            velocities=[[0.5 * speed, 0, 0], [-0.5 * speed, 0, 0]])

    def gap(s):
        return float(s.positions[1, 0] - s.positions[0, 0] - 2 * R)

    ts, gaps = _record(system, gap, 40)
    t_in = _crossing(ts, gaps, True)
    t_out = _crossing(ts, gaps, False)
    v = system.velocities
    e_dem = (v[1, 0] - v[0, 0]) / speed
    e_star, _ = _moduli(TABLE_I)
    mass = TABLE_I.density * 4 / 3 * math.pi * R**3
    e_ref, tc_ref = _reference(mass / 2, R / 2, e_star, speed, TABLE_I.restitution)
    print(f"sphere-sphere: e={e_dem:.4f} (input {TABLE_I.restitution}), contact time "
          f"{t_out - t_in:.4e} s vs ODE {tc_ref:.4e} s")
    assert e_dem == pytest.approx(TABLE_I.restitution, rel=0.01)
    assert t_out - t_in == pytest.approx(tc_ref, rel=0.03)
    assert tc_ref == pytest.approx(9.2e-5, rel=0.05)  # the order of magnitude


def test_head_on_sphere_wall_matches_the_contact_ode():
    speed = 1.0
    system = ParticleSystem([[R + 1e-6, 0, 0]], [R], TABLE_I, velocities=[[-speed, 0, 0]],
                            walls=[PlaneWall((0, 0, 0), (1, 0, 0))])

    def gap(s):
        return float(s.positions[0, 0] - R)

    ts, gaps = _record(system, gap, 40)
    t_in, t_out = _crossing(ts, gaps, True), _crossing(ts, gaps, False)
    e_dem = system.velocities[0, 0] / speed
    e_star, _ = _moduli(TABLE_I)
    mass = TABLE_I.density * 4 / 3 * math.pi * R**3
    _, tc_ref = _reference(mass, R, e_star, speed, TABLE_I.restitution)
    print(f"sphere-wall: e={e_dem:.4f}, contact time {t_out - t_in:.4e} s vs ODE {tc_ref:.4e} s")
    assert e_dem == pytest.approx(TABLE_I.restitution, rel=0.01)
    assert t_out - t_in == pytest.approx(tc_ref, rel=0.03)
    assert tc_ref == pytest.approx(1.06e-4, rel=0.05)


ELASTIC = TABLE_I.model_copy(update={"restitution": 1.0, "friction_pp": 0.0,
                                      "friction_wall": 0.0, "rolling_friction": 0.0})


def test_elastic_impact_conserves_kinetic_energy():
    """Verlet's energy error over one impact is O((dt / t_c)^2): 3e-3 at the default
    0.2 Rayleigh times, 2e-5 at the 0.05 used here."""
    system = ParticleSystem([[-R - 1e-6, 0, 0], [R + 1e-6, 0, 0]], [R, R], ELASTIC,
                            velocities=[[0.5, 0.1, 0], [-0.5, 0, 0.05]], dt_fraction=0.05)
    before = system.kinetic_energy()
    system.advance(3e-4)
    after = system.kinetic_energy()
    assert after == pytest.approx(before, rel=1e-4)


def _elastic_energy(system: ParticleSystem) -> float:
    """Kinetic energy plus the Hertz potential 8/15 E* sqrt(R*) delta^2.5 of every contact."""
    e_star, _ = _moduli(system.material)
    pos, rad = system.positions, system.radii
    energy = system.kinetic_energy()
    for a in range(len(pos)):
        for b in range(a + 1, len(pos)):
            delta = rad[a] + rad[b] - np.linalg.norm(pos[b] - pos[a])
            if delta > 0:
                r_star = rad[a] * rad[b] / (rad[a] + rad[b])
                energy += 8 / 15 * e_star * math.sqrt(r_star) * delta**2.5
        for w in system.walls:
            gap = np.dot(pos[a] - np.array(w.point), np.array(w.normal))
            if rad[a] - gap > 0:
                energy += 8 / 15 * e_star * math.sqrt(rad[a]) * (rad[a] - gap) ** 2.5
    return energy


def test_isolated_elastic_system_conserves_energy_over_1e5_steps():
    rng = np.random.default_rng(3)
    side = 8 * R
    walls = [PlaneWall((0, 0, 0), (1, 0, 0)), PlaneWall((side, 0, 0), (-1, 0, 0)),
             PlaneWall((0, 0, 0), (0, 1, 0)), PlaneWall((0, side, 0), (0, -1, 0)),
             PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((0, 0, side), (0, 0, -1))]
    grid = (np.arange(2) + 0.5) * side / 2
    pos = np.array([[x, y, z] for x in grid for y in grid for z in grid])
    system = ParticleSystem(pos, np.full(8, R), ELASTIC, walls=walls, dt_fraction=0.05,
                            velocities=rng.uniform(-0.5, 0.5, (8, 3)))
    e0 = _elastic_energy(system)
    system.advance(1e5 * system.dt)
    assert _elastic_energy(system) == pytest.approx(e0, rel=1e-3)


NO_ROLLING = TABLE_I.model_copy(update={"rolling_friction": 0.0})


@pytest.mark.parametrize("angle_deg", [10.0, 25.0, 72.0, 80.0])
def test_oblique_wall_impact_sticks_or_slides(angle_deg):
    """psi = v_t / ((1 + e) mu v_n): psi >= 7/2 slides throughout (J_t = mu J_n), small psi
    sticks (J_t < mu J_n, the contact point's tangential speed mostly removed)."""
    vn = 1.0
    vt = vn * math.tan(math.radians(angle_deg))
    system = ParticleSystem([[0, 0, R + 1e-6]], [R], NO_ROLLING, velocities=[[vt, 0, -vn]],
                            walls=[PlaneWall((0, 0, 0), (0, 0, 1))])
    system.advance(4e-4)
    v, w = system.velocities[0], system.angular_velocities[0]
    mass = TABLE_I.density * 4 / 3 * math.pi * R**3
    j_n, j_t = mass * (v[2] + vn), mass * (vt - v[0])
    mu, e = TABLE_I.friction_wall, TABLE_I.restitution
    psi = vt / ((1 + e) * mu * vn)
    # angular impulse of the tangential force about the centre, I w = arm J_t, with the
    # arm from the centre to the contact point between R - delta_max and R
    e_star, _ = _moduli(TABLE_I)
    delta_max = (15 * mass * vn**2 / (16 * e_star * math.sqrt(R))) ** 0.4
    arm = 0.4 * mass * R**2 * w[1] / j_t
    assert R - delta_max <= arm <= R
    contact_point_speed = v[0] - R * w[1]
    if psi >= 3.5:
        assert j_t == pytest.approx(mu * j_n, rel=0.01)
    else:
        assert psi < 1.0
        assert j_t < 0.97 * mu * j_n
        assert abs(contact_point_speed) < 0.5 * vt


def _incline(angle_deg: float, material: Material, v0: float = 0.0):
    zeta = math.radians(angle_deg)
    g = 9.8
    return ParticleSystem([[0, 0, R]], [R], material, velocities=[[v0, 0, 0]],
                          angular_velocities=[[0, v0 / R, 0]],
                          walls=[PlaneWall((0, 0, 0), (0, 0, 1))],
                          gravity=(g * math.sin(zeta), 0, -g * math.cos(zeta)))


def test_sphere_rolls_down_an_incline_at_five_sevenths_g_sin_zeta():
    grippy = TABLE_I.model_copy(update={"friction_wall": 1.0, "rolling_friction": 0.0})
    system = _incline(20.0, grippy)
    system.advance(0.02)
    t1, v1 = system.t, system.velocities[0, 0]
    system.advance(0.08)
    accel = (system.velocities[0, 0] - v1) / (system.t - t1)
    assert accel == pytest.approx(5 / 7 * 9.8 * math.sin(math.radians(20)), rel=0.01)


@pytest.mark.parametrize("mu_r", [0.02, 0.1])
def test_rolling_friction_decelerates_at_the_constant_torque_rate(mu_r):
    material = TABLE_I.model_copy(update={"friction_wall": 1.0, "rolling_friction": mu_r})
    system = _incline(0.0, material, v0=0.5)
    system.advance(0.01)
    t1, v1 = system.t, system.velocities[0, 0]
    system.advance(0.05)
    accel = (system.velocities[0, 0] - v1) / (system.t - t1)
    # energy: (m + I/R^2) v a = -mu_r m g R (v / R)
    assert accel == pytest.approx(-5 / 7 * mu_r * 9.8, rel=0.02)
