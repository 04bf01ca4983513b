"""Pointwise numba helpers both continuum schemes share (kp-rk2 and MUSCL-Hancock).

Scalar functions, inlined into the kernels of :mod:`solvers.continuum.kernels` (kp-rk2 and
the step's common parts) and :mod:`solvers.continuum.hancock` (MUSCL-Hancock): the slope
limiter, the desingularised velocity, the central-upwind (HLL) face flux with its slip-wall
variant, and the basal friction law with its non-reversing projection. Units: h in m,
velocities in m/s, momenta h u in m^2/s, accelerations in m/s^2.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["COULOMB", "MU_IB", "POULIQUEN", "admissible", "basal_mu", "face_flux",
           "friction_projection", "minmod", "pair_flux", "slope", "velocity"]

COULOMB, MU_IB, POULIQUEN = 0, 1, 2
"""Friction-law codes (the ``LAW`` integer parameter, :func:`basal_mu`'s ``law``)."""


@njit(cache=True, inline="always")
def minmod(a, b, c):
    """The argument of least magnitude if all three share a sign, else 0 (branch-free)."""
    s = math.copysign(1.0, a)
    return s * max(0.0, min(s * a, s * b, s * c))


@njit(cache=True, inline="always")
def slope(qm, q0, qp, theta):
    """Limited slope (per cell) of q from its left, centre and right values: the generalised
    minmod(theta dq-, dq_c, theta dq+) (``theta`` 1.3 for "minmod", 2 for "mc")."""
    return minmod(theta * (q0 - qm), 0.5 * (qp - qm), theta * (qp - q0))


@njit(cache=True, inline="always")
def velocity(h, q, h_dry):
    """Desingularised velocity q / h (m/s) of thickness ``h`` and momentum ``q``: exact for
    h >= h_dry, smoothly to 0 below (2 h q / (h^2 + max(h^2, h_dry^2)))."""
    h2 = h * h
    return 2.0 * h * q / (h2 + max(h2, h_dry * h_dry))


@njit(cache=True, inline="always")
def face_flux(hl, ul, vl, hr, ur, vr, locked, gl, gr):
    """Central-upwind flux through a face from left/right states (h, u normal, v along).

    ``gl`` and ``gr`` are each side's K g cos(zeta) (m/s^2; K the earth-pressure coefficient
    normal to the face, 1 when hydrostatic): pressure K g cos(zeta) h^2 / 2, wave speeds
    u +- sqrt(K g cos(zeta) h). Returns (F_h, F_p, F_q) for the mass, normal-momentum and
    transverse-momentum equations. ``locked`` faces pass no mass and only the central momentum
    flux. Without branches (every form computed, one selected), so loops over faces vectorise.
    """
    pl = hl * ul
    ql = hl * vl
    pr = hr * ur
    qr = hr * vr
    cl = math.sqrt(gl * hl)
    cr = math.sqrt(gr * hr)
    fpl = pl * ul + 0.5 * gl * hl * hl
    fpr = pr * ur + 0.5 * gr * hr * hr
    ap = max(ul + cl, ur + cr, 0.0)
    am = min(ul - cl, ur - cr, 0.0)
    width = ap - am
    inv = 1.0 / width
    w = ap * am * inv
    fh = (ap * pl - am * pr) * inv + w * (hr - hl)
    fp = (ap * fpl - am * fpr) * inv + w * (pr - pl)
    fq = (ap * ql * ul - am * qr * ur) * inv + w * (qr - ql)
    if locked:
        fh, fp, fq = 0.0, 0.5 * (fpl + fpr), 0.5 * (ql * ul + qr * ur)
    elif width < 1e-14:
        fh, fp, fq = 0.0, 0.0, 0.0
    return fh, fp, fq


@njit(cache=True, inline="always")
def pair_flux(solid_l, solid_r, locked, hl, ul, vl, hr, ur, vr, gl, gr):
    """Flux through a face from the left cell's +side state to the right cell's -side state
    (``gl``, ``gr``: each cell's K g cos(zeta), see :func:`face_flux`).

    A solid cell on one side makes the face a slip wall: the state beyond it is the
    mirror (h, -u, v) of the fluid side's, with its K, so no mass crosses; between two solid
    cells nothing crosses.
    """
    if solid_r:
        hr, ur, vr, gr = hl, -ul, vl, gl
    elif solid_l:
        hl, ul, vl, gl = hr, -ur, vr, gr
    fh, fp, fq = face_flux(hl, ul, vl, hr, ur, vr, locked and not (solid_l or solid_r), gl, gr)
    if solid_l and solid_r:
        fh, fp, fq = 0.0, 0.0, 0.0
    return fh, fp, fq


@njit(cache=True, inline="always")
def basal_mu(law, params, h, speed, g_n):
    """Basal friction coefficient of ``law`` at thickness ``h`` and ``speed`` (g_n = g cos(zeta)):
    COULOMB (params: mu), MU_IB (mu1, mu2, I_b1, I_b2, d; I_b = sqrt(2) d / h Fr, linear
    between I_b1 and I_b2) or POULIQUEN (tan delta1, tan delta2, beta, L), Fr = speed /
    sqrt(g_n h)."""
    if law == COULOMB:
        return params[0]
    froude = speed / math.sqrt(g_n * h)
    if law == MU_IB:
        mu1, mu2, ib1, ib2, d = params[0], params[1], params[2], params[3], params[4]
        ib = math.sqrt(2.0) * d / h * froude
        if ib <= ib1:
            return mu1
        if ib > ib2:
            return mu2
        return mu1 + (mu2 - mu1) * (ib - ib1) / (ib2 - ib1)
    tan1, tan2, beta, length = params[0], params[1], params[2], params[3]
    return tan1 + (tan2 - tan1) * length * froude / (beta * h + length * froude)


@njit(cache=True, inline="always")
def friction_projection(h, m, n, impulse_per_mu, law, params, g_n, h_dry):
    """Momentum after the basal friction impulse ``impulse_per_mu * mu * h``.

    The impulse opposes (m, n); if it is at least |(m, n)| the cell stops exactly (the
    static regime), otherwise the momentum shrinks along its own direction: friction
    never reverses the flow.
    """
    q = math.sqrt(m * m + n * n)
    if h < h_dry or q == 0.0:
        return 0.0, 0.0
    impulse = impulse_per_mu * basal_mu(law, params, h, q / h, g_n) * h
    if impulse >= q:
        return 0.0, 0.0
    scale = 1.0 - impulse / q
    return m * scale, n * scale


@njit(cache=True, inline="always")
def admissible(hn, mn, nn, impulse_per_mu, law, params, g_n, h_dry):
    """A cell's updated state made admissible: ``(h, m, n, ok)`` with h clipped at 0 and the
    friction projection applied; ``ok`` is False for a non-finite or negative thickness."""
    ok = hn >= -1e-13 and math.isfinite(mn) and math.isfinite(nn)
    if not ok or hn < 0.0:
        hn = 0.0
    mn, nn = friction_projection(hn, mn, nn, impulse_per_mu, law, params, g_n, h_dry)
    return hn, mn, nn, ok
