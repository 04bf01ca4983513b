"""The Hertz-Mindlin contact law of the paper's Appendix B (Eqs. B3-B8).

For a contact between bodies 1 and 2 with overlap delta (m):

* equivalent radius R* = R1 R2 / (R1 + R2), mass m* = m1 m2 / (m1 + m2), Young's modulus
  1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2, shear modulus 1/G* = (2 - nu1)/G1 + (2 - nu2)/G2
  with G = E / (2 (1 + nu)); a wall has infinite radius and mass and, in granflow, the
  particles' E and nu (Table I gives no wall moduli);
* normal force f_n = 4/3 E* sqrt(R* delta) delta + eta_n v_n (B3), never attractive, with
  the normal stiffness S_n = 2 E* sqrt(R* delta) and damping eta_n = c(e) sqrt(m* S_n);
* tangential (Mindlin) spring f_t = -S_t xi - eta_t v_t (B4) with S_t = 8 G* sqrt(R* delta),
  eta_t = c(e) sqrt(m* S_t) and xi the tangential displacement accumulated over the life of
  the contact, rotated onto the current tangent plane every step; when |f_t| exceeds the
  Coulomb limit mu f_n (B5-B6) the force is truncated to mu f_n and xi reset to -f_t / S_t;
* constant-torque rolling friction (B8): T_r = -mu_r f_n |r_c| omega_p / |omega_p| with
  |r_c| the distance from the particle's centre to the contact point, i.e. the particle
  radius R (minus the overlap), **not** R*. The torque is capped so that within one step it
  can stop, but never reverse, the rolling (omega_p is the particle's angular velocity
  parallel to the contact plane).

The damping coefficient c(e) is derived exactly from the restitution coefficient: the
damped Hertz oscillator is self-similar, so e depends on c alone, and :func:`damping_coefficient`
solves the dimensionless contact ODE x'' = -(x^(3/2) + sqrt(3/2) c x^(1/4) x')^+ for it.
"""

from __future__ import annotations

import math
from functools import lru_cache

from numba import njit
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

__all__ = [
    "contact_force",
    "damping_coefficient",
    "effective_moduli",
    "rayleigh_time",
    "rolling_torque",
]


def effective_moduli(youngs_modulus: float, poisson_ratio: float) -> tuple[float, float]:
    """(E*, G*), Pa, for two bodies of the same material (also particle-wall in granflow)."""
    e, nu = youngs_modulus, poisson_ratio
    g = e / (2.0 * (1.0 + nu))
    return 1.0 / (2.0 * (1.0 - nu * nu) / e), 1.0 / (2.0 * (2.0 - nu) / g)


def rayleigh_time(radius: float, density: float, youngs_modulus: float,
                  poisson_ratio: float) -> float:
    """Rayleigh-wave time of a sphere, s: pi R sqrt(rho / G) / (0.1631 nu + 0.8766)."""
    g = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return math.pi * radius * math.sqrt(density / g) / (0.1631 * poisson_ratio + 0.8766)


def _restitution_of(c: float) -> float:
    """Restitution of the dimensionless damped Hertz impact with damping coefficient c."""
    alpha = math.sqrt(1.5) * c

    def rhs(_t, s):
        x, v = s
        xp = max(x, 0.0)
        force = xp**1.5 + alpha * xp**0.25 * v
        return (v, -max(force, 0.0))

    def separated(_t, s):
        return s[0]

    separated.terminal = True
    separated.direction = -1
    sol = solve_ivp(rhs, (0.0, 50.0), (0.0, 1.0), events=separated, rtol=1e-11, atol=1e-13,
                    first_step=1e-6)
    return -float(sol.y_events[0][0][1])


@lru_cache(maxsize=64)
def damping_coefficient(restitution: float) -> float:
    """Damping coefficient c with eta = c sqrt(m* S) that gives restitution e exactly."""
    if not 0.0 < restitution <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {restitution}")
    if restitution == 1.0:
        return 0.0
    hi = 1.0
    while _restitution_of(hi) > restitution:
        hi *= 2.0
        if hi > 1e3:
            raise ValueError(f"restitution {restitution} is too small to reach by viscous damping")
    return float(brentq(lambda c: _restitution_of(c) - restitution, 0.0, hi, xtol=1e-12))


