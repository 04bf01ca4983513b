"""Numba kernel of the Savage-Hutter earth-pressure coefficients, per cell (both schemes).

With ``friction.earth_pressure`` set (:class:`solvers.scene.SavageHutterPressure`) the
pressures in the fluxes are K_x g cos(zeta) h^2 / 2 across x-faces and K_y g cos(zeta) h^2 / 2
across y-faces, and the wave speeds u +- sqrt(K_x g cos(zeta) h), v +- sqrt(K_y g cos(zeta) h).
K is frozen over a flux evaluation: each cell's K is computed from its state at the start of
the stage, and a face's flux takes each side's own K (the pressure stays inside the
x-derivative, so the scheme stays conservative and a jump between two uniform states obeys
the Rankine-Hugoniot relation with their K).

Switching (docs/continuum.md): from the dimensionless strain rates
s_x = (du/dx) sqrt(h / g_n) and s_y = (dv/dy) sqrt(h / g_n) (central differences of the cell
velocities; a solid neighbour is the mirror of the cell, a dry one, h < h_dry, the cell
itself), K_x = K_act for s_x >= 0 (extending or unstrained), K_pass for s_x <= -ramp,
linear in between; K_y between its active and passive values for that K_x by s_y the same way.
Without the option every K is 1 and the kernels' arithmetic is the hydrostatic one bit for bit.
"""

from __future__ import annotations

import math

from numba import njit, prange

from . import params as P
from .fields import H
from .kernels import GHOST, _ghost_source

__all__ = ["cross_slope_coefficients", "earth_pressure", "switched"]


@njit(cache=True, inline="always")
def switched(strain, k_act, k_pass, ramp):
    """K for the dimensionless strain rate ``strain``: ``k_act`` at strain >= 0, ``k_pass`` at
    strain <= -``ramp``, linear in between."""
    w = min(max(-strain / ramp, 0.0), 1.0)
    return k_act + w * (k_pass - k_act)


@njit(cache=True, inline="always")
def cross_slope_coefficients(k_x, tan2_delta):
    """(active, passive) K_y for K_x: (K_x + 1 -+ sqrt((K_x - 1)^2 + 4 tan^2 delta)) / 2."""
    root = math.sqrt((k_x - 1.0) * (k_x - 1.0) + 4.0 * tan2_delta)
    return 0.5 * (k_x + 1.0 - root), 0.5 * (k_x + 1.0 + root)


@njit(cache=True, inline="always")
def _neighbour_normal(h, q, solid, j, i, q0, h_dry):
    """Velocity component q of cell (j, i) normal to its face with the centre cell: the mirror
    -q0 if solid, q0 if dry (no gradient across a wet/dry front)."""
    if solid[j, i]:
        return -q0
    if h[j, i] < h_dry:
        return q0
    return q[j, i]


@njit(cache=True, parallel=True)
def earth_pressure(U, ws, geom, fparams, iparams):
    """K_x and K_y (NY, NX) of every interior cell into ``ws.earth`` from the thickness of the
    state ``U`` (m) and the cell velocities u, v (``ws.vel``, m/s), then the ghost cells': a
    copy of the interior cell each ghost layer stands for (west and east borders: the edge
    column; south and north: the ``iparams[SOUTH]`` / ``iparams[NORTH]`` rule of
    :func:`solvers.continuum.kernels.fill_ghosts`). Solid cells get 1 (never read). K_act,
    K_pass, tan^2 delta and the ramp are ``fparams[K_ACT, K_PASS, TAN2_DELTA, K_RAMP]``.

    ``rate[j]`` (``ws.k_rate``, 1/s) receives row j's largest nu_x / dx^2 + nu_y / dy^2 over the cells on the
    ramp (-ramp < s < 0), where K depends on the strain rate and so acts as a bulk viscosity
    nu = |dK/ds| sqrt(g_n h) h / 2 (m^2/s): an explicit step is stable for dt <= 1 / rate.
    """
    h = U[H]
    u = ws.vel[0]
    v = ws.vel[1]
    solid = geom.solid
    kx = ws.earth[0]
    ky = ws.earth[1]
    rate = ws.k_rate
    k_act = fparams[P.K_ACT]
    k_pass = fparams[P.K_PASS]
    tan2_delta = fparams[P.TAN2_DELTA]
    ramp = fparams[P.K_RAMP]
    g_n = fparams[P.G_N]
    h_dry = fparams[P.H_DRY]
    dx = fparams[P.DX]
    dy = fparams[P.DY]
    south = iparams[P.SOUTH]
    north = iparams[P.NORTH]
    ny_tot, nx_tot = h.shape
    for j in prange(GHOST, ny_tot - GHOST):
        row_rate = 0.0
        for i in range(GHOST, nx_tot - GHOST):
            if solid[j, i]:
                kx[j, i] = 1.0
                ky[j, i] = 1.0
                continue
            h0, u0, v0 = max(h[j, i], 0.0), u[j, i], v[j, i]
            scale = math.sqrt(h0 / g_n)
            ue = _neighbour_normal(h, u, solid, j, i + 1, u0, h_dry)
            uw = _neighbour_normal(h, u, solid, j, i - 1, u0, h_dry)
            vn = _neighbour_normal(h, v, solid, j + 1, i, v0, h_dry)
            vs = _neighbour_normal(h, v, solid, j - 1, i, v0, h_dry)
            s_x = (ue - uw) / (2.0 * dx) * scale
            s_y = (vn - vs) / (2.0 * dy) * scale
            k_x = switched(s_x, k_act, k_pass, ramp)
            ky_act, ky_pass = cross_slope_coefficients(k_x, tan2_delta)
            kx[j, i] = k_x
            ky[j, i] = switched(s_y, ky_act, ky_pass, ramp)
            viscosity = 0.5 * math.sqrt(g_n * h0) * h0 / ramp
            cell_rate = 0.0
            if -ramp < s_x < 0.0:
                cell_rate += (k_pass - k_act) * viscosity / (dx * dx)
            if -ramp < s_y < 0.0:
                cell_rate += (ky_pass - ky_act) * viscosity / (dy * dy)
            row_rate = max(row_rate, cell_rate)
        rate[j] = row_rate
    ny = ny_tot - 2 * GHOST
    for k in range(GHOST):
        for side in range(2):
            ghost, src = _ghost_source(south if side == 0 else north, side, k, ny)
            kx[ghost, :] = kx[src, :]
            ky[ghost, :] = ky[src, :]
    for j in range(ny_tot):
        for k in range(GHOST):
            kx[j, GHOST - 1 - k] = kx[j, GHOST]
            ky[j, GHOST - 1 - k] = ky[j, GHOST]
            kx[j, nx_tot - GHOST + k] = kx[j, nx_tot - GHOST - 1]
            ky[j, nx_tot - GHOST + k] = ky[j, nx_tot - GHOST - 1]
