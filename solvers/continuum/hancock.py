"""Numba kernels of the one-stage MUSCL-Hancock scheme (the ``"muscl-hancock"`` scheme).

Unsplit MUSCL-Hancock (van Leer 1979; Toro, *Riemann Solvers and Numerical Methods
for Fluid Dynamics*, ch. 14) for the paper's Eqs. (2)-(6): per cell the primitive
variables (h, u, v) get limited slopes in x and y (the generalised minmod of
:func:`solvers.continuum.numerics.slope`, solid neighbours mirrored), the cell state is
advanced half a step with the quasi-linear equations (both directions, the slope-gravity
source and the basal friction as a non-reversing projection), and the face states of
that half-step state feed the HLL flux (:func:`solvers.continuum.numerics.face_flux`,
whose central-upwind form is HLL with the Davis wave-speed bounds) once per step.
Second order in space and time at Courant numbers up to 1 on the sum of the
directional rates, at a quarter of kp-rk2's flux evaluations per simulated second.

The chute bed is a plane (no topography: the bed slope is the source g sin(zeta) h),
so there is no bed step for a hydrostatic reconstruction to balance. Positivity at
wet/dry fronts: face thicknesses are clipped at 0, and a cell whose outgoing fluxes
would drain more than it holds in one step has them scaled to what it holds (the
draining-time-step limiter of Bollermann, Noelle and Lukacova-Medvid'ova 2011), a
conservative change (the scaled flux is the face's, for both neighbours), so h >= 0
exactly at any Courant number.

The kernels take the step's :class:`~solvers.continuum.fields.Workspace` (``ws``) and
:class:`~solvers.continuum.fields.Geometry` (``geom``) and the parameter arrays of
:mod:`solvers.continuum.params`; the pointwise pieces they share with kp-rk2 are in
:mod:`solvers.continuum.numerics`.
"""

from __future__ import annotations

import math

from numba import njit, prange

from . import params as P
from .fields import H, M, N
from .kernels import GHOST, face_row_fluxes
from .numerics import COULOMB, MU_IB, POULIQUEN, admissible, basal_mu, slope

__all__ = ["cut_contents", "cut_states", "drain_fractions", "face_fluxes", "limit_draining",
           "predict_faces"]


@njit(cache=True, inline="always")
def _neighbour(solid, h, u, v, h0, u0, v0, normal_is_u):
    """State (h, u, v) of a neighbour, or the mirror of the cell's (h0, u0, v0) if it is solid."""
    if solid:
        if normal_is_u:
            return h0, -u0, v0
        return h0, u0, -v0
    return h, u, v


