"""Contacts of DEM spheres with vertical polygonal prisms: faces, vertical edges, bins.

A prism is a vertical prism of unbounded height over a simple polygon (convex or not),
vertices counter-clockwise. Its *features* are its faces (the open segments between
consecutive vertices) and the vertical edges at its convex vertices. A sphere of radius r
centred at P (its x, y) touches

* face j (from v_j to v_j+1, outward normal o_j) when the foot of P lies strictly inside
  the segment, 0 < (P - v_j) . d_j < L_j, and 0 <= gap = (P - v_j) . o_j < r: the contact
  normal is -o_j, never that of the extended face plane;
* the edge at a convex vertex v_j when P lies in the vertex's exterior normal cone
  ((P - v_j-1) . d_j-1 >= L_j-1 and (P - v_j) . d_j <= 0) and |P - v_j| < r: the normal
  points from P to the edge (a sphere at a corner meets the vertical line, not a plane).

These regions tile the outside of a convex polygon, so a sphere touches a convex prism at
most once, and the force is continuous as the contact moves from a face onto an edge and
the next face. At a reflex vertex (interior angle > 180 degrees) the two faces' regions
overlap: a sphere wedged in the notch touches both, at two contact points, and both count,
unless the sphere contains the reflex vertex: then its two overlap caps intersect (they share
the notch's corner) and only the face with the smaller gap counts (the lower face index on a
tie), so a sphere at a shallow reflex corner is not pushed twice. Reflex vertices carry no edge
feature (no exterior point has them as nearest point).

Every contact takes the wall law of the planes (:func:`solvers.dem.walls.wall_response`)
with R* = r on faces and edges (a sharp edge has no curvature radius; with the plane's R*
a face and an edge impact alike). Tangential history lives in ``PRISM_SLOTS`` wall columns
per particle after the planes and cylinders, each keyed (``wkey``) by the feature it
belongs to (feature id + 1, 0 empty): a contact keeps its slot while it stays on the same
feature and inherits a slot of the same prism when it moves onto another feature (face to
edge to face), so the tangential spring is carried round corners; slots of contacts that
ended are cleared.

Neighbour search: features are binned on a uniform grid of squares of side
``2 reach`` (reach = the largest particle radius) over the prisms' bounding box grown by
reach; a feature is listed in every bin whose square lies within ``reach`` of it
(conservatively: centre within reach + half diagonal). A sphere tests only the features of
its own bin. Building costs O(F + B + M) for F features, B bins, M entries; a force
evaluation costs O(1) per particle away from prisms and O(k) near them, k the features
listed in its bin (bounded by the polygons' vertex density, not by their number): the cost
per step does not grow with the number of obstacles.
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Sequence

import numpy as np
from numba import njit

from .walls import PrismWall, wall_response

__all__ = ["MAX_BINS", "PRISM_SLOTS", "PrismArrays", "brute_force_features", "feature_contact",
           "features_near", "polygon_gaps", "prism_arrays", "prism_forces",
           "prism_walls_from_polygons"]

PRISM_SLOTS = 6
"""Prism contacts a particle may hold at once (wall columns after planes and cylinders)."""

MAX_BINS = 1 << 22
"""The bin side grows beyond 2 reach when the prisms' bounding box would need more bins."""

PrismArrays = namedtuple("PrismArrays", ["vert", "nxt", "prv", "face", "convex", "prism",
                                         "mu", "mu_r", "grid", "start", "items", "slots"])
"""Prisms as the kernels take them (V vertices of all polygons, Q prisms, B bins):
vert (V, 2) x, y (m), counter-clockwise per polygon; nxt, prv (V,) the next and previous
vertex of the same polygon; face (V, 5) of the face from vertex j to nxt[j]: unit direction
(2), length (m), unit outward normal (2); convex (V,) 1 at convex (or straight) vertices;
prism (V,) the polygon's index; mu, mu_r (Q,) sliding and rolling friction; grid (5,) bin
origin x, y (m), side (m), columns, rows; start (B + 1,) CSR offsets into items (M,) of
feature ids (2 j face j, 2 j + 1 edge at vertex j); slots: PRISM_SLOTS, or 0 without prisms."""


def prism_walls_from_polygons(polygons: Sequence, friction: float | None = None,
                              rolling_friction: float | None = None,
                              labels: Sequence[str] | None = None) -> list[PrismWall]:
    """A :class:`solvers.dem.walls.PrismWall` per polygon of ``polygons`` (each (n, 2)
    vertices, m), with the material's wall friction unless ``friction`` and
    ``rolling_friction`` are given; ``labels`` name them in errors (default ``prism k``)."""
    labels = [f"prism {k}" for k in range(len(polygons))] if labels is None else labels
    return [PrismWall(tuple(map(tuple, np.asarray(v, dtype=np.float64).tolist())), friction,
                      rolling_friction, label) for v, label in zip(polygons, labels, strict=True)]


