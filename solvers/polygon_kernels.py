"""numba kernels of polygon geometry on a rectilinear grid (used by :mod:`solvers.geometry`).

A polygon is given by its vertex coordinates ``vx``, ``vy`` (m, a simple polygon, either
orientation, not closed: the last vertex joins the first). Crossings of a line with the
polygon use the half-open rule (an edge crosses y = Y when exactly one of its ends has
y <= Y), so a line through a vertex counts it once and the even-odd intervals are exact.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["cell_areas", "crossings", "fill_mask", "line_blocked"]


@njit(cache=True)
def _clip(px, py, n, axis, value, keep_below, ox, oy):
    """Sutherland-Hodgman: the first n vertices (px, py) clipped to the half-plane
    coordinate[axis] <= value (keep_below) or >= value, into (ox, oy); returns the count.
    Exact in area for a simple (also concave) polygon clipped by a half-plane."""
    m = 0
    for k in range(n):
        ax, ay = px[k], py[k]
        bx, by = px[(k + 1) % n], py[(k + 1) % n]
        ca = ax if axis == 0 else ay
        cb = bx if axis == 0 else by
        ina = ca <= value if keep_below else ca >= value
        inb = cb <= value if keep_below else cb >= value
        if ina:
            ox[m] = ax
            oy[m] = ay
            m += 1
        if ina != inb:
            t = (value - ca) / (cb - ca)
            ox[m] = ax + t * (bx - ax)
            oy[m] = ay + t * (by - ay)
            if axis == 0:
                ox[m] = value
            else:
                oy[m] = value
            m += 1
    return m


@njit(cache=True)
def _area(px, py, n, x0, y0):
    """Unsigned area of the first n vertices (shoelace about (x0, y0) against cancellation)."""
    s = 0.0
    for k in range(n):
        ax, ay = px[k] - x0, py[k] - y0
        bx, by = px[(k + 1) % n] - x0, py[(k + 1) % n] - y0
        s += ax * by - bx * ay
    return abs(0.5 * s)


@njit(cache=True)
def cell_areas(vx, vy, x_edges, y_edges, i0, i1, j0, j1, out):
    """Adds to out[j, i] the area (m^2) of the polygon inside cell (j, i), for columns
    i0 <= i < i1 and rows j0 <= j < j1: the polygon clipped to each column's strip, then
    each strip piece to each row's band (exact, corners included)."""
    n = len(vx)
    cap = 2 * n + 8
    ax, ay = np.empty(cap), np.empty(cap)
    bx, by = np.empty(cap), np.empty(cap)
    cx, cy = np.empty(cap), np.empty(cap)
    dx_, dy_ = np.empty(cap), np.empty(cap)
    for i in range(i0, i1):
        m = _clip(vx, vy, n, 0, x_edges[i], False, ax, ay)
        m = _clip(ax, ay, m, 0, x_edges[i + 1], True, bx, by)
        if m < 3:
            continue
        lo, hi = by[0], by[0]
        for k in range(m):
            lo = min(lo, by[k])
            hi = max(hi, by[k])
        for j in range(j0, j1):
            if y_edges[j + 1] <= lo or y_edges[j] >= hi:
                continue
            q = _clip(bx, by, m, 1, y_edges[j], False, cx, cy)
            q = _clip(cx, cy, q, 1, y_edges[j + 1], True, dx_, dy_)
            if q >= 3:
                out[j, i] += _area(dx_, dy_, q, x_edges[i], y_edges[j])


@njit(cache=True)
def crossings(ux, uy, line, out):
    """Sorted coordinates (along the other axis) where the polygon (ux, uy) crosses
    ux = line; returns their count (even)."""
    n = len(ux)
    c = 0
    for k in range(n):
        a, b = ux[k], ux[(k + 1) % n]
        if (a <= line) != (b <= line):
            t = (line - a) / (b - a)
            out[c] = uy[k] + t * (uy[(k + 1) % n] - uy[k])
            c += 1
    out[:c] = np.sort(out[:c])
    return c


@njit(cache=True)
def line_blocked(ux, uy, lines, edges, out):
    """Adds to out[j, k] the length (m) of segment [edges[j], edges[j + 1]] of the line
    u = lines[k] that lies inside the polygon (ux, uy) (the polygon's coordinates named so
    that u is the line's normal axis)."""
    cuts = np.empty(len(ux))
    for k in range(len(lines)):
        c = crossings(ux, uy, lines[k], cuts)
        for p in range(0, c - 1, 2):
            a, b = cuts[p], cuts[p + 1]
            j = max(np.searchsorted(edges, a) - 1, 0)
            while j < len(edges) - 1 and edges[j] < b:
                length = min(b, edges[j + 1]) - max(a, edges[j])
                if length > 0.0:
                    out[j, k] += length
                j += 1


@njit(cache=True)
def fill_mask(vx, vy, x, y, mask):
    """Sets mask[j, i] for the cell centres (x[i], y[j]) inside the polygon (even-odd
    intervals of each row's line y = y[j])."""
    cuts = np.empty(len(vx))
    for j in range(len(y)):
        c = crossings(vy, vx, y[j], cuts)
        for p in range(0, c - 1, 2):
            a, b = cuts[p], cuts[p + 1]
            i = np.searchsorted(x, a, side="right")
            while i < len(x) and x[i] < b:
                mask[j, i] = True
                i += 1