@njit(cache=True, parallel=True, error_model="numpy")
def predict_faces(U, ws, geom, inlet_rows, dt, fparams, iparams, law_params):
    """Half-step face states of the cells around every row's active range.

    ``ws.faces`` (12, NY, NX) receives (h, u, v) on the west (0:3), east (3:6), south (6:9)
    and north (9:12) face of each computed cell, from the thickness of ``U`` and the velocities
    ``ws.vel`` (m, m/s) at the start of the step: the state advanced by dt/2 with the
    quasi-linear equations
    h_t = -(u h_x + h u_x + v h_y + h v_y), u_t = -(u u_x + K_x g_n h_x + v u_y) + g_x,
    v_t = -(u v_x + v v_y + K_y g_n h_y) with the cell's earth-pressure coefficients K_x,
    K_y (``ws.earth``, frozen over the step; 1 when hydrostatic), then basal friction over dt/2
    (law ``iparams[LAW]`` with ``law_params``, projected,
    never reversing), plus or minus half its limited slopes; thicknesses clipped at 0. The inlet's
    ghost cells (``inlet_rows``, west of the interior) hold the imposed state: they are not
    advanced. Solid cells get values too, which no flux reads (a solid side is a mirror).

    Per row, passes over 1-D views from the row's first cell whose bodies select instead of
    branching, so that LLVM vectorises them (see :func:`solvers.continuum.kernels.face_row_fluxes`):
    the half-slopes, the half step (one call per friction law: the law is a constant in it),
    the faces.
    """
    h = U[H]
    u = ws.vel[0]
    v = ws.vel[1]
    solid = geom.solid
    faces = ws.faces
    lo = ws.lo
    hi = ws.hi
    kx = ws.earth[0]
    ky = ws.earth[1]
    theta = fparams[P.THETA]
    g_n = fparams[P.G_N]
    g_x = fparams[P.G_X]
    h_dry = fparams[P.H_DRY]
    dx = fparams[P.DX]
    dy = fparams[P.DY]
    use_y = iparams[P.USE_Y] != 0
    law = iparams[P.LAW]
    ny_tot, nx_tot = h.shape
    half = 0.5 * dt
    rx = dt / dx  # dt/2 times the derivative 2 s / dx of a half-slope s
    ry = dt / dy
    j_first = GHOST - 1 if use_y else GHOST
    j_last = ny_tot - GHOST if use_y else ny_tot - GHOST - 1
    for j in prange(j_first, j_last + 1):
        if use_y:
            jm, jp = max(j - 1, 0), min(j + 1, ny_tot - 1)
            c_lo = min(lo[jm], lo[j], lo[jp]) - 1
            c_hi = max(hi[jm], hi[j], hi[jp]) + 1
        else:
            c_lo, c_hi = lo[j] - 1, hi[j] + 1
        first = max(c_lo, 1)
        w = first - 1  # the first cell's west neighbour: the row's own views start there
        n = min(c_hi, nx_tot - 2) + 1 - first
        inlet_end = GHOST - first if inlet_rows[j] else 0  # cells k < inlet_end are the inlet's
        h_row = h[j, w:]
        u_row = u[j, w:]
        v_row = v[j, w:]
        # the face slots of ws.faces (from the row's first cell): west and east of h, u, v, then
        # south and north; between the passes the east and north slots hold the half-slopes
        # along x and y, the west slots the half-step state
        h_w = faces[0, j, first:]
        u_w = faces[1, j, first:]
        v_w = faces[2, j, first:]
        h_e = faces[3, j, first:]
        u_e = faces[4, j, first:]
        v_e = faces[5, j, first:]
        h_so = faces[6, j, first:]
        u_so = faces[7, j, first:]
        v_so = faces[8, j, first:]
        h_no = faces[9, j, first:]
        u_no = faces[10, j, first:]
        v_no = faces[11, j, first:]
        _half_slopes(n, theta, True, solid[j, w:], h_row, u_row, v_row, h_row[1:], u_row[1:],
                     v_row[1:], solid[j, first + 1:], h[j, first + 1:], u[j, first + 1:],
                     v[j, first + 1:], h_e, u_e, v_e)
        if use_y:
            _half_slopes(n, theta, False, solid[j - 1, first:], h[j - 1, first:], u[j - 1, first:],
                         v[j - 1, first:], h_row[1:], u_row[1:], v_row[1:], solid[j + 1, first:],
                         h[j + 1, first:], u[j + 1, first:], v[j + 1, first:], h_no, u_no, v_no)
        else:
            for k in range(n):
                h_no[k] = 0.0
                u_no[k] = 0.0
                v_no[k] = 0.0
        # the law is a constant in each call: no branch on it in the loop
        if law == COULOMB:
            _half_step(n, COULOMB, law_params, inlet_end, half, rx, ry, g_n, g_x, h_dry,
                       h_row[1:], u_row[1:], v_row[1:], kx[j, first:], ky[j, first:],
                       h_e, u_e, v_e, h_no, u_no, v_no, h_w, u_w, v_w)
        elif law == MU_IB:
            _half_step(n, MU_IB, law_params, inlet_end, half, rx, ry, g_n, g_x, h_dry,
                       h_row[1:], u_row[1:], v_row[1:], kx[j, first:], ky[j, first:],
                       h_e, u_e, v_e, h_no, u_no, v_no, h_w, u_w, v_w)
        else:
            _half_step(n, POULIQUEN, law_params, inlet_end, half, rx, ry, g_n, g_x, h_dry,
                       h_row[1:], u_row[1:], v_row[1:], kx[j, first:], ky[j, first:],
                       h_e, u_e, v_e, h_no, u_no, v_no, h_w, u_w, v_w)
        # the faces, plus or minus the half-slopes: south, north (reading the half-step state in
        # the west slots), then west and east (replacing it); loops over few arrays each, which
        # LLVM vectorises (one loop over all of them needs too many overlap checks)
        for k in range(n):
            h_so[k] = max(h_w[k] - h_no[k], 0.0)
            u_so[k] = u_w[k] - u_no[k]
            v_so[k] = v_w[k] - v_no[k]
        for k in range(n):
            h_no[k] = max(h_w[k] + h_no[k], 0.0)
            u_no[k] = u_w[k] + u_no[k]
            v_no[k] = v_w[k] + v_no[k]
        for k in range(n):
            hp, up, vp = h_w[k], u_w[k], v_w[k]
            sh, su, sv = h_e[k], u_e[k], v_e[k]
            h_w[k] = max(hp - sh, 0.0)
            u_w[k] = up - su
            v_w[k] = vp - sv
            h_e[k] = max(hp + sh, 0.0)
            u_e[k] = up + su
            v_e[k] = vp + sv


