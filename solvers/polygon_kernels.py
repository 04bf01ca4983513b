"""numba kernels of polygon geometry on a rectilinear grid (used by :mod:`solvers.geometry`;
plain Python where numba is not installed, as in a client-only install).

A polygon is given by its vertex coordinates ``vx``, ``vy`` (m, a simple polygon, either
orientation, not closed: the last vertex joins the first). Crossings of a line with the
polygon use the half-open rule (an edge crosses y = Y when exactly one of its ends has
y <= Y), so a line through a vertex counts it once and the even-odd intervals are exact.
"""

from __future__ import annotations

import numpy as np

try:
    from numba import njit
except ImportError:  # a client-only install (no numba): the same kernels in plain Python

    def njit(*args, **kwargs):
        return args[0] if args and callable(args[0]) else (lambda function: function)

__all__ = ["boundary_gap", "cell_areas", "contains_point", "crossings", "fill_mask", "first_self_crossing",
           "line_blocked", "polygon_summary", "segments_meet"]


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


@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def segments_meet(px, py, qx, qy, rx, ry, sx, sy):
    """Whether segments p-q and r-s intersect or touch (collinear ones when their extents overlap)."""
    o1 = _orient(px, py, qx, qy, rx, ry)
    o2 = _orient(px, py, qx, qy, sx, sy)
    o3 = _orient(rx, ry, sx, sy, px, py)
    o4 = _orient(rx, ry, sx, sy, qx, qy)
    if o1 == 0.0 and o2 == 0.0:
        return not (max(px, qx) < min(rx, sx) or max(rx, sx) < min(px, qx)
                    or max(py, qy) < min(ry, sy) or max(ry, sy) < min(py, qy))
    return o1 * o2 <= 0.0 and o3 * o4 <= 0.0


@njit(cache=True)
def first_self_crossing(vx, vy):
    """(a, b), a < b, of the first pair of non-adjacent edges of the polygon that meet, or of
    adjacent edges folding back onto each other; (-1, -1) for a simple polygon. Edge k runs
    from vertex k to vertex k + 1."""
    n = len(vx)
    for a in range(n):
        a1 = (a + 1) % n
        for b in range(a + 1, n):
            b1 = (b + 1) % n
            if b == a + 1 or (a == 0 and b == n - 1):
                eax, eay = vx[a1] - vx[a], vy[a1] - vy[a]
                ebx, eby = vx[b1] - vx[b], vy[b1] - vy[b]
                if eax * eby - eay * ebx == 0.0 and eax * ebx + eay * eby < 0.0:
                    return a, b
            elif segments_meet(vx[a], vy[a], vx[a1], vy[a1], vx[b], vy[b], vx[b1], vy[b1]):
                return a, b
    return -1, -1


@njit(cache=True)
def _point_segment_distance(px, py, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    length2 = ex * ex + ey * ey
    t = 0.0 if length2 == 0.0 else min(max(((px - ax) * ex + (py - ay) * ey) / length2, 0.0), 1.0)
    return np.hypot(px - ax - t * ex, py - ay - t * ey)


@njit(cache=True)
def boundary_gap(ax, ay, bx, by):
    """Distance (m) between the boundaries of polygons a and b; 0 if they cross or touch."""
    n, m = len(ax), len(bx)
    best = np.inf
    for i in range(n):
        i1 = (i + 1) % n
        for j in range(m):
            j1 = (j + 1) % m
            if segments_meet(ax[i], ay[i], ax[i1], ay[i1], bx[j], by[j], bx[j1], by[j1]):
                return 0.0
            best = min(best, _point_segment_distance(ax[i], ay[i], bx[j], by[j], bx[j1], by[j1]),
                       _point_segment_distance(bx[j], by[j], ax[i], ay[i], ax[i1], ay[i1]))
    return best


@njit(cache=True)
def contains_point(vx, vy, px, py):
    """Even-odd test of the point (px, py) against the polygon."""
    inside = False
    n = len(vx)
    for k in range(n):
        k1 = (k + 1) % n
        if (vy[k] <= py) != (vy[k1] <= py):
            if px < vx[k] + (py - vy[k]) / (vy[k1] - vy[k]) * (vx[k1] - vx[k]):
                inside = not inside
    return inside


@njit(cache=True)
def polygon_summary(vx, vy):
    """(k, spread, area) of a vertex list: k the first vertex equal to the next (-1 if none);
    spread the largest |(v_i - v_0) x (v_j - v_0)| over the vertices relative to the extent
    squared, i.e. 0 when all lie on one line; area the signed area (m^2, positive
    counter-clockwise, shoelace about v_0 against cancellation)."""
    n = len(vx)
    first = -1
    for k in range(n):
        if vx[k] == vx[(k + 1) % n] and vy[k] == vy[(k + 1) % n]:
            first = k
            break
    x0, y0 = vx[0], vy[0]
    extent = max(vx.max() - vx.min(), vy.max() - vy.min())
    far = 0
    for k in range(n):
        if abs(vx[k] - x0) + abs(vy[k] - y0) > abs(vx[far] - x0) + abs(vy[far] - y0):
            far = k
    dxf, dyf = vx[far] - x0, vy[far] - y0
    spread = 0.0
    area = 0.0
    for k in range(n):
        ax, ay = vx[k] - x0, vy[k] - y0
        bx, by = vx[(k + 1) % n] - x0, vy[(k + 1) % n] - y0
        area += ax * by - bx * ay
        spread = max(spread, abs(dxf * ay - dyf * ax))
    return first, (spread / (extent * extent) if extent > 0.0 else 0.0), 0.5 * area
