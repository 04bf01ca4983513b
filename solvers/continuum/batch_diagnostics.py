"""Flow diagnostics of a continuum scene in compiled code, for one solver or a batch of scenes.

:func:`diagnose_one` computes, for a scene (one solver's, or each of a
:class:`~solvers.continuum.batch.SolverBatch`'s in
:func:`~solvers.continuum.batch_readings.read_scenes`), what
:meth:`ContinuumSolver.diagnostics` reads from its state with
:func:`solvers.diagnostics.flow_diagnostics` and :func:`~solvers.diagnostics.mean_speeds`
(shock on the primary obstacle's stagnation line, upstream window, granular vacuum
connected to the obstacle's downstream rim, front, V_pa, V_pa_wet) with the same
operations in the same order, so the numbers are bit for bit the solver's: the 4-neighbour
vacuum region is a flood fill from the rim cells (the union of the connected components
``scipy.ndimage.label`` finds there), and every mean is numpy's pairwise sum
(:func:`pairwise_sum`) divided by the count. Scene-constant inputs (the rim mask, the
stagnation line, g cos(zeta)) come from :func:`scene_inputs`; the masses stay the
solver's own (:meth:`ContinuumSolver.mass` and its bookkeeping).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import ndimage

from ..diagnostics import FOOT_SCALE, UPSTREAM_TOLERANCE, VACUUM_THICKNESS, obstacle_mask
from ..geometry import stagnation
from .kernels import GHOST, mean_speed

__all__ = ["FLOW_NAMES", "MODES", "diagnose_one", "pairwise_sum", "scene_inputs"]

FLOW_NAMES = ("h1", "u1", "Fr1", "h2", "h2_theory", "ssd_over_d", "x_shock", "ssd_mid_over_d",
              "ssd_foot_over_d", "x_foot", "h1_upstream", "u1_upstream", "Fr1_upstream",
              "h2_theory_upstream", "x_upstream_start", "x_upstream_end", "vacuum_area",
              "vacuum_length", "vacuum_open", "front_x", "V_pa", "V_pa_wet")
"""Columns of :func:`diagnose_one`'s output, in the order ``diagnostics()`` lists them."""
MODES = {"full": 0, "half": 1, "1d": 2}
"""Compute-grid modes (:class:`~solvers.continuum.grid.ComputeGrid`) as kernel codes."""

F_OBSTACLE, F_YC, F_FRONT, F_WIDTH, F_REAR, F_GN, F_HDRY, F_LENGTH, F_CHUTE_W, F_XMIN, \
    F_VAC, F_FOOT, F_TOL = range(13)
"""Slots of a scene's float parameters (:func:`scene_inputs`)."""
I_MODE, I_NY, I_NX, I_GHOST = range(4)
"""Slots of a scene's integer parameters."""


@njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's pairwise sum of at most 128 values: 8 partial sums, then the remainder."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def pairwise_sum(a, lo, n):
    """Sum of ``a[lo:lo + n]`` exactly as numpy's ``add.reduce`` of a contiguous float64 array
    computes it: blocks of at most 128 values (:func:`_block_sum`), above that the sum of
    the two halves (the first a multiple of 8 long), here without recursion (an explicit
    stack: numba's cache does not hold recursive functions safely)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    depth = 64
    node_lo = np.empty(depth, dtype=np.int64)
    node_n = np.empty(depth, dtype=np.int64)
    stage = np.zeros(depth, dtype=np.int64)
    values = np.empty(depth)
    top, nvalues = 0, 0
    node_lo[0], node_n[0], stage[0] = lo, n, 0
    while top >= 0:
        first, count = node_lo[top], node_n[top]
        if count <= 128:
            values[nvalues] = _block_sum(a, first, count)
            nvalues += 1
            top -= 1
            continue
        half = count // 2
        half -= half % 8
        if stage[top] == 0:
            stage[top] = 1
            node_lo[top + 1], node_n[top + 1], stage[top + 1] = first, half, 0
            top += 1
        elif stage[top] == 1:
            stage[top] = 2
            node_lo[top + 1], node_n[top + 1], stage[top + 1] = first + half, count - half, 0
            top += 1
        else:
            nvalues -= 1
            values[nvalues - 1] = values[nvalues - 1] + values[nvalues]
            top -= 1
    return values[0]


@njit(cache=True)
def _source(j, ny, mode):
    """(computed row, sign of the cross-slope component) of whole-width row ``j``."""
    if mode == 2:
        return 0, 1.0
    if mode == 1 and j >= ny:
        return 2 * ny - 1 - j, -1.0
    return j, 1.0


@njit(cache=True)
def _velocity(h, q, h_dry):
    return q / h if h > h_dry else 0.0


@njit(cache=True)
def _centre_line(h, u, v, fp, ip, y, hc, sc):
    """Thickness ``hc`` and speed ``sc`` per column on the line y = yc (linear in y)."""
    mode, ny, nx, g = ip[I_MODE], ip[I_NY], ip[I_NX], ip[I_GHOST]
    ny_full = len(y)
    h_dry = fp[F_HDRY]
    j, w = 0, 0.0
    if ny_full > 1:
        j = min(max(np.searchsorted(y, fp[F_YC]) - 1, 0), ny_full - 2)
        w = min(max((fp[F_YC] - y[j]) / (y[j + 1] - y[j]), 0.0), 1.0)
    ja, sa = _source(j, ny, mode)
    jb, sb = _source(min(j + 1, ny_full - 1), ny, mode)
    for i in range(nx):
        ha, hb = h[ja + g, i + g], h[jb + g, i + g]
        ua, ub = _velocity(ha, u[ja + g, i + g], h_dry), _velocity(hb, u[jb + g, i + g], h_dry)
        va = _velocity(ha, sa * v[ja + g, i + g], h_dry)
        vb = _velocity(hb, sb * v[jb + g, i + g], h_dry)
        if ny_full == 1:
            hc[i], sc[i] = ha, math.hypot(ua, va)
        else:
            hc[i] = (1.0 - w) * ha + w * hb
            sc[i] = math.hypot((1.0 - w) * ua + w * ub, (1.0 - w) * va + w * vb)


@njit(cache=True)
def _shock(hc, sc, x, fp, out):
    """:func:`solvers.diagnostics._jump` and ``_upstream`` on one centre line into ``out``."""
    nx = len(x)
    x_front, width = fp[F_FRONT], fp[F_WIDTH]
    dx = x[1] - x[0] if nx > 1 else 0.0
    i2 = -1
    for i in range(nx):
        if x[i] < x_front and x[i] >= x_front - 2.0 * width and (i2 < 0 or hc[i] > hc[i2]):
            i2 = i
    if i2 < 0:
        return
    h2 = hc[i2]
    if h2 < fp[F_VAC]:
        return
    i_s = i2
    while i_s > 0 and hc[i_s] >= 0.5 * h2:
        i_s -= 1
    i1 = i_s
    drop = dx / fp[F_FOOT]
    while i1 > 0 and hc[i1 - 1] < hc[i1] * (1.0 - drop):
        i1 -= 1
    h1 = hc[i1]
    out[3] = h2
    if i_s == 0 or h1 <= 0.0:
        return
    u1 = sc[i1]
    fr1 = u1 / math.sqrt(fp[F_GN] * h1)
    h_mid = 0.5 * (h1 + h2)
    k = i1
    while hc[k + 1] < h_mid:
        k += 1
    frac = (h_mid - hc[k]) / (hc[k + 1] - hc[k])
    x_s = x[k] + frac * (x[k + 1] - x[k])
    x_foot = x[i1] + 0.5 * dx
    ssd = (x_front - x_s) / width
    out[0], out[1], out[2] = h1, u1, fr1
    out[4] = h1 * (0.5 * (math.sqrt(1.0 + 8.0 * fr1 * fr1) - 1.0))
    out[5], out[6], out[7] = ssd, x_s, ssd
    out[8], out[9] = (x_front - x_foot) / width, x_foot
    end = i_s + 1
    vac = fp[F_VAC]
    peak = -1
    for i in range(end):
        if hc[i] >= vac and (peak < 0 or sc[i] > sc[peak]):
            peak = i
    if peak < 0:
        return
    floor = (1.0 - fp[F_TOL]) * sc[peak]
    a = b = peak
    while a > 0 and sc[a - 1] >= floor and hc[a - 1] >= vac:
        a -= 1
    while b + 1 < end and sc[b + 1] >= floor and hc[b + 1] >= vac:
        b += 1
    h1u = pairwise_sum(hc, a, b - a + 1) / (b - a + 1)
    u1u = pairwise_sum(sc, a, b - a + 1) / (b - a + 1)
    fr1u = u1u / math.sqrt(fp[F_GN] * h1u)
    out[10], out[11], out[12] = h1u, u1u, fr1u
    out[13] = h1u * (0.5 * (math.sqrt(1.0 + 8.0 * fr1u * fr1u) - 1.0))
    out[14], out[15] = x[a] - 0.5 * dx, x[b] + 0.5 * dx


@njit(cache=True)
def _scene(U, x, y, solid, fluid, rim, fp, ip, out, hc, sc, speeds, stack, seen):
    """Every :data:`FLOW_NAMES` value of one scene into ``out`` (NaN where undefined)."""
    mode, ny, nx, g = ip[I_MODE], ip[I_NY], ip[I_NX], ip[I_GHOST]
    h, m, n = U[0], U[1], U[2]
    ny_full = len(y)
    vac, h_dry = fp[F_VAC], fp[F_HDRY]
    out[:] = np.nan
    dx_front = x[1] - x[0] if nx > 1 else fp[F_LENGTH]
    dy = y[1] - y[0] if ny_full > 1 else fp[F_CHUTE_W]
    if fp[F_OBSTACLE] > 0.0:
        _centre_line(h, m, n, fp, ip, y, hc, sc)
        _shock(hc, sc, x, fp, out)
        count, far = 0, -np.inf
        top = 0
        for j in range(ny_full):
            for i in range(nx):
                seen[j, i] = False
                if rim[j, i]:
                    js, _ = _source(j, ny, mode)
                    if h[js + g, i + g] < vac and not solid[j, i]:
                        seen[j, i] = True
                        stack[top, 0], stack[top, 1] = j, i
                        top += 1
        reaches_outflow = False
        while top > 0:
            top -= 1
            j, i = stack[top, 0], stack[top, 1]
            count += 1
            far = max(far, x[i])
            reaches_outflow = reaches_outflow or i == nx - 1
            for dj, di in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                jj, ii = j + dj, i + di
                if 0 <= jj < ny_full and 0 <= ii < nx and not seen[jj, ii] and not solid[jj, ii]:
                    js, _ = _source(jj, ny, mode)
                    if h[js + g, ii + g] < vac:
                        seen[jj, ii] = True
                        stack[top, 0], stack[top, 1] = jj, ii
                        top += 1
        if count == 0:
            out[16], out[17], out[18] = 0.0, 0.0, 0.0
        else:
            out[16] = count * dx_front * dy
            out[17] = max(0.0, far + 0.5 * dx_front - fp[F_REAR])
            out[18] = 1.0 if reaches_outflow else 0.0
    last = -1
    wet = 0
    for j in range(ny_full):
        js, sign = _source(j, ny, mode)
        for i in range(nx):
            hj = h[js + g, i + g]
            if hj >= vac:
                last = max(last, i)
                if not solid[j, i]:
                    speeds[wet] = math.hypot(_velocity(hj, m[js + g, i + g], h_dry),
                                             _velocity(hj, sign * n[js + g, i + g], h_dry))
                    wet += 1
    out[19] = x[last] + 0.5 * dx_front if last >= 0 else fp[F_XMIN]
    interior = (slice(g, g + ny), slice(g, g + nx))
    out[20] = mean_speed(h[interior], m[interior], n[interior], fluid, h_dry)
    out[21] = pairwise_sum(speeds, 0, wet) / wet if wet else 0.0


@njit(cache=True)
def diagnose_one(U, x, y, solid, fluid, rim, fparams, iparams, out):
    """:data:`FLOW_NAMES` of one scene into ``out``: its state ``U`` (3, ny + 2 ghosts,
    nx + 2 ghosts), the cell centres ``x`` (nx,) and whole-width ``y`` (ny_full,), m, the
    whole-width ``solid`` and computed ``fluid`` masks, the vacuum seed cells ``rim`` (whole
    width); ``fparams`` and ``iparams``: :func:`scene_inputs`."""
    nx = len(x)
    ny_full = len(y)
    _scene(U, x, y, solid, fluid, rim, fparams, iparams, out, np.empty(nx), np.empty(nx),
           np.empty(ny_full * nx), np.empty((ny_full * nx, 2), dtype=np.int64),
           np.empty((ny_full, nx), dtype=np.bool_))


def scene_inputs(grid, scene, h_dry: float, fluid_computed: np.ndarray,
                 fluid_full: np.ndarray) -> tuple:
    """(x, y, solid, fluid, rim, fparams, iparams) of a continuum scene for
    :func:`diagnose_one`: its compute ``grid``'s cell centres, the whole-width solid and
    computed fluid masks, the rim of the primary obstacle (fluid-side 4-neighbours of its
    cells downstream of its middle) and the scalars of the readings (``h_dry``, m)."""
    x, y = grid.x, grid.full_y
    solid = ~fluid_full
    fp = np.zeros(13)
    rim = np.zeros(solid.shape, dtype=bool)
    if scene.obstacles:
        st = stagnation(scene.obstacles[0])
        body = obstacle_mask(x, y, scene, only=0)
        X, _ = np.meshgrid(x, y)
        rim = ndimage.binary_dilation(body) & ~body & (X > st.x_mid)
        fp[[F_OBSTACLE, F_YC, F_FRONT, F_WIDTH, F_REAR]] = 1.0, st.y_line, st.x_front, st.width, st.x_rear
    c = scene.chute
    fp[F_GN] = c.g * math.cos(c.zeta)
    fp[[F_HDRY, F_LENGTH, F_CHUTE_W, F_XMIN]] = h_dry, c.length, c.width, c.x_min
    fp[[F_VAC, F_FOOT, F_TOL]] = VACUUM_THICKNESS, FOOT_SCALE, UPSTREAM_TOLERANCE
    ip = np.array([MODES[grid.mode], grid.ny, grid.nx, GHOST], dtype=np.int64)
    return x, y, solid, fluid_computed, rim, fp, ip