@njit(cache=True, inline="always")
def _half_slopes(n, theta, normal_is_u, solid_m, h_m, u_m, v_m, h, u, v, solid_p, h_p, u_p, v_p,
                 sh, su, sv):
    """Half the limited slopes (``sh``, ``su``, ``sv``) of h, u, v of n cells of a row along
    x (``normal_is_u``) or y, from 1-D views from the first cell: the cells (h, u, v), their
    neighbours on the minus side (``*_m``) and plus side (``*_p``), solid ones mirrored."""
    for k in range(n):
        h0, u0, v0 = h[k], u[k], v[k]
        hm, um, vm = _neighbour(solid_m[k], h_m[k], u_m[k], v_m[k], h0, u0, v0, normal_is_u)
        hp, up, vp = _neighbour(solid_p[k], h_p[k], u_p[k], v_p[k], h0, u0, v0, normal_is_u)
        sh[k] = 0.5 * slope(hm, h0, hp, theta)
        su[k] = 0.5 * slope(um, u0, up, theta)
        sv[k] = 0.5 * slope(vm, v0, vp, theta)


@njit(cache=True, inline="always")
def _half_step(n, law, law_params, inlet_end, half, rx, ry, g_n, g_x, h_dry, h, u, v, kx, ky,
               sh, su, sv, th, tu, tv, hp_out, up_out, vp_out):
    """The state of n cells of a row (1-D views from the first cell) advanced by dt/2 = ``half``
    (s) with the quasi-linear equations from their half-slopes (:func:`_half_slopes`;
    ``rx``, ``ry``: dt / dx, dt / dy), then the friction projection (law ``law``); cells
    k < ``inlet_end`` (the inlet's ghost cells) keep their state."""
    for k in range(n):
        h0, u0, v0 = h[k], u[k], v[k]
        hp = h0 - rx * (u0 * sh[k] + h0 * su[k]) - ry * (v0 * th[k] + h0 * tv[k])
        up = u0 - rx * (u0 * su[k] + kx[k] * g_n * sh[k]) - ry * v0 * tu[k] + half * g_x
        vp = v0 - rx * u0 * sv[k] - ry * (v0 * tv[k] + ky[k] * g_n * th[k])
        speed = math.sqrt(up * up + vp * vp)
        loss = half * g_n * basal_mu(law, law_params, h0, speed, g_n)
        scale = 1.0 - loss / speed if loss < speed else 0.0
        if k < inlet_end:
            hp, up, vp = h0, u0, v0
        elif h0 < h_dry:
            up = 0.0
            vp = 0.0
        elif speed > 0.0:
            up *= scale
            vp *= scale
        hp_out[k] = hp
        up_out[k] = up
        vp_out[k] = vp


