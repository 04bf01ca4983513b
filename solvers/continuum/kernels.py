"""Numba kernels of the depth-averaged continuum solver (Eqs. 2-6 of the paper).

Free functions over arrays: the ``"kp-rk2"`` scheme's fluxes and stage update and the
grid kernels both schemes share (velocities, wave speeds, ghost cells, active ranges, the
uniform-row block). They take the step's :class:`~solvers.continuum.fields.Workspace`
(``ws``) and :class:`~solvers.continuum.fields.Geometry` (``geom``) and the parameter arrays
of :mod:`solvers.continuum.params`; the pointwise pieces (limiter, face flux, friction) are
in :mod:`solvers.continuum.numerics`. One time step is :func:`solvers.continuum.step.advance`,
the one-stage scheme's kernels are in :mod:`solvers.continuum.hancock`, and the time loop,
boundary choices and I/O live in :mod:`solvers.continuum.solver`. Conserved variables on a Cartesian grid with
``GHOST`` ghost layers: ``h`` (m), ``m = h u`` and ``n = h v`` (m^2/s), arrays
shaped (NY, NX) with row index j (y) and column index i (x).

Scheme: the second-order semi-discrete central-upwind scheme of Kurganov and
Petrova (2007), a Godunov-type descendant of the paper's non-oscillatory central
scheme, reconstructing h and the velocities with the generalised minmod limiter
minmod(theta dq-, dq_c, theta dq+) (theta = 1.3, Kurganov-Petrova's value, for
"minmod"; theta = 2, monotonized central, for "mc"; theta = 1 limit-cycles on
accelerating steady flow instead of converging), advanced by SSP-RK2 (Heun). Velocities
are desingularised below the dry threshold ``h_dry`` (u = 2 h m / (h^2 + max(h^2,
h_dry^2))), which keeps h >= 0 under the CFL condition and wet/dry fronts free of
spurious velocities.

Faces between two cells that were at rest at the start of the step are *locked*:
no mass crosses them and only the central momentum flux acts, so material held
by friction (the static regime) keeps its thickness exactly instead of creeping
under the numerical diffusion of the central scheme. Obstacles are slip walls on
the staircase of solid cells: the state beyond a wall face is the mirror of the
state before it (normal momentum reversed), which makes the mass flux through
the face exactly zero.

The pressure across a face is K g cos(zeta) h^2 / 2 with each side's earth-pressure
coefficient K (``kx`` / ``ky`` per cell, all 1 unless Savage-Hutter's, see
:mod:`solvers.continuum.earth`), and the wave speeds u +- sqrt(K g cos(zeta) h).

Basal friction is a projection inside every Runge-Kutta stage (see
:func:`rk_update`): it opposes the momentum and at most stops it, never reverses it.

Where every row holds the same state with no cross-slope momentum (the uniform inflow
upstream of the obstacles) the y-fluxes cancel exactly, so each step computes those
columns on one *representative* row and copies them to the others (see
:func:`uniform_columns`); "the same" allows a relative difference of 1e-12, the level
of the round-off that the reconstruction carries upstream from the obstacles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import params as P
from .fields import H, M, N
from .numerics import admissible, pair_flux, slope, velocity

GHOST = 2
"""Ghost layers on every side (the stencil of the second-order reconstruction)."""


@njit(cache=True, inline="always")
def _cell_faces(h, up, uq, solid, j0, i0, dj, di, theta):
    """States (h, u_p, u_q) on the -side and +side faces of cell (j0, i0) along (dj, di).

    Thickness and the velocities (u_p normal to the faces, u_q along them) are
    reconstructed from one three-cell stencil, so face velocities stay within their
    neighbours' range; solid neighbours are replaced by the mirror image of the cell
    (h, -u_p, u_q). Returns (h-, up-, uq-, h+, up+, uq+).
    """
    h0 = h[j0, i0]
    up0 = up[j0, i0]
    uq0 = uq[j0, i0]
    jm, im, jp, ip = j0 - dj, i0 - di, j0 + dj, i0 + di
    if solid[jm, im]:
        hm, upm, uqm = h0, -up0, uq0
    else:
        hm, upm, uqm = h[jm, im], up[jm, im], uq[jm, im]
    if solid[jp, ip]:
        hp, upp, uqp = h0, -up0, uq0
    else:
        hp, upp, uqp = h[jp, ip], up[jp, ip], uq[jp, ip]
    sh = 0.5 * slope(hm, h0, hp, theta)
    sp = 0.5 * slope(upm, up0, upp, theta)
    sq = 0.5 * slope(uqm, uq0, uqp, theta)
    return h0 - sh, up0 - sp, uq0 - sq, h0 + sh, up0 + sp, uq0 + sq


@njit(cache=True, inline="always")
def face_row_fluxes(n, open_lo, open_hi, wall_l, solid_l, solid_r, rest_l, rest_r, k_l, k_r, g_n,
                    hl, ul, vl, hr, ur, vr, f_h, f_p, f_q):
    """:func:`~solvers.continuum.numerics.pair_flux` through the faces k = 0..n-1 of a row of
    faces into ``f_h``, ``f_p``, ``f_q`` (mass, normal and transverse momentum).

    Every other argument but the scalars is a 1-D view whose index 0 is the row's first face:
    ``*_l`` of the cell before each face, ``*_r`` of the cell after it; ``k_l``, ``k_r`` are the
    cells' earth-pressure coefficients normal to the faces (times ``g_n`` = g cos(zeta), m/s^2),
    (hl, ul, vl) the +side states of the cells before (h, u normal, v along) and (hr, ur, vr) the
    -side states after. Face ``wall_l`` (-1: none) has a wall before it, the faces outside
    ``open_lo``..``open_hi`` pass nothing (walls to held cells). Views from index 0 and a body
    without branches let LLVM vectorise the loop (numba's wraparound of negative indices folds
    away for an index counted from 0).
    """
    for k in range(n):
        a, b, c = pair_flux(solid_l[k] | (k == wall_l), solid_r[k], rest_l[k] & rest_r[k],
                            hl[k], ul[k], vl[k], hr[k], ur[k], vr[k], k_l[k] * g_n, k_r[k] * g_n)
        if k < open_lo or k > open_hi:
            a, b, c = 0.0, 0.0, 0.0
        f_h[k] = a
        f_p[k] = b
        f_q[k] = c


@njit(cache=True, parallel=True, error_model="numpy")
def velocities(U, h_dry, vel):
    """Desingularised cell velocities u = m / h, v = n / h (m/s) of the state ``U`` on the
    whole grid into ``vel`` (2, NY, NX) (no zero-division branch: the loop vectorises)."""
    h = U[H]
    m = U[M]
    n = U[N]
    u = vel[0]
    v = vel[1]
    ny_tot, nx_tot = h.shape
    for j in prange(ny_tot):
        for i in range(nx_tot):
            u[j, i] = velocity(h[j, i], m[j, i], h_dry)
            v[j, i] = velocity(h[j, i], n[j, i], h_dry)


@njit(cache=True)
def mean_speed(h, m, n, fluid, h_dry):
    """Mean speed |(m, n)| / h over the ``fluid`` cells, 0 where h <= h_dry (V_pa), m/s."""
    total = 0.0
    count = 0
    for j in range(h.shape[0]):
        for i in range(h.shape[1]):
            if fluid[j, i]:
                count += 1
                if h[j, i] > h_dry:
                    total += math.sqrt(m[j, i] ** 2 + n[j, i] ** 2) / h[j, i]
    return total / count if count else 0.0


@njit(cache=True, parallel=True, error_model="numpy")
def x_fluxes(U, ws, geom, fparams):
    """Fluxes of the stage state ``U`` (its thickness, the velocities ``ws.vel``) through the
    x-faces of the active cells of every interior row into ``ws.fx``, with the cells'
    earth-pressure coefficients K_x (``ws.earth[0]``, 1 when hydrostatic).

    Face i of row j (stored at ``fx[:, j, i]``) separates cells i - 1 and i; row j's
    active cells are ``lo[j] <= i <= hi[j]`` (none when lo > hi). Each cell is
    reconstructed once, its +side state carried to the next face. A range's ends inside the
    domain border held cells (walls), except the west end of a row whose cells west of it are
    ``copied`` from the representative row (an ordinary face).
    """
    h = U[H]
    u = ws.vel[0]
    v = ws.vel[1]
    solid = geom.solid
    rest = ws.rest
    lo = ws.lo
    hi = ws.hi
    copied = ws.copied
    kx = ws.earth[0]
    fh = ws.fx[H]
    fm = ws.fx[M]
    fn = ws.fx[N]
    theta = fparams[P.THETA]
    g_n = fparams[P.G_N]
    ny_tot, nx_tot = h.shape
    for j in prange(GHOST, ny_tot - GHOST):
        if lo[j] <= hi[j]:
            west = lo[j] if lo[j] > GHOST and not copied[j] else -1
            east = hi[j] + 1 if hi[j] < nx_tot - GHOST - 1 else -1
            _, _, _, eh, eu, ev = _cell_faces(h, u, v, solid, j, lo[j] - 1, 0, 1, theta)
            for i in range(lo[j], hi[j] + 2):
                wh, wu, wv, nh, nu, nv = _cell_faces(h, u, v, solid, j, i, 0, 1, theta)
                a, b, c = pair_flux(solid[j, i - 1], solid[j, i], rest[j, i - 1] and rest[j, i],
                                    eh, eu, ev, wh, wu, wv, kx[j, i - 1] * g_n, kx[j, i] * g_n)
                if i == west or i == east:
                    a, b, c = 0.0, 0.0, 0.0
                fh[j, i] = a
                fm[j, i] = b
                fn[j, i] = c
                eh, eu, ev = nh, nu, nv


@njit(cache=True, inline="always")
def _row_faces(h, u, v, solid, j, lo, hi, theta, out):
    """South (-y) and north (+y) face states of the cells lo..hi of row j into out[0:6]."""
    for i in range(lo, hi + 1):
        # along y the normal velocity is v and the tangential one u
        sh, sv, su, nh, nv, nu = _cell_faces(h, v, u, solid, j, i, 1, 0, theta)
        out[0, i] = sh
        out[1, i] = sv
        out[2, i] = su
        out[3, i] = nh
        out[4, i] = nv
        out[5, i] = nu


@njit(cache=True, parallel=True, error_model="numpy")
def y_fluxes(U, ws, geom, fparams):
    """Fluxes of the stage state ``U`` (as :func:`x_fluxes`) through the y-faces into
    ``ws.fy``: face j of column i (``fy[:, j, i]``) separates rows j - 1 and j, with the cells'
    cross-slope earth-pressure coefficients K_y (``ws.earth[1]``, 1 when hydrostatic).

    Computed for the union of the active ranges of the two rows. Face rows are split into
    ``rows.shape[0]`` blocks (``rows``: ``ws.row_buffers``); each block reconstructs every row
    once into its two row buffers ``rows[block]`` (shape (2, 6, NX)).
    """
    h = U[H]
    u = ws.vel[0]
    v = ws.vel[1]
    solid = geom.solid
    rest = ws.rest
    lo = ws.lo
    hi = ws.hi
    ky = ws.earth[1]
    rows = ws.row_buffers
    gh = ws.fy[H]
    gm = ws.fy[M]
    gn = ws.fy[N]
    theta = fparams[P.THETA]
    g_n = fparams[P.G_N]
    ny_tot = h.shape[0]
    first, last = GHOST, ny_tot - GHOST
    n_blocks = rows.shape[0]
    per = (last - first + n_blocks) // n_blocks
    for block in prange(n_blocks):
        j0 = first + block * per
        j1 = min(j0 + per, last + 1)
        if j0 >= j1:
            continue
        below, above = rows[block, 0], rows[block, 1]
        r_lo = min(lo[j0 - 1], lo[j0], lo[min(j0 + 1, ny_tot - 1)])
        r_hi = max(hi[j0 - 1], hi[j0], hi[min(j0 + 1, ny_tot - 1)])
        _row_faces(h, u, v, solid, j0 - 1, max(r_lo, GHOST), r_hi, theta, below)
        for j in range(j0, j1):
            jn = min(j + 1, ny_tot - 1)
            r_lo = max(min(lo[j - 1], lo[j], lo[jn]), GHOST)
            r_hi = max(hi[j - 1], hi[j], hi[jn])
            _row_faces(h, u, v, solid, j, r_lo, r_hi, theta, above)
            c = min(lo[j - 1], lo[j])  # a held cell on one side outside max lo..min hi: a wall
            face_row_fluxes(max(hi[j - 1], hi[j]) + 1 - c, max(lo[j - 1], lo[j]) - c,
                            min(hi[j - 1], hi[j]) - c, -1, solid[j - 1, c:], solid[j, c:],
                            rest[j - 1, c:], rest[j, c:], ky[j - 1, c:], ky[j, c:], g_n,
                            below[3, c:], below[4, c:], below[5, c:],
                            above[0, c:], above[1, c:], above[2, c:],
                            gh[j, c:], gn[j, c:], gm[j, c:])
            below, above = above, below


@njit(cache=True, parallel=True)
def rk_update(U0, Us, a0, bs, dt, ws, geom, fparams, iparams, params, U_out):
    """One SSP-RK stage with friction: U_out = P(a0 * U0 + bs * (Us + dt * L(Us))) on the
    active fluid cells, from the fluxes of Us in ``ws.fx`` and (``iparams[USE_Y]``) ``ws.fy``.

    L is minus the flux divergence plus the slope-gravity source (0, g sin(zeta) h, 0);
    P is the friction projection with the impulse bs * dt * mu * g cos(zeta) * h, so a
    state in exact balance between driving and friction is a fixed point of every
    stage (steady states do not depend on dt) and decelerating flow stops exactly.
    ``iparams[LAW]`` is COULOMB (``params``: mu), MU_IB (mu1, mu2, I_b1, I_b2, d) or POULIQUEN
    (tan delta1, tan delta2, beta, L). ``ws.bad[j]`` receives the first column of row j
    holding a non-finite or negative thickness, else -1.
    """
    h0 = U0[H]
    m0 = U0[M]
    n0 = U0[N]
    hs = Us[H]
    ms = Us[M]
    ns = Us[N]
    h_out = U_out[H]
    m_out = U_out[M]
    n_out = U_out[N]
    fh = ws.fx[H]
    fm = ws.fx[M]
    fn = ws.fx[N]
    gh = ws.fy[H]
    gm = ws.fy[M]
    gn = ws.fy[N]
    lo = ws.lo
    hi = ws.hi
    bad = ws.bad
    solid = geom.solid
    dx = fparams[P.DX]
    dy = fparams[P.DY]
    g_x = fparams[P.G_X]
    g_n = fparams[P.G_N]
    h_dry = fparams[P.H_DRY]
    use_y = iparams[P.USE_Y] != 0
    law = iparams[P.LAW]
    ny_tot = h0.shape[0]
    impulse_per_mu = bs * dt * g_n
    for j in prange(GHOST, ny_tot - GHOST):
        bad[j] = -1
        for i in range(lo[j], hi[j] + 1):
            if solid[j, i]:
                continue
            dh = -(fh[j, i + 1] - fh[j, i]) / dx
            dm = -(fm[j, i + 1] - fm[j, i]) / dx + g_x * hs[j, i]
            dn = -(fn[j, i + 1] - fn[j, i]) / dx
            if use_y:
                dh -= (gh[j + 1, i] - gh[j, i]) / dy
                dm -= (gm[j + 1, i] - gm[j, i]) / dy
                dn -= (gn[j + 1, i] - gn[j, i]) / dy
            hn = a0 * h0[j, i] + bs * (hs[j, i] + dt * dh)
            mn = a0 * m0[j, i] + bs * (ms[j, i] + dt * dm)
            nn = a0 * n0[j, i] + bs * (ns[j, i] + dt * dn)
            hn, mn, nn, ok = admissible(hn, mn, nn, impulse_per_mu, law, params, g_n, h_dry)
            if not ok and bad[j] < 0:
                bad[j] = i
            h_out[j, i] = hn
            m_out[j, i] = mn
            n_out[j, i] = nn


@njit(cache=True, parallel=True)
def wave_speeds(U, ws, fparams):
    """Largest |u| + c_x and |v| + c_y of the state ``U`` per row over the active cells
    (including ghosts) into ``ws.ax``, ``ws.ay``, m/s, with u, v the cells' velocities
    (``ws.vel``, :func:`velocities` of ``U``), c_x = sqrt(K_x g_n h), c_y = sqrt(K_y g_n h) (K:
    ``ws.earth``, 1 when hydrostatic; one square root where K_x = K_y)."""
    h = U[H]
    u = ws.vel[0]
    v = ws.vel[1]
    lo = ws.lo
    hi = ws.hi
    kx = ws.earth[0]
    ky = ws.earth[1]
    ax = ws.ax
    ay = ws.ay
    g_n = fparams[P.G_N]
    ny_tot, nx_tot = h.shape
    for j in prange(ny_tot):
        sx = 0.0
        sy = 0.0
        ilo = max(lo[j] - GHOST, 0)
        ihi = min(hi[j] + GHOST, nx_tot - 1)
        for i in range(ilo, ihi + 1):
            hc = h[j, i]
            if hc <= 0.0:
                continue
            cx = math.sqrt(kx[j, i] * g_n * hc)
            cy = cx if ky[j, i] == kx[j, i] else math.sqrt(ky[j, i] * g_n * hc)
            sx = max(sx, abs(u[j, i]) + cx)
            sy = max(sy, abs(v[j, i]) + cy)
        ax[j] = sx
        ay[j] = sy


@njit(cache=True)
def active_ranges(h, h_wet, reach, lateral_wrap, lo, hi):
    """Per row, the interior columns within ``reach`` cells (in x and y) of wet material.

    Cells farther than ``reach`` from every cell with h >= ``h_wet`` (ghosts included)
    are skipped: dry cells there cannot change within a step, and a film thinner than
    h_wet there is *held* (the faces between it and the computed cells are walls, so mass
    is conserved exactly). Rows with nothing active get lo > hi.
    """
    ny_tot, nx_tot = h.shape
    first = np.full(ny_tot, nx_tot, dtype=np.int64)
    last = np.full(ny_tot, -1, dtype=np.int64)
    for j in range(ny_tot):
        for i in range(nx_tot):
            if h[j, i] >= h_wet:
                first[j] = i
                break
        for i in range(nx_tot - 1, -1, -1):
            if h[j, i] >= h_wet:
                last[j] = i
                break
    ny = ny_tot - 2 * GHOST
    for j in range(ny_tot):
        a = nx_tot
        b = -1
        for k in range(j - reach, j + reach + 1):
            kk = k
            if lateral_wrap and (k < GHOST or k >= ny_tot - GHOST):
                kk = GHOST + (k - GHOST) % ny
            if kk < 0 or kk >= ny_tot:
                continue
            a = min(a, first[kk])
            b = max(b, last[kk])
        lo[j] = max(a - reach, GHOST)
        hi[j] = min(b + reach, nx_tot - GHOST - 1)


@njit(cache=True)
def uniform_columns(h, m, n, solid, rep, tol):
    """The first interior column, counted from the inlet, where some interior row differs
    from row ``rep`` in h or m by more than ``tol`` relative, has |n| > tol |m|, or holds
    a solid cell (NX - GHOST if none).

    West of it every row evolves like ``rep``: identical rows with n = 0 make every
    y-face carry the same flux (zero mass and along-slope momentum, the pressure
    0.5 K_y g_n h^2 across, K_y alike in alike rows), so the y-flux differences vanish in
    floating point, under any of the lateral ghost rules.
    """
    ny_tot, nx_tot = h.shape
    for i in range(GHOST, nx_tot - GHOST):
        h_tol = tol * h[rep, i]
        m_tol = tol * abs(m[rep, i])
        for j in range(GHOST, ny_tot - GHOST):
            alike = (abs(n[j, i]) <= m_tol and abs(h[j, i] - h[rep, i]) <= h_tol
                     and abs(m[j, i] - m[rep, i]) <= m_tol)  # False for NaN: never copied over
            if solid[j, i] or not alike:
                return i
    return nx_tot - GHOST


MIRROR, COPY, WRAP = 0, 1, 2
"""Ghost-cell rules for :func:`fill_ghosts`: slip wall, zero gradient, periodic."""


@njit(cache=True, inline="always")
def _ghost_source(rule, side, k, ny):
    """(ghost row, interior row it copies) for ghost layer k of the south (side 0) or north
    (side 1) border of ``ny`` interior rows under ``rule``."""
    if side == 0:
        ghost, mirror, edge, wrapped = GHOST - 1 - k, GHOST + k, GHOST, GHOST + ny - 1 - k
    else:
        ghost, mirror, edge, wrapped = GHOST + ny + k, GHOST + ny - 1 - k, GHOST + ny - 1, GHOST + k
    return ghost, (mirror if rule == MIRROR else (edge if rule == COPY else wrapped))


@njit(cache=True)
def fill_ghost_mask(solid, south, north):
    """The obstacle mask's south and north ghost rows under the ghost rules of the state (the
    mirror of a solid cell is solid, as is its periodic copy)."""
    ny = solid.shape[0] - 2 * GHOST
    for k in range(GHOST):
        for side in range(2):
            ghost, src = _ghost_source(south if side == 0 else north, side, k, ny)
            solid[ghost, :] = solid[src, :]


@njit(cache=True)
def fill_ghosts(U, inlet_rows, fparams, iparams):
    """Boundary conditions as ghost-cell values around the interior of the state ``U``.

    West (x_min): rows with ``inlet_rows`` take the inlet state (``fparams[H_IN, M_IN,
    N_IN]``), the others are a closed gate (mirror); east (x_max): zero gradient; south (y_min)
    and north (y_max): ``iparams[SOUTH]``, ``iparams[NORTH]``, each MIRROR, COPY or WRAP
    (periodic).
    """
    h = U[H]
    m = U[M]
    n = U[N]
    h_in = fparams[P.H_IN]
    m_in = fparams[P.M_IN]
    n_in = fparams[P.N_IN]
    south = iparams[P.SOUTH]
    north = iparams[P.NORTH]
    ny_tot, nx_tot = h.shape
    nx = nx_tot - 2 * GHOST
    ny = ny_tot - 2 * GHOST
    for j in range(ny_tot):
        for k in range(GHOST):
            src, dst = GHOST + k, GHOST - 1 - k
            if inlet_rows[j]:
                h[j, dst] = h_in
                m[j, dst] = m_in
                n[j, dst] = n_in
            else:
                h[j, dst] = h[j, src]
                m[j, dst] = -m[j, src]
                n[j, dst] = n[j, src]
            edge, dst = GHOST + nx - 1, GHOST + nx + k
            h[j, dst] = h[j, edge]
            m[j, dst] = m[j, edge]
            n[j, dst] = n[j, edge]
    for k in range(GHOST):
        for side in range(2):
            rule = south if side == 0 else north
            ghost, src = _ghost_source(rule, side, k, ny)
            sign = -1.0 if rule == MIRROR else 1.0
            for i in range(nx_tot):
                h[ghost, i] = h[src, i]
                m[ghost, i] = m[src, i]
                n[ghost, i] = sign * n[src, i]


@njit(cache=True)
def set_active(U, ws, geom, fparams, iparams):
    """Active column ranges per row of the state ``U`` into ``ws.lo``, ``ws.hi`` (all interior
    cells unless ``iparams[SKIP_DRY]``, see :func:`active_ranges` with h_wet = h_dry and
    ``iparams[REACH]``), and the uniform block: with ``rep = iparams[REP]`` >= 0, the interior
    rows other than ``rep`` start ``reach`` cells west of :func:`uniform_columns` (on
    ``geom.blocked``, ``fparams[UNIFORM_TOL]``; their cells further west are ``ws.copied``
    from ``rep`` after each stage; the two stages of a step see ``reach`` cells). A ghost row
    takes the range of the row its values come from under the south / north rule, so a
    boundary face is a wall exactly where the face it stands for is one. Returns the block's
    end column (GHOST when none)."""
    h = U[H]
    m = U[M]
    n = U[N]
    solid = geom.blocked
    lo = ws.lo
    hi = ws.hi
    copied = ws.copied
    skip_dry = iparams[P.SKIP_DRY] != 0
    h_wet = fparams[P.H_DRY]
    reach = iparams[P.REACH]
    wrap = iparams[P.WRAP] != 0
    south = iparams[P.SOUTH]
    north = iparams[P.NORTH]
    rep = iparams[P.REP]
    tol = fparams[P.UNIFORM_TOL]
    ny_tot, nx_tot = h.shape
    ny = ny_tot - 2 * GHOST
    if skip_dry:
        active_ranges(h, h_wet, reach, wrap, lo, hi)
    else:
        for j in range(ny_tot):
            lo[j] = GHOST
            hi[j] = nx_tot - GHOST - 1
    copied[:] = False
    block_end = GHOST
    if rep >= 0:
        block_end = max(uniform_columns(h, m, n, solid, rep, tol) - reach, GHOST)
        for j in range(GHOST, GHOST + ny):
            if j != rep and lo[j] < block_end:
                lo[j] = block_end
                copied[j] = True
    for k in range(GHOST):
        for side in range(2):
            ghost, src = _ghost_source(south if side == 0 else north, side, k, ny)
            lo[ghost] = lo[src]
            hi[ghost] = hi[src]
    return block_end
