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

from ..serial import serial_twin
from . import params as P
from .earth import earth_pressure
from .fields import H, M, N
from .hancock import cut_contents, cut_states, drain_fractions, face_fluxes, limit_draining, predict_faces
from .kernels import GHOST, fill_ghosts, rk_update, set_active, velocities, wave_speeds, x_fluxes, y_fluxes

__all__ = ["KP_RK2", "MUSCL_HANCOCK", "STAGES", "advance", "advance_serial"]

KP_RK2, MUSCL_HANCOCK = 0, 1
"""Scheme codes (the ``SCHEME`` integer parameter)."""
STAGES = {KP_RK2: 2, MUSCL_HANCOCK: 1}
"""Flux evaluations per step of each scheme."""


@njit(cache=True)
def _border_fluxes(ws, iparams, fparams):
    """(inflow, outflow) volume rates per unit area factor (m^3/s) through the borders of
    the fluxes just computed (``ws.fx``, ``ws.fy``); a copied row's inflow is the
    representative row's."""
    fx = ws.fx
    fy = ws.fy
    lo = ws.lo
    hi = ws.hi
    copied = ws.copied
    rep = iparams[P.REP]
    use_y = iparams[P.USE_Y] != 0
    dx = fparams[P.DX]
    dy = fparams[P.DY]
    ny_tot, nx_tot = lo.shape[0], fx.shape[2] - 1
    g = GHOST
    ny, nx = ny_tot - 2 * g, nx_tot - 2 * g
    inflow = 0.0
    outflow = 0.0
    for j in range(g, g + ny):
        if copied[j]:
            inflow += fx[H, rep, g] * dy
        if lo[j] <= hi[j]:
            if lo[j] == g:
                inflow += fx[H, j, g] * dy
            if hi[j] == g + nx - 1:
                outflow += fx[H, j, g + nx] * dy
    if use_y:
        for face in (g, g + ny):
            sign = 1.0 if face == g + ny else -1.0
            for i in range(max(lo[face - 1], lo[face]), min(hi[face - 1], hi[face]) + 1):
                outflow += sign * fy[H, face, i] * dx
    return inflow, outflow


@njit(cache=True)
def _copy_uniform_block(dst, copied, rep, block_end):
    for j in range(dst.shape[1]):
        if copied[j]:
            dst[:, j, GHOST:block_end] = dst[:, rep, GHOST:block_end]


@njit(cache=True)
def advance(ws, geom, inlet_rows, fparams, iparams, law_params, dt_max):
    """One time step from ``ws.U`` into ``ws.U2`` (``ws``: the solver's
    :class:`~solvers.continuum.fields.Workspace`), friction included.

    ``geom`` (:class:`~solvers.continuum.fields.Geometry`): ``solid`` marks the cells without
    fluid, ``blocked`` those that are not wholly fluid (the uniform-row block ends at them);
    the cut-cell arrays are read only with cut cells. ``inlet_rows`` (NY,) are the rows the
    inlet feeds this step (none: the closed gate). ``ws.earth`` (2, NY, NX) holds the cells'
    K_x, K_y (all 1 and never written unless ``iparams[EARTH]``; then set once per step, from
    ``ws.U``) and ``ws.k_rate`` (NY,) the rows' rates of the switch's bulk viscosity.
    ``fparams`` / ``iparams`` are named by :mod:`solvers.continuum.params`, ``law_params`` are the
    friction law's (:func:`solvers.continuum.numerics.basal_mu`). The step is dt = min(cfl /
    (max(|u|+c)/dx + max(|v|+c)/dy), dt_max), and with the earth-pressure switch at most
    1 / max(k_rate). Returns dt (0 when nothing moves and nothing flows in; then nothing
    changed), or -1 when a stage produced a non-finite or negative thickness (``ws.bad`` holds
    the cells, ``ws.out[3]`` the stage). Adds the step's inflow and outflow volume per unit
    area factor (m^3) to ``ws.out[0]`` and ``ws.out[1]`` and the cells it computed to
    ``ws.out[2]``.
    """
    U = ws.U
    U1 = ws.U1
    U2 = ws.U2
    lo = ws.lo
    hi = ws.hi
    bad = ws.bad
    out = ws.out
    rep = iparams[P.REP]
    fill_ghosts(U, inlet_rows, fparams, iparams)
    block_end = set_active(U, ws, geom, fparams, iparams)
    velocities(U, fparams[P.H_DRY], ws.vel)
    if iparams[P.EARTH] != 0:
        earth_pressure(U, ws, geom, fparams, iparams)
    wave_speeds(U, ws, fparams)
    # a 1D row takes the step of the 2D grid it stands for (|v| + c across), so the
    # reduction reproduces the whole grid's solution
    rate = ws.ax.max() / fparams[P.DX] + ws.ay.max() / fparams[P.DY]
    if rate == 0.0:
        return 0.0
    dt = min(fparams[P.CFL] / rate, dt_max)
    if iparams[P.EARTH] != 0 and ws.k_rate.max() > 0.0:
        dt = min(dt, 1.0 / ws.k_rate.max())
    m = U[M]
    n = U[N]
    rest = ws.rest
    ny_tot, nx_tot = rest.shape
    for j in range(ny_tot):
        for i in range(nx_tot):
            rest[j, i] = (m[j, i] == 0.0) & (n[j, i] == 0.0)
    inflow = 0.0
    outflow = 0.0
    if iparams[P.SCHEME] == MUSCL_HANCOCK:
        predict_faces(U, ws, geom, inlet_rows, dt, fparams, iparams, law_params)
        face_fluxes(ws, geom, inlet_rows, fparams, iparams)
        if drain_fractions(U, ws, geom, dt, fparams, iparams) > 0:
            limit_draining(ws, iparams)
        U2[:] = U
        if iparams[P.CUT] != 0:
            cut_contents(U, ws, geom, dt, fparams, iparams)
            cut_states(ws, geom, dt, fparams, iparams, law_params, U2)
        else:
            rk_update(U, U, 0.0, 1.0, dt, ws, geom, fparams, iparams, law_params, U2)
        if bad.max() >= 0:
            out[3] = 0
            return -1.0
        _copy_uniform_block(U2, ws.copied, rep, block_end)
        inflow, outflow = _border_fluxes(ws, iparams, fparams)
    else:
        for stage in range(2):
            src = U if stage == 0 else U1
            dst = U1 if stage == 0 else U2
            a0 = 0.0 if stage == 0 else 0.5
            bs = 1.0 if stage == 0 else 0.5
            if stage == 1:
                fill_ghosts(src, inlet_rows, fparams, iparams)
                velocities(src, fparams[P.H_DRY], ws.vel)
            x_fluxes(src, ws, geom, fparams)
            if iparams[P.USE_Y] != 0:
                y_fluxes(src, ws, geom, fparams)
            dst[:] = src
            rk_update(U, src, a0, bs, dt, ws, geom, fparams, iparams, law_params, dst)
            if bad.max() >= 0:
                out[3] = stage
                return -1.0
            _copy_uniform_block(dst, ws.copied, rep, block_end)
            stage_in, stage_out = _border_fluxes(ws, iparams, fparams)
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


advance_serial = serial_twin(advance)
""":func:`advance` compiled without threads (:func:`solvers.serial.serial_twin`), the same
step bit for bit: the step of a solver on one thread (its grid below ``SERIAL_CELLS``) and of
every scene of a :class:`~solvers.continuum.batch.SolverBatch` (threads over scenes)."""