@njit(cache=True, parallel=True, error_model="numpy")
def face_fluxes(ws, geom, inlet_rows, fparams, iparams):
    """HLL fluxes between the face states ``ws.faces`` through the x-faces and
    (``iparams[USE_Y]``) y-faces of the active cells, times the faces' open fractions
    ``geom.ap_x`` / ``geom.ap_y`` with cut cells (``iparams[CUT]``), with each side's
    earth-pressure coefficient K_x (x-faces) or K_y (y-faces) (``ws.earth``, 1 when hydrostatic).

    x-face i of row j (``ws.fx[:, j, i]``) separates cells i - 1 and i, y-face j of column i
    (``ws.fy[:, j, i]``) rows j - 1 and j; a solid cell on one side makes the face a slip
    wall (mirror state, zero mass flux), faces between two cells at rest are locked (see
    :mod:`solvers.continuum.kernels`), and the faces between computed and held cells are
    walls (except the west end of a ``copied`` row); the west border of a row without inflow
    (``inlet_rows`` False: the closed gate) is a slip wall like an obstacle's face, since the
    half-step predictor does not keep its mirrored ghost cells a mirror (the slope gravity
    acts on both the same way).
    """
    faces = ws.faces
    solid = geom.solid
    rest = ws.rest
    lo = ws.lo
    hi = ws.hi
    copied = ws.copied
    kx = ws.earth[0]
    ky = ws.earth[1]
    fx = ws.fx
    fy = ws.fy
    ap_x = geom.ap_x
    ap_y = geom.ap_y
    g_n = fparams[P.G_N]
    use_y = iparams[P.USE_Y] != 0
    cut = iparams[P.CUT] != 0
    ny_tot, nx_tot = solid.shape
    for j in prange(GHOST, ny_tot - GHOST):
        if lo[j] > hi[j]:
            continue
        c = lo[j] - 1  # faces lo..hi + 1, the first one's west cell c
        n = hi[j] + 2 - lo[j]
        west_wall = lo[j] > GHOST and not copied[j]
        east_wall = hi[j] < nx_tot - GHOST - 1
        face_row_fluxes(n, 1 if west_wall else 0, n - 2 if east_wall else n - 1,
                        -1 if inlet_rows[j] else GHOST - lo[j], solid[j, c:], solid[j, c + 1:],
                        rest[j, c:], rest[j, c + 1:], kx[j, c:], kx[j, c + 1:], g_n,
                        faces[3, j, c:], faces[4, j, c:], faces[5, j, c:],
                        faces[0, j, c + 1:], faces[1, j, c + 1:], faces[2, j, c + 1:],
                        fx[0, j, c + 1:], fx[1, j, c + 1:], fx[2, j, c + 1:])
        if cut:
            _open_fraction(n, ap_x[j, c + 1:], fx[0, j, c + 1:], fx[1, j, c + 1:], fx[2, j, c + 1:])
    if not use_y:
        return
    for j in prange(GHOST, ny_tot - GHOST + 1):
        # along y the normal velocity is v and the tangential one u; a held cell on one side
        # (outside max lo..min hi) makes the face a wall
        c = min(lo[j - 1], lo[j])
        n = max(hi[j - 1], hi[j]) + 1 - c
        face_row_fluxes(n, max(lo[j - 1], lo[j]) - c, min(hi[j - 1], hi[j]) - c, -1,
                        solid[j - 1, c:], solid[j, c:], rest[j - 1, c:], rest[j, c:],
                        ky[j - 1, c:], ky[j, c:], g_n,
                        faces[9, j - 1, c:], faces[11, j - 1, c:], faces[10, j - 1, c:],
                        faces[6, j, c:], faces[8, j, c:], faces[7, j, c:],
                        fy[0, j, c:], fy[2, j, c:], fy[1, j, c:])
        if cut:
            _open_fraction(n, ap_y[j, c:], fy[0, j, c:], fy[1, j, c:], fy[2, j, c:])


@njit(cache=True, inline="always")
def _open_fraction(n, aperture, f_h, f_m, f_n):
    """The fluxes of a row of n faces times the faces' open fractions (1-D views from the
    row's first face)."""
    for k in range(n):
        w = aperture[k]
        f_h[k] *= w
        f_m[k] *= w
        f_n[k] *= w