def polygon_gaps(points: np.ndarray, vertices) -> np.ndarray:
    """Signed distance (m) of each of ``points`` ((m, 2) x, y) to the polygon ``vertices``:
    positive outside, negative inside (even-odd rule)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(vertices, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    e = b - a
    rel = p[:, None, :] - a[None, :, :]
    t = np.clip((rel * e).sum(axis=2) / (e * e).sum(axis=1), 0.0, 1.0)
    dist = np.hypot(*np.moveaxis(rel - t[..., None] * e, 2, 0)).min(axis=1)
    y = p[:, 1, None]
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    x_at = a[:, 0] + (y - a[:, 1]) * e[:, 0] / np.where(e[:, 1] == 0.0, 1.0, e[:, 1])
    inside = (crosses & (p[:, 0, None] < x_at)).sum(axis=1) % 2 == 1
    return np.where(inside, -dist, dist)


def _oriented(vertices: np.ndarray, k: int) -> np.ndarray:
    """Polygon k's vertices, checked, counter-clockwise."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError(f"prism {k}: vertices must be an (n >= 3, 2) array of x, y in m, "
                         f"got shape {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"prism {k}: vertices must be finite")
    step = np.roll(v, -1, axis=0) - v
    if (np.hypot(step[:, 0], step[:, 1]) == 0.0).any():
        raise ValueError(f"prism {k}: two consecutive vertices coincide (a face of zero length)")
    area = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    if not abs(area) > 0.0:
        raise ValueError(f"prism {k}: the polygon has zero area")
    return v if area > 0.0 else v[::-1].copy()


