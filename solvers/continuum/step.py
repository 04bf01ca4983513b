"""One time step of the continuum solver, either scheme, as one numba call.

The step fills the ghost cells, chooses the active cells (dry-cell skipping, the
uniform-row block), takes dt from the CFL condition, advances the state with the
chosen scheme (``KP_RK2``: two central-upwind stages, :mod:`solvers.continuum.kernels`;
``MUSCL_HANCOCK``: one predictor-corrector stage, :mod:`solvers.continuum.hancock`)
and accounts the mass through the borders. With Savage-Hutter's earth pressure (``EARTH``)
the step first sets each cell's K (:mod:`solvers.continuum.earth`) from the state it starts
from, frozen over the step's stages.
"""

from __future__ import annotations

from numba import njit

from . import params as P
from .earth import earth_pressure
from .hancock import cut_contents, cut_states, drain_fractions, face_fluxes, limit_draining, predict_faces
from .kernels import GHOST, _set_active, fill_ghosts, rk_update, velocities, wave_speeds, x_fluxes, y_fluxes

__all__ = ["KP_RK2", "MUSCL_HANCOCK", "STAGES", "advance"]

KP_RK2, MUSCL_HANCOCK = 0, 1
"""Scheme codes (the ``SCHEME`` integer parameter)."""
STAGES = {KP_RK2: 2, MUSCL_HANCOCK: 1}
"""Flux evaluations per step of each scheme."""


@njit(cache=True)
def _border_fluxes(fx, fy, lo, hi, copied, rep, use_y, dx, dy):
    """(inflow, outflow) volume rates per unit area factor (m^3/s) through the borders of
    the fluxes just computed; a copied row's inflow is ``rep``'s."""
    ny_tot, nx_tot = lo.shape[0], fx.shape[2] - 1
    g = GHOST
    ny, nx = ny_tot - 2 * g, nx_tot - 2 * g
    inflow = 0.0
    outflow = 0.0
    for j in range(g, g + ny):
        if copied[j]:
            inflow += fx[0, rep, g] * dy
        if lo[j] <= hi[j]:
            if lo[j] == g:
                inflow += fx[0, j, g] * dy
            if hi[j] == g + nx - 1:
                outflow += fx[0, j, g + nx] * dy
    if use_y:
        for face in (g, g + ny):
            sign = 1.0 if face == g + ny else -1.0
            for i in range(max(lo[face - 1], lo[face]), min(hi[face - 1], hi[face]) + 1):
                outflow += sign * fy[0, face, i] * dx
    return inflow, outflow


@njit(cache=True)
def _copy_uniform_block(dst, copied, rep, block_end):
    for j in range(dst.shape[1]):
        if copied[j]:
            dst[:, j, GHOST:block_end] = dst[:, rep, GHOST:block_end]


@njit(cache=True)
def _set_earth_pressure(h, m, n, vel, earth, k_rate, solid, fparams, iparams):
    """Each cell's K_x, K_y into ``earth`` from the state (h, m, n), its ghosts filled; the
    rows' diffusive rates of the switch into ``k_rate`` (see
    :func:`solvers.continuum.earth.earth_pressure`)."""
    velocities(h, m, n, fparams[P.H_DRY], vel[0], vel[1])
    earth_pressure(h, vel[0], vel[1], solid, fparams[P.K_ACT], fparams[P.K_PASS],
                   fparams[P.TAN2_DELTA], fparams[P.K_RAMP], fparams[P.G_N], fparams[P.H_DRY],
                   fparams[P.DX], fparams[P.DY], iparams[P.SOUTH], iparams[P.NORTH],
                   earth[0], earth[1], k_rate)