@njit(cache=True, parallel=True)
def drain_fractions(U, ws, geom, dt, fparams, iparams):
    """Per cell of the state ``U``, min(1, content / (dt * outgoing flux)) into ``ws.drain``:
    the share of its outgoing fluxes (``ws.fx``, ``ws.fy``) it can supply in one step (the
    share is 1 for ghost, held and solid cells). Returns the number of cells below 1.

    With cut cells (``iparams[CUT]``) the content is alpha h (alpha: the fluid fraction), and a
    merged group (:func:`cut_states`) is one cell: its members share the fraction of the group's
    summed content over their summed outgoing fluxes, so a small cell's fluxes are not throttled
    by its own small volume (the group's state stays admissible all the same). ``held`` (NY, NX,
    ``ws.share``) is scratch.
    """
    h = U[H]
    fx = ws.fx
    fy = ws.fy
    lo = ws.lo
    hi = ws.hi
    held = ws.share
    drain = ws.drain
    solid = geom.solid
    alpha = geom.alpha
    merge_from = geom.merge_from
    merge_to = geom.merge_to
    dx = fparams[P.DX]
    dy = fparams[P.DY]
    use_y = iparams[P.USE_Y] != 0
    cut = iparams[P.CUT] != 0
    ny_tot, nx_tot = h.shape
    for j in prange(ny_tot):
        for i in range(nx_tot):
            drain[j, i] = 0.0
            held[j, i] = 0.0
        if j < GHOST or j >= ny_tot - GHOST:
            continue
        for i in range(lo[j], hi[j] + 1):
            if solid[j, i]:
                continue
            out = (max(fx[0, j, i + 1], 0.0) - min(fx[0, j, i], 0.0)) / dx
            if use_y:
                out += (max(fy[0, j + 1, i], 0.0) - min(fy[0, j, i], 0.0)) / dy
            drain[j, i] = dt * out
            held[j, i] = alpha[j, i] * h[j, i] if cut else h[j, i]
    if cut:
        for k in range(merge_from.shape[0]):
            s, t = merge_from[k], merge_to[k]
            js, i_s, jt, it = s // nx_tot, s % nx_tot, t // nx_tot, t % nx_tot
            if lo[js] <= i_s <= hi[js] and lo[jt] <= it <= hi[jt]:
                drain[jt, it] += drain[js, i_s]
                held[jt, it] += held[js, i_s]
                drain[js, i_s] = -1.0 - t  # takes its target's fraction below
    short = 0
    for j in prange(ny_tot):
        for i in range(nx_tot):
            need = drain[j, i]
            if need > held[j, i]:
                drain[j, i] = held[j, i] / need
                short += 1
            elif need >= 0.0:
                drain[j, i] = 1.0
    if cut:
        for k in range(merge_from.shape[0]):
            s, t = merge_from[k], merge_to[k]
            js, i_s, jt, it = s // nx_tot, s % nx_tot, t // nx_tot, t % nx_tot
            if drain[js, i_s] < 0.0:
                drain[js, i_s] = drain[jt, it]
    return short


@njit(cache=True, inline="always")
def _draining_share(mass_flux, drain_minus, drain_plus):
    if mass_flux > 0.0:
        return drain_minus
    if mass_flux < 0.0:
        return drain_plus
    return 1.0


@njit(cache=True, parallel=True)
def limit_draining(ws, iparams):
    """Scale every face's fluxes (``ws.fx``, ``ws.fy``) by the :func:`drain_fractions` share
    (``ws.drain``) of the cell it drains."""
    fx = ws.fx
    fy = ws.fy
    lo = ws.lo
    hi = ws.hi
    drain = ws.drain
    use_y = iparams[P.USE_Y] != 0
    ny_tot = drain.shape[0]
    for j in prange(GHOST, ny_tot - GHOST):
        for i in range(lo[j], hi[j] + 2):
            c = _draining_share(fx[0, j, i], drain[j, i - 1], drain[j, i])
            if c < 1.0:
                fx[0, j, i] *= c
                fx[1, j, i] *= c
                fx[2, j, i] *= c
    if not use_y:
        return
    for j in prange(GHOST, ny_tot - GHOST + 1):
        for i in range(min(lo[j - 1], lo[j]), max(hi[j - 1], hi[j]) + 1):
            c = _draining_share(fy[0, j, i], drain[j - 1, i], drain[j, i])
            if c < 1.0:
                fy[0, j, i] *= c
                fy[1, j, i] *= c
                fy[2, j, i] *= c