def prism_arrays(polygons: Sequence[np.ndarray], mu: Sequence[float], mu_r: Sequence[float],
                 reach: float) -> PrismArrays:
    """The kernels' :data:`PrismArrays` of ``polygons`` (each (n, 2), m, simple, either
    orientation) with friction ``mu``, ``mu_r`` per prism; ``reach`` (m) is the largest
    particle radius (sizes the bins)."""
    polys = [_oriented(v, k) for k, v in enumerate(polygons)]
    counts = np.array([len(v) for v in polys], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    n_vert = int(offsets[-1])
    vert = np.concatenate(polys) if polys else np.zeros((0, 2))
    prism = np.repeat(np.arange(len(polys), dtype=np.int64), counts)
    local = np.arange(n_vert, dtype=np.int64) - offsets[prism] if n_vert else np.zeros(0, np.int64)
    nxt = offsets[prism] + (local + 1) % counts[prism] if n_vert else local
    prv = offsets[prism] + (local - 1) % counts[prism] if n_vert else local
    step = vert[nxt] - vert
    length = np.hypot(step[:, 0], step[:, 1])
    d = step / length[:, None] if n_vert else step
    face = np.column_stack([d, length, d[:, 1], -d[:, 0]]) if n_vert else np.zeros((0, 5))
    d_in = d[prv]
    convex = ((d_in[:, 0] * d[:, 1] - d_in[:, 1] * d[:, 0]) >= 0.0).astype(np.int8)
    slots = PRISM_SLOTS if polys else 0
    if polys:
        if not (math.isfinite(reach) and reach > 0.0):
            raise ValueError(f"prism walls need the largest particle radius reach > 0 m, got {reach}")
        lo, hi = vert.min(axis=0) - reach, vert.max(axis=0) + reach
        side = 2.0 * reach
        span = hi - lo
        while np.prod(np.floor(span / side) + 1.0) > MAX_BINS:
            side *= 2.0
        cols, rows = (np.floor(span / side) + 1.0).astype(np.int64)
        grid = np.array([lo[0], lo[1], side, cols, rows], dtype=np.float64)
        start, items = _bin_features(vert, nxt, convex, grid, float(reach))
    else:
        grid = np.zeros(5)
        start, items = np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return PrismArrays(vert, nxt.astype(np.int64), prv.astype(np.int64), face, convex, prism,
                       np.asarray(mu, dtype=np.float64), np.asarray(mu_r, dtype=np.float64),
                       grid, start, items, slots)


@njit(cache=True)
def _segment_distance(px, py, ax, ay, bx, by):
    """Distance from (px, py) to the closed segment a-b, m."""
    ex, ey = bx - ax, by - ay
    t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(px - ax - t * ex, py - ay - t * ey)


def _bin_features(vert, nxt, convex, grid, reach):
    """CSR bins of the features within ``reach`` of each bin square (a counting pass, then a
    filling pass); returns (start (B + 1,), items (M,))."""
    start = np.zeros(int(grid[3]) * int(grid[4]) + 1, dtype=np.int64)
    _visit_bins(vert, nxt, convex, grid, reach, start, start, False)
    np.cumsum(start, out=start)
    items = np.zeros(int(start[-1]), dtype=np.int64)
    _visit_bins(vert, nxt, convex, grid, reach, start[:-1].copy(), items, True)
    return start, items


@njit(cache=True)
def _visit_bins(vert, nxt, convex, grid, reach, cursor, out, fill):
    """Each feature's bins: counted into ``out[b + 1]``, or (``fill``) its id written at
    ``out[cursor[b]]``."""
    x0, y0, side = grid[0], grid[1], grid[2]
    cols, rows = int(grid[3]), int(grid[4])
    margin = reach + 0.5 * math.sqrt(2.0) * side
    for j in range(vert.shape[0]):
        for kind in range(2):
            if kind == 1 and convex[j] == 0:
                continue
            ax, ay = vert[j, 0], vert[j, 1]
            bx, by = ax, ay
            if kind == 0:
                bx, by = vert[nxt[j], 0], vert[nxt[j], 1]
            c0 = max(int((min(ax, bx) - reach - x0) / side), 0)
            c1 = min(int((max(ax, bx) + reach - x0) / side), cols - 1)
            r0 = max(int((min(ay, by) - reach - y0) / side), 0)
            r1 = min(int((max(ay, by) + reach - y0) / side), rows - 1)
            for r in range(r0, r1 + 1):
                for c in range(c0, c1 + 1):
                    cx, cy = x0 + (c + 0.5) * side, y0 + (r + 0.5) * side
                    if kind == 0:
                        dist = _segment_distance(cx, cy, ax, ay, bx, by)
                    else:
                        dist = math.hypot(cx - ax, cy - ay)
                    if dist <= margin:
                        b = r * cols + c
                        if fill:
                            out[cursor[b]] = 2 * j + kind
                            cursor[b] += 1
                        else:
                            out[b + 1] += 1


@njit(cache=True, inline="always")
def _bin_of(x, y, grid):
    """The bin holding (x, y), or -1 outside the bins."""
    side = grid[2]
    if side <= 0.0:
        return -1
    fc = (x - grid[0]) / side
    fr = (y - grid[1]) / side
    if not (0.0 <= fc < grid[3] and 0.0 <= fr < grid[4]):
        return -1
    return int(fr) * int(grid[3]) + int(fc)


@njit(cache=True, inline="always")
def _face_gap(j, x, y, r, vert, face):
    """Gap (m) of a sphere of radius r at (x, y) to face j, or -1 when its foot is outside
    the open face or the gap is outside [0, r)."""
    ex, ey = x - vert[j, 0], y - vert[j, 1]
    t = ex * face[j, 0] + ey * face[j, 1]
    if not (0.0 < t < face[j, 2]):
        return -1.0
    gap = ex * face[j, 3] + ey * face[j, 4]
    if not (0.0 <= gap < r):
        return -1.0
    return gap


@njit(cache=True, inline="always")
def feature_contact(g, x, y, r, vert, nxt, prv, face, convex):
    """Contact of a sphere of radius r (m) at (x, y) with feature ``g`` of the prisms
    (fields of :data:`PrismArrays`): (gap (m), unit normal from the sphere to the wall (nx,
    ny)); gap -1 when they do not touch (see the module docstring for the faces, edges and
    reflex corners)."""
    j = g >> 1
    if g & 1 == 0:
        gap = _face_gap(j, x, y, r, vert, face)
        if gap < 0.0:
            return -1.0, 0.0, 0.0
        for end in range(2):
            v = j if end == 0 else nxt[j]
            other = prv[j] if end == 0 else nxt[j]
            if convex[v] != 0:
                continue
            dx, dy = x - vert[v, 0], y - vert[v, 1]
            if dx * dx + dy * dy >= r * r:
                continue
            gap_o = _face_gap(other, x, y, r, vert, face)
            if gap_o >= 0.0 and (gap_o < gap or (gap_o == gap and other < j)):
                return -1.0, 0.0, 0.0
        return gap, -face[j, 3], -face[j, 4]
    if convex[j] == 0:
        return -1.0, 0.0, 0.0
    p = prv[j]
    ex, ey = x - vert[j, 0], y - vert[j, 1]
    if ex * face[j, 0] + ey * face[j, 1] > 0.0:
        return -1.0, 0.0, 0.0
    if (x - vert[p, 0]) * face[p, 0] + (y - vert[p, 1]) * face[p, 1] < face[p, 2]:
        return -1.0, 0.0, 0.0
    rho2 = ex * ex + ey * ey
    if not (0.0 < rho2 < r * r):
        return -1.0, 0.0, 0.0
    rho = math.sqrt(rho2)
    return rho, -ex / rho, -ey / rho


@njit(cache=True, inline="always")
def _clear_slot(i, c, wxi, wfn, wft, wkey):
    """Empty particle i's wall column c (history, forces, key)."""
    for k in range(3):
        wxi[i, c, k] = 0.0
        wft[i, c, k] = 0.0
    wfn[i, c] = 0.0
    wkey[i, c] = 0


@njit(cache=True, inline="always")
def prism_forces(i, col0, pos, vel, omg, rad, mass, inv_inertia, wxi, wfn, wft, wkey, vert,
                 nxt, prv, face, convex, prism, mu, mu_r, grid, start, items, slots, e_star,
                 g_star, c_damp, dt):
    """Particle i against the prism features of its bin, its contacts in wall columns
    ``col0 .. col0 + slots - 1``: matches each contact to its slot (same feature first, then
    a slot of the same prism, then a free one; see the module docstring), evaluates it and
    clears the slots of ended contacts. The prisms come as the fields of
    :data:`PrismArrays` (a named tuple cannot enter numba's parallel loops). Returns
    (largest overlap / radius, force (3) N, torque (3) N m); the overlap is infinite when
    the particle touches more features than it has slots."""
    worst = 0.0
    fx = fy = fz = tx = ty = tz = 0.0
    x, y, r = pos[i, 0], pos[i, 1], rad[i]
    b = _bin_of(x, y, grid)
    if b >= 0:
        for sweep in range(2):
            for m in range(start[b], start[b + 1]):
                g = items[m]
                gap, nx, ny = feature_contact(g, x, y, r, vert, nxt, prv, face, convex)
                if gap < 0.0:
                    continue
                key = g + 1
                col = -1
                if sweep == 0:
                    for s in range(slots):
                        if wkey[i, col0 + s] == key:
                            col = col0 + s
                else:
                    claimed = False
                    for s in range(slots):
                        claimed = claimed or wkey[i, col0 + s] == -key
                    if claimed:
                        continue
                    own = prism[g >> 1]
                    for s in range(slots):  # an ended contact on the same prism
                        k = wkey[i, col0 + s]
                        if col < 0 and k > 0 and prism[(k - 1) >> 1] == own:
                            col = col0 + s
                    if col < 0:
                        for s in range(slots):  # a free slot, else one of an ended contact
                            if col < 0 and wkey[i, col0 + s] == 0:
                                col = col0 + s
                        for s in range(slots):
                            if col < 0 and wkey[i, col0 + s] > 0:
                                col = col0 + s
                        if col < 0:
                            return math.inf, fx, fy, fz, tx, ty, tz
                        _clear_slot(i, col, wxi, wfn, wft, wkey)
                if col < 0:
                    continue
                wkey[i, col] = -key
                q = prism[g >> 1]
                ratio, wfx, wfy, wfz, wtx, wty, wtz = wall_response(
                    i, col, nx, ny, 0.0, r - gap, r, mu[q], mu_r[q], vel, omg, rad, mass,
                    inv_inertia, wxi, wfn, wft, e_star, g_star, c_damp, dt)
                worst = max(worst, ratio)
                fx += wfx
                fy += wfy
                fz += wfz
                tx += wtx
                ty += wty
                tz += wtz
    for s in range(slots):
        c = col0 + s
        if wkey[i, c] > 0:
            _clear_slot(i, c, wxi, wfn, wft, wkey)
        else:
            wkey[i, c] = -wkey[i, c]
    return worst, fx, fy, fz, tx, ty, tz


def features_near(pr: PrismArrays, x: float, y: float) -> np.ndarray:
    """The feature ids listed in the bin of (x, y) (empty outside the bins)."""
    b = _bin_of(float(x), float(y), pr.grid)
    return pr.items[pr.start[b]:pr.start[b + 1]].copy() if b >= 0 else np.zeros(0, np.int64)


def brute_force_features(pr: PrismArrays, x: float, y: float, r: float) -> list[tuple]:
    """(feature id, gap, nx, ny) of every feature of every prism a sphere of radius r at
    (x, y) touches, testing all features (the reference for the bins)."""
    out = []
    for g in range(2 * len(pr.vert)):
        gap, nx, ny = feature_contact(g, float(x), float(y), float(r), pr.vert, pr.nxt,
                                      pr.prv, pr.face, pr.convex)
        if gap >= 0.0:
            out.append((g, gap, nx, ny))
    return out