@njit(cache=True, inline="always")
def contact_force(nx, ny, nz, delta, vx, vy, vz, r_star, m_star, e_star, g_star, c_damp, mu,
                  xi, row, col, dt):
    """Hertz-Mindlin force on body 1 of a contact (see the module docstring).

    ``(nx, ny, nz)`` is the unit normal from body 1 to body 2, ``delta`` > 0 the overlap (m),
    ``(vx, vy, vz)`` the velocity of body 1's contact point relative to body 2's (m/s),
    ``xi[row, col:col + 3]`` the contact's tangential displacement (m), updated in place. Returns
    (f_n, fx, fy, fz): the normal force magnitude (N, >= 0, pushes body 1 along -n) and
    the tangential force vector (N). Square roots and divisions are kept to the ones the
    law needs (the sticking contact takes three roots and one division).
    """
    vn = vx * nx + vy * ny + vz * nz
    tx = vx - vn * nx
    ty = vy - vn * ny
    tz = vz - vn * nz
    root = math.sqrt(r_star * delta)
    s_n = 2.0 * e_star * root
    eta_n = c_damp * math.sqrt(m_star * s_n)
    f_n = (2.0 / 3.0) * s_n * delta + eta_n * vn
    if f_n < 0.0:
        f_n = 0.0
    # carry the tangential displacement onto the current tangent plane, keeping its length
    x0 = xi[row, col]
    x1 = xi[row, col + 1]
    x2 = xi[row, col + 2]
    xn = x0 * nx + x1 * ny + x2 * nz
    if xn != 0.0:
        old2 = x0 * x0 + x1 * x1 + x2 * x2
        x0 -= xn * nx
        x1 -= xn * ny
        x2 -= xn * nz
        new2 = x0 * x0 + x1 * x1 + x2 * x2
        if new2 > 0.0:
            scale = math.sqrt(old2 / new2)
            x0 *= scale
            x1 *= scale
            x2 *= scale
    x0 += tx * dt
    x1 += ty * dt
    x2 += tz * dt
    s_t = 8.0 * g_star * root
    # eta_t = c_damp sqrt(m* S_t) = eta_n sqrt(S_t / S_n) = eta_n sqrt(4 G* / E*)
    eta_t = eta_n * math.sqrt(4.0 * g_star / e_star)
    fx = -s_t * x0 - eta_t * tx
    fy = -s_t * x1 - eta_t * ty
    fz = -s_t * x2 - eta_t * tz
    ft2 = fx * fx + fy * fy + fz * fz
    limit = mu * f_n
    if ft2 > limit * limit:
        scale = limit / math.sqrt(ft2)
        fx *= scale
        fy *= scale
        fz *= scale
        back = -1.0 / s_t
        x0 = fx * back
        x1 = fy * back
        x2 = fz * back
    xi[row, col] = x0
    xi[row, col + 1] = x1
    xi[row, col + 2] = x2
    return f_n, fx, fy, fz


@njit(cache=True, inline="always")
def rolling_torque(i, omg, nx, ny, nz, f_n, arm, mu_r, inv_inertia, dt):
    """Constant rolling-friction torque on particle i at one contact (Eq. B8, capped at
    the torque that stops the rolling within one step)."""
    if mu_r <= 0.0:
        return 0.0, 0.0, 0.0
    wn = omg[i, 0] * nx + omg[i, 1] * ny + omg[i, 2] * nz
    px = omg[i, 0] - wn * nx
    py = omg[i, 1] - wn * ny
    pz = omg[i, 2] - wn * nz
    wp2 = px * px + py * py + pz * pz
    if wp2 <= 0.0:
        return 0.0, 0.0, 0.0
    wp = math.sqrt(wp2)
    stop = inv_inertia[i] * dt  # change of angular velocity per unit torque in one step
    torque = mu_r * f_n * arm
    s = -1.0 / stop if torque * stop > wp else -torque / wp
    return s * px, s * py, s * pz