@njit(cache=True, inline="always")
def wall_force(hc, u, v, wx, wy, size, gx, gy):
    """The force (x, y; m^3/s^2 per m^2 of cell) of one wall on a cell with thickness ``hc``
    (m) and velocity u, v (m/s): the mirror-state Riemann problem along the wall's normal,
    (wx, wy) minus its outward normal times its length over the cell's area (1/m) and
    ``size`` their length, with pressure gravities gx, gy (K g_n along x and y, m/s^2); see
    :func:`cut_contents`."""
    un = -(u * wx + v * wy) / size
    g_wall = gx if gx == gy else (gx * wx * wx + gy * wy * wy) / (size * size)
    c = math.sqrt(g_wall * hc)
    return ((hc * un * un + 0.5 * gx * hc * hc + (abs(un) + c) * hc * un) * wx,
            (hc * un * un + 0.5 * gy * hc * hc + (abs(un) + c) * hc * un) * wy)


@njit(cache=True, parallel=True)
def cut_contents(U, ws, geom, dt, fparams, iparams):
    """Per active fluid cell, its content after the step before merging and friction: alpha U
    + dt (minus the aperture-weighted flux divergence of ``ws.fx``, ``ws.fy``, plus
    alpha (0, g_x h, 0), plus the wall's pressure force), per unit cell area (m, m^2/s) into
    ``ws.content`` (3, NY, NX).

    The wall's share of the cell's boundary, by the divergence theorem, has the outward
    normal times length -(ap_e - ap_w) dy, -(ap_n - ap_s) dx (``geom.wall``: the imbalances
    over dx, dy and their length, 2D grids); its force is that of the
    mirror-state Riemann problem normal to it (as on a staircase wall face): along x
    h u_n^2 + K_x g_n h^2 / 2 + (|u_n| + c) h u_n times the normal's x-part, along y the same
    with K_y, where u_n is the velocity into the wall and c = sqrt(K_n g_n h) with
    K_n = K_x n_x^2 + K_y n_y^2 (``ws.earth``: the cell's earth-pressure coefficients, 1 when
    hydrostatic). The depth-integrated stress is diag(K_x, K_y) g_n h^2 / 2, so a layer at rest
    stays in balance with the faces' pressures (:func:`wall_force`). A cell whose wall is in
    pieces (``geom.pieces``, a polygon's corner) takes the sum of each piece's force along its
    own normal: the pressures sum to the single normal's, while the dynamic part sees each
    edge's normal velocity (the summed normal would meet an apex head-on).
    """
    h = U[H]
    m = U[M]
    n = U[N]
    fx = ws.fx
    fy = ws.fy
    lo = ws.lo
    hi = ws.hi
    kx = ws.earth[0]
    ky = ws.earth[1]
    content = ws.content
    solid = geom.solid
    alpha = geom.alpha
    wall = geom.wall
    piece_start = geom.piece_start
    pieces = geom.pieces
    dx = fparams[P.DX]
    dy = fparams[P.DY]
    g_x = fparams[P.G_X]
    g_n = fparams[P.G_N]
    h_dry = fparams[P.H_DRY]
    use_y = iparams[P.USE_Y] != 0
    ny_tot, nx_tot = h.shape
    for j in prange(GHOST, ny_tot - GHOST):
        for i in range(lo[j], hi[j] + 1):
            if solid[j, i]:
                continue
            a = alpha[j, i]
            hc = h[j, i]
            dh = -(fx[0, j, i + 1] - fx[0, j, i]) / dx
            dm = -(fx[1, j, i + 1] - fx[1, j, i]) / dx + a * g_x * hc
            dn = -(fx[2, j, i + 1] - fx[2, j, i]) / dx
            if use_y:
                dh -= (fy[0, j + 1, i] - fy[0, j, i]) / dy
                dm -= (fy[1, j + 1, i] - fy[1, j, i]) / dy
                dn -= (fy[2, j + 1, i] - fy[2, j, i]) / dy
            size = wall[2, j, i]
            p0 = piece_start[j * nx_tot + i]
            p1 = piece_start[j * nx_tot + i + 1]
            if hc > h_dry and (size > 0.0 or p0 < p1):
                u = m[j, i] / hc
                v = n[j, i] / hc
                gx, gy = kx[j, i] * g_n, ky[j, i] * g_n
                if p0 == p1:
                    push_x, push_y = wall_force(hc, u, v, wall[0, j, i], wall[1, j, i], size, gx, gy)
                else:  # a corner: each piece along its own normal
                    push_x = push_y = 0.0
                    for k in range(p0, p1):
                        fwx, fwy = wall_force(hc, u, v, pieces[0, k], pieces[1, k], pieces[2, k],
                                              gx, gy)
                        push_x += fwx
                        push_y += fwy
                dm += push_x
                dn += push_y
            content[0, j, i] = a * hc + dt * dh
            content[1, j, i] = a * m[j, i] + dt * dm
            content[2, j, i] = a * n[j, i] + dt * dn