@njit(cache=True)
def advance(U, U1, U2, vel, earth, k_rate, faces, fx, fy, content, share, drain, rest, row_buffers, lo, hi,
            copied, ax, ay, speed_x, speed_y, bad, out, solid, blocked, alpha, ap_x, ap_y, merge_from,
            merge_to, inlet_rows, fparams, iparams, law_params, dt_max):
    """One time step from ``U`` into ``U2`` (the workspace's arrays, see
    :class:`solvers.continuum.workspace.Workspace`), friction included.

    ``solid`` marks the cells without fluid, ``blocked`` those that are not wholly fluid (the
    uniform-row block ends at them); ``alpha``, ``ap_x``, ``ap_y``, ``merge_from`` and
    ``merge_to`` are the cut-cell geometry (:mod:`solvers.continuum.cutcell`; read only with
    cut cells). ``earth`` (2, NY, NX) holds the cells' K_x, K_y (all 1 and never written unless
    ``iparams[EARTH]``; then set once per step, from ``U``) and ``k_rate`` (NY,) the rows' rates
    of the switch's bulk viscosity. ``fparams`` / ``iparams`` are named by
    :mod:`solvers.continuum.params`. The step is dt = min(cfl / (max(|u|+c)/dx + max(|v|+c)/dy),
    dt_max), and with the earth-pressure switch at most 1 / max(k_rate). Returns dt (0 when nothing
    moves and nothing flows in; then nothing changed), or -1 when a stage produced a
    non-finite or negative thickness (``bad`` holds the cells, ``out[3]`` the stage). Adds
    the step's inflow and outflow volume per unit area factor (m^3) to ``out[0]`` and
    ``out[1]`` and the cells it computed to ``out[2]``.
    """
    theta, g_n, g_x, h_dry = fparams[P.THETA], fparams[P.G_N], fparams[P.G_X], fparams[P.H_DRY]
    dx, dy = fparams[P.DX], fparams[P.DY]
    h_in, m_in, n_in = fparams[P.H_IN], fparams[P.M_IN], fparams[P.N_IN]
    south, north = iparams[P.SOUTH], iparams[P.NORTH]
    use_y, rep, law = iparams[P.USE_Y] != 0, iparams[P.REP], iparams[P.LAW]
    with_k = iparams[P.EARTH] != 0
    kx, ky = earth[0], earth[1]
    h, m, n = U[0], U[1], U[2]
    fill_ghosts(h, m, n, inlet_rows, h_in, m_in, n_in, south, north)
    block_end = _set_active(h, m, n, blocked, iparams[P.SKIP_DRY] != 0, h_dry, iparams[P.REACH],
                            iparams[P.WRAP] != 0, south, north, rep, fparams[P.UNIFORM_TOL],
                            lo, hi, copied)
    if with_k:
        _set_earth_pressure(h, m, n, vel, earth, k_rate, solid, fparams, iparams)
    wave_speeds(h, m, n, lo, hi, h_dry, g_n, kx, ky, ax, ay)
    # a 1D row takes the step of the 2D grid it stands for (|v| + c across), so the
    # reduction reproduces the whole grid's solution
    rate = ax.max() / dx + ay.max() / dy
    if rate == 0.0:
        return 0.0
    dt = min(fparams[P.CFL] / rate, dt_max)
    if with_k and k_rate.max() > 0.0:
        dt = min(dt, 1.0 / k_rate.max())
    ny_tot, nx_tot = h.shape
    for j in range(ny_tot):
        for i in range(nx_tot):
            rest[j, i] = m[j, i] == 0.0 and n[j, i] == 0.0
    inflow = 0.0
    outflow = 0.0
    if iparams[P.SCHEME] == MUSCL_HANCOCK:
        velocities(h, m, n, h_dry, vel[0], vel[1])
        predict_faces(h, vel[0], vel[1], solid, inlet_rows, lo, hi, theta, g_n, g_x, h_dry, dt, dx, dy, use_y,
                      law, law_params, kx, ky, faces)
        cut = iparams[P.CUT] != 0
        face_fluxes(faces, solid, rest, lo, hi, copied, inlet_rows, g_n, kx, ky, use_y, ap_x, ap_y, cut,
                    fx, fy, speed_x, speed_y)
        if drain_fractions(h, fx, fy, lo, hi, solid, alpha, cut, merge_from, merge_to, dt, dx, dy,
                           use_y, share, drain) > 0:
            limit_draining(fx, fy, lo, hi, drain, use_y)
        U2[:] = U
        if cut:
            cut_contents(h, m, n, fx, fy, lo, hi, solid, alpha, ap_x, ap_y, dt, dx, dy, g_x, g_n,
                         h_dry, use_y, kx, ky, content)
            cut_states(content, lo, hi, solid, alpha, merge_from, merge_to, share, dt, g_n, h_dry,
                       law, law_params, U2[0], U2[1], U2[2], bad)
        else:
            rk_update(h, m, n, h, m, n, fx[0], fx[1], fx[2], fy[0], fy[1], fy[2], lo, hi, solid,
                      0.0, 1.0, dt, dx, dy, g_x, g_n, h_dry, use_y, law, law_params,
                      U2[0], U2[1], U2[2], bad)
        if bad.max() >= 0:
            out[3] = 0
            return -1.0
        _copy_uniform_block(U2, copied, rep, block_end)
        inflow, outflow = _border_fluxes(fx, fy, lo, hi, copied, rep, use_y, dx, dy)
    else:
        for stage in range(2):
            src = U if stage == 0 else U1
            dst = U1 if stage == 0 else U2
            a0 = 0.0 if stage == 0 else 0.5
            bs = 1.0 if stage == 0 else 0.5
            hs, ms, ns = src[0], src[1], src[2]
            if stage == 1:
                fill_ghosts(hs, ms, ns, inlet_rows, h_in, m_in, n_in, south, north)
            velocities(hs, ms, ns, h_dry, vel[0], vel[1])
            x_fluxes(hs, vel[0], vel[1], solid, rest, lo, hi, copied, theta, g_n, kx, fx[0], fx[1],
                     fx[2], speed_x)
            if use_y:
                y_fluxes(hs, vel[0], vel[1], solid, rest, lo, hi, theta, g_n, ky, fy[0], fy[1], fy[2],
                         speed_y, row_buffers)
            dst[:] = src
            rk_update(h, m, n, hs, ms, ns, fx[0], fx[1], fx[2], fy[0], fy[1], fy[2], lo, hi, solid,
                      a0, bs, dt, dx, dy, g_x, g_n, h_dry, use_y, law, law_params,
                      dst[0], dst[1], dst[2], bad)
            if bad.max() >= 0:
                out[3] = stage
                return -1.0
            _copy_uniform_block(dst, copied, rep, block_end)
            stage_in, stage_out = _border_fluxes(fx, fy, lo, hi, copied, rep, use_y, dx, dy)
            inflow += 0.5 * stage_in
            outflow += 0.5 * stage_out
    out[0] += dt * inflow
    out[1] += dt * outflow
    cells = 0
    for j in range(GHOST, ny_tot - GHOST):
        if hi[j] >= lo[j]:
            cells += hi[j] - lo[j] + 1
    out[2] += cells
    return dt