@njit(cache=True, parallel=True)
def cut_states(ws, geom, dt, fparams, iparams, law_params, U_out):
    """New states ``U_out`` from :func:`cut_contents` (``ws.content``): each merging cell's
    content joins its target's, a group's state is its summed content over its summed fluid
    fraction, then the friction projection (impulse dt mu g_n h, law ``iparams[LAW]`` with
    ``law_params``); merging cells take their target's state. A merge whose cells are not both
    active this step is skipped (the small cell then stands alone). ``share`` (NY, NX,
    ``ws.share``) is scratch for the groups' fluid fractions; ``ws.bad[j]`` receives the first
    column of row j with a non-finite or negative thickness."""
    content = ws.content
    lo = ws.lo
    hi = ws.hi
    share = ws.share
    bad = ws.bad
    solid = geom.solid
    alpha = geom.alpha
    merge_from = geom.merge_from
    merge_to = geom.merge_to
    g_n = fparams[P.G_N]
    h_dry = fparams[P.H_DRY]
    law = iparams[P.LAW]
    h_out = U_out[H]
    m_out = U_out[M]
    n_out = U_out[N]
    ny_tot, nx_tot = solid.shape
    for j in range(ny_tot):
        for i in range(nx_tot):
            share[j, i] = alpha[j, i]
    for k in range(merge_from.shape[0]):
        s, t = merge_from[k], merge_to[k]
        js, i_s, jt, it = s // nx_tot, s % nx_tot, t // nx_tot, t % nx_tot
        if lo[js] <= i_s <= hi[js] and lo[jt] <= it <= hi[jt]:
            for q in range(3):
                content[q, jt, it] += content[q, js, i_s]
            share[jt, it] += alpha[js, i_s]
            share[js, i_s] = -1.0  # takes its target's state below
    impulse_per_mu = dt * g_n
    for j in prange(GHOST, ny_tot - GHOST):
        bad[j] = -1
        for i in range(lo[j], hi[j] + 1):
            if solid[j, i]:
                continue
            frac = share[j, i]
            if frac < 0.0:
                continue
            hn = content[0, j, i]
            mn = content[1, j, i]
            nn = content[2, j, i]
            if frac != 1.0:  # a whole cell's content is its state (x / 1 is x exactly)
                hn /= frac
                mn /= frac
                nn /= frac
            hn, mn, nn, ok = admissible(hn, mn, nn, impulse_per_mu, law, law_params, g_n, h_dry)
            if not ok and bad[j] < 0:
                bad[j] = i
            h_out[j, i] = hn
            m_out[j, i] = mn
            n_out[j, i] = nn
    for k in range(merge_from.shape[0]):
        s, t = merge_from[k], merge_to[k]
        js, i_s, jt, it = s // nx_tot, s % nx_tot, t // nx_tot, t % nx_tot
        if share[js, i_s] < 0.0:
            h_out[js, i_s] = h_out[jt, it]
            m_out[js, i_s] = m_out[jt, it]
            n_out[js, i_s] = n_out[jt, it]
