"""Obstacle geometry: every question a solver, diagnostic, env or plot asks of an obstacle.

An obstacle (:mod:`solvers.scene`) is a vertical prism standing on the bed; its
cross-section is a circle (``shape = "cylinder"``: ``center``, ``diameter``) or a simple
polygon (``shape = "polygon"``: ``vertices``, counter-clockwise). The functions here take
either and answer with one meaning for both, so no caller tests the shape:

* :func:`obstacle_mask`: grid cells whose centres lie inside (the staircase, solid masks);
* :func:`solid_area`, :func:`face_apertures`: the exact area of each cell and length of each
  face inside the obstacles (the continuum's cut cells);
* :func:`wall_pieces`: the polygons' edges cut into the cells they cross (each piece's
  outward normal times length);
* :func:`signed_distance`: distance to the boundary (negative inside) and outward normal;
* :func:`bounding_box`, :func:`gap`, :func:`first_overlap`: extents and overlaps;
* :func:`stagnation`: where the diagnostics read the shock and the vacuum;
* :func:`near_face`, :func:`span_on_line`: neighbourhoods for rewards and side views;
* :func:`translated`, :func:`mirrored`: the obstacle moved or reflected;
* :func:`outline`, :func:`patch`: what plots draw.

Lengths in m. Cylinders keep the arithmetic they always had (bit-identical results).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .scene import Scene

__all__ = [
    "Stagnation",
    "bounding_box",
    "face_apertures",
    "first_overlap",
    "first_self_intersection",
    "gap",
    "mirrored",
    "near_face",
    "obstacle_mask",
    "outline",
    "patch",
    "same_obstacle",
    "signed_area",
    "signed_distance",
    "solid_area",
    "span_on_line",
    "stagnation",
    "translated",
    "wall_pieces",
]

_GAUSS = np.polynomial.legendre.leggauss(48)
_SLACK = 1e-9
"""Margin (m) by which bounding shapes must miss each other to rule a pair out."""


def _kernels():
    """The numba polygon kernels (:mod:`solvers.polygon_kernels`), imported on first use so
    that importing the scene schema, as the client does, does not load numba."""
    from . import polygon_kernels

    return polygon_kernels


def _is_cylinder(ob: Any) -> bool:
    return ob.shape == "cylinder"


def _vertices(ob: Any) -> np.ndarray:
    """(n, 2) vertex array of a polygon, m."""
    return np.asarray(ob.vertices, dtype=np.float64).reshape(-1, 2)


# -- polygons as vertex arrays ------------------------------------------------

def signed_area(v: np.ndarray) -> float:
    """Signed area (m^2) of the polygon with vertices v (n, 2): positive counter-clockwise."""
    return float(_kernels().polygon_summary(np.ascontiguousarray(v[:, 0], dtype=np.float64),
                                    np.ascontiguousarray(v[:, 1], dtype=np.float64))[2])


def first_self_intersection(v: np.ndarray) -> tuple[int, int] | None:
    """(a, b), a < b, of the first two non-adjacent edges (edge k runs from vertex k to
    k + 1) that meet, or of two adjacent edges folding back on each other; None if the
    polygon is simple."""
    a, b = _kernels().first_self_crossing(np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1]))
    return None if a < 0 else (int(a), int(b))


def _point_segment(px, py, v: np.ndarray):
    """Per point (px, py arrays), the distance to the nearest edge of polygon v, the
    nearest point on it (qx, qy) and that edge's index."""
    w = np.roll(v, -1, axis=0)
    ex, ey = (w - v).T
    length2 = np.where(ex * ex + ey * ey > 0.0, ex * ex + ey * ey, 1.0)
    t = np.clip(((px[..., None] - v[:, 0]) * ex + (py[..., None] - v[:, 1]) * ey) / length2, 0.0, 1.0)
    qx, qy = v[:, 0] + t * ex, v[:, 1] + t * ey
    d2 = (px[..., None] - qx) ** 2 + (py[..., None] - qy) ** 2
    k = np.argmin(d2, axis=-1)[..., None]
    return (np.sqrt(np.take_along_axis(d2, k, -1)[..., 0]), np.take_along_axis(qx, k, -1)[..., 0],
            np.take_along_axis(qy, k, -1)[..., 0], k[..., 0])


def _inside_polygon(px, py, v: np.ndarray) -> np.ndarray:
    """Even-odd test of the points (px, py arrays) against polygon v."""
    w = np.roll(v, -1, axis=0)
    crosses = (v[:, 1] <= py[..., None]) != (w[:, 1] <= py[..., None])
    dy = np.where(w[:, 1] != v[:, 1], w[:, 1] - v[:, 1], 1.0)
    xc = v[:, 0] + (py[..., None] - v[:, 1]) / dy * (w[:, 0] - v[:, 0])
    return (crosses & (px[..., None] < xc)).sum(axis=-1) % 2 == 1


# -- what every caller asks -----------------------------------------------------

def bounding_box(ob: Any) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max) of the obstacle's cross-section, m."""
    if _is_cylinder(ob):
        (cx, cy), r = ob.center, ob.radius
        return cx - r, cy - r, cx + r, cy + r
    xs, ys = [p[0] for p in ob.vertices], [p[1] for p in ob.vertices]
    return min(xs), min(ys), max(xs), max(ys)


def signed_distance(ob: Any, px, py) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d, n_x, n_y) at the points (px, py): distance to the obstacle's boundary, m,
    negative inside, and the unit outward normal of the nearest boundary point (for a
    point on a polygon's corner region, the direction from the corner to the point)."""
    px, py = np.asarray(px, dtype=np.float64), np.asarray(py, dtype=np.float64)
    if _is_cylinder(ob):
        (cx, cy), r = ob.center, ob.radius
        rho = np.hypot(px - cx, py - cy)
        safe = np.where(rho > 0.0, rho, 1.0)
        return rho - r, np.where(rho > 0.0, (px - cx) / safe, 1.0), np.where(rho > 0.0, (py - cy) / safe, 0.0)
    v = _vertices(ob)
    d, qx, qy, k = _point_segment(px, py, v)
    sign = np.where(_inside_polygon(px, py, v), -1.0, 1.0)
    # on the boundary: the outward normal of the nearest edge (v is counter-clockwise)
    e = np.roll(v, -1, axis=0) - v
    length = np.hypot(*e.T)
    safe = np.where(d > 0.0, d, 1.0)
    nx = np.where(d > 0.0, sign * (px - qx) / safe, e[k, 1] / length[k])
    ny = np.where(d > 0.0, sign * (py - qy) / safe, -e[k, 0] / length[k])
    return sign * d, nx, ny


def _bounding_circle(ob: Any) -> tuple[float, float, float]:
    if _is_cylinder(ob):
        return ob.center[0], ob.center[1], ob.radius
    x0, y0, x1, y1 = bounding_box(ob)
    return 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * math.hypot(x1 - x0, y1 - y0)


def gap(a: Any, b: Any) -> float:
    """Clear distance between two obstacles, m; <= 0 when they touch or overlap (for a
    polygon overlapping another obstacle, minus the deepest vertex's penetration, or 0)."""
    if _is_cylinder(a) and _is_cylinder(b):
        return float(np.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1])
                     - 0.5 * (a.diameter + b.diameter))
    if _is_cylinder(b):
        a, b = b, a
    if _is_cylinder(a):
        d = signed_distance(b, np.array(a.center[0]), np.array(a.center[1]))[0]
        return float(d) - a.radius
    va, vb = _vertices(a), _vertices(b)
    ax, ay, bx, by = (np.ascontiguousarray(c) for c in (va[:, 0], va[:, 1], vb[:, 0], vb[:, 1]))
    pk = _kernels()
    clear = pk.boundary_gap(ax, ay, bx, by)
    if clear > 0.0 and not pk.contains_point(bx, by, ax[0], ay[0]) and not pk.contains_point(ax, ay, bx[0], by[0]):
        return float(clear)
    return min(0.0, float(signed_distance(a, vb[:, 0], vb[:, 1])[0].min()),
               float(signed_distance(b, va[:, 0], va[:, 1])[0].min()))


def first_overlap(obstacles: list) -> tuple[int, int, float] | None:
    """(k, j, gap) of the touching or overlapping pair with the smallest k, then smallest
    j < k, or None; candidates from a k-d tree of the bounding circles (O(N log N) for
    obstacles of similar size), gaps in m."""
    if len(obstacles) < 2:
        return None
    from scipy.spatial import cKDTree

    circles = np.array([_bounding_circle(ob) for ob in obstacles], dtype=np.float64)
    centres, radii = circles[:, :2], circles[:, 2]
    pairs = cKDTree(centres).query_pairs(r=float(2.0 * radii.max()) + _SLACK, output_type="ndarray")
    if not len(pairs):
        return None
    j, k = pairs.min(axis=1), pairs.max(axis=1)
    # bounding circles or boxes that do not meet hold no overlap; a cylinder pair's circles
    # meet exactly when its gap is <= 0, polygons get _SLACK against round-off
    round_ = np.array([_is_cylinder(ob) for ob in obstacles])
    slack = np.where(round_[k] & round_[j], 0.0, _SLACK)
    boxes = np.array([bounding_box(ob) for ob in obstacles], dtype=np.float64) + (-_SLACK, -_SLACK, _SLACK, _SLACK)
    near = ((np.hypot(*(centres[k] - centres[j]).T) <= radii[k] + radii[j] + slack)
            & (boxes[k, 0] <= boxes[j, 2]) & (boxes[j, 0] <= boxes[k, 2])
            & (boxes[k, 1] <= boxes[j, 3]) & (boxes[j, 1] <= boxes[k, 3]))
    j, k = j[near], k[near]
    order = np.lexsort((j, k))
    for p in order:
        g = gap(obstacles[k[p]], obstacles[j[p]])
        if g <= 0.0:
            return int(k[p]), int(j[p]), float(g)
    return None


def mirrored(ob: Any, y_line: float) -> Any:
    """The obstacle reflected in the line y = y_line (a polygon's vertices kept CCW)."""
    if _is_cylinder(ob):
        return ob.model_copy(update={"center": (ob.center[0], 2.0 * y_line - ob.center[1])})
    v = _vertices(ob)[::-1]
    return ob.model_copy(update={"vertices": [(float(x), float(2.0 * y_line - y)) for x, y in v]})


def translated(ob: Any, dx: float, dy: float) -> Any:
    """The obstacle moved by (dx, dy), m."""
    if _is_cylinder(ob):
        return ob.model_copy(update={"center": (ob.center[0] + dx, ob.center[1] + dy)})
    return ob.model_copy(update={"vertices": [(x + dx, y + dy) for x, y in ob.vertices]})


def same_obstacle(a: Any, b: Any, tol: float) -> bool:
    """Whether a and b are the same shape in the same place, to tol (m) per coordinate
    (polygons: the same vertices up to where the list starts)."""
    if a.shape != b.shape:
        return False
    if _is_cylinder(a):
        return (abs(a.center[0] - b.center[0]) <= tol and abs(a.center[1] - b.center[1]) <= tol
                and abs(a.diameter - b.diameter) <= tol)
    va, vb = _vertices(a), _vertices(b)
    if len(va) != len(vb):
        return False
    return any(np.abs(np.roll(vb, -s, axis=0) - va).max() <= tol for s in range(len(vb)))


def obstacle_mask(x: np.ndarray, y: np.ndarray, scene: Scene, only: int | None = None) -> np.ndarray:
    """Cells (len(y), len(x)) whose centres (x, y) lie inside an obstacle (or only inside
    obstacle ``only``)."""
    X, Y = np.meshgrid(x, y)
    mask = np.zeros(X.shape, dtype=bool)
    obstacles = scene.obstacles if only is None else [scene.obstacles[only]]
    for ob in obstacles:
        if _is_cylinder(ob):
            mask |= (X - ob.center[0]) ** 2 + (Y - ob.center[1]) ** 2 < ob.radius**2
        else:
            v = _vertices(ob)
            _kernels().fill_mask(v[:, 0].copy(), v[:, 1].copy(), np.asarray(x, dtype=np.float64),
                         np.asarray(y, dtype=np.float64), mask)
    return mask


def _blocked_length(a0: np.ndarray, a1: np.ndarray, centre: float, half: np.ndarray) -> np.ndarray:
    """Length of [a0, a1] inside [centre - half, centre + half] (half = 0 where no chord)."""
    return np.clip(np.minimum(a1, centre + half) - np.maximum(a0, centre - half), 0.0, None)


def _chord(offset: np.ndarray, radius: float) -> np.ndarray:
    """Half-length of the chord at ``offset`` from a circle's centre (0 outside it)."""
    return np.sqrt(np.clip(radius * radius - offset * offset, 0.0, None))


def _index_range(edges: np.ndarray, lo: float, hi: float) -> tuple[int, int]:
    """Cells [i0, i1) of ``edges`` that [lo, hi] may touch, one cell of margin."""
    return (max(int(np.searchsorted(edges, lo)) - 1, 0),
            min(int(np.searchsorted(edges, hi)) + 1, len(edges) - 1))


def solid_area(x_edges: np.ndarray, y_edges: np.ndarray, scene: Scene) -> np.ndarray:
    """Area of each cell (ny, nx) inside the obstacles, m^2. Cylinders: per obstacle, the
    integral over x of the blocked length of the cell's y-extent (48-point Gauss-Legendre
    in x, the blocked length exact). Polygons: exact (the polygon clipped to each cell)."""
    nodes, weights = _GAUSS
    area = np.zeros((len(y_edges) - 1, len(x_edges) - 1))
    for ob in scene.obstacles:
        bx0, by0, bx1, by1 = bounding_box(ob)
        i0, i1 = _index_range(x_edges, bx0, bx1)
        j0, j1 = _index_range(y_edges, by0, by1)
        if i0 >= i1 or j0 >= j1:
            continue
        if not _is_cylinder(ob):
            v = _vertices(ob)
            _kernels().cell_areas(v[:, 0].copy(), v[:, 1].copy(), x_edges, y_edges, i0, i1, j0, j1, area)
            continue
        (cx, cy), r = ob.center, ob.radius
        xa, xb = x_edges[i0:i1], x_edges[i0 + 1:i1 + 1]
        # clip each cell's x-range to the circle's, where the integrand is smooth
        lo, hi = np.clip(xa, cx - r, cx + r), np.clip(xb, cx - r, cx + r)
        xs = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * nodes[None, :]  # (ni, q)
        half = _chord(xs - cx, r)
        ya, yb = y_edges[j0:j1], y_edges[j0 + 1:j1 + 1]
        blocked = _blocked_length(ya[:, None, None], yb[:, None, None], cy, half[None, :, :])
        area[j0:j1, i0:i1] += (blocked * weights).sum(axis=2) * 0.5 * (hi - lo)[None, :]
    return area


def face_apertures(x_edges, y_edges, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Open fractions of the x-faces (ny, nx + 1) and y-faces (ny + 1, nx), exact."""
    yc = 0.5 * (y_edges[:-1] + y_edges[1:])
    xc = 0.5 * (x_edges[:-1] + x_edges[1:])
    blocked_x = np.zeros((len(yc), len(x_edges)))
    blocked_y = np.zeros((len(y_edges), len(xc)))
    for ob in scene.obstacles:
        if not _is_cylinder(ob):
            v = _vertices(ob)
            vx, vy = v[:, 0].copy(), v[:, 1].copy()
            _kernels().line_blocked(vx, vy, np.asarray(x_edges, dtype=np.float64), y_edges, blocked_x)
            transposed = np.zeros((len(xc), len(y_edges)))
            _kernels().line_blocked(vy, vx, np.asarray(y_edges, dtype=np.float64), x_edges, transposed)
            blocked_y += transposed.T
            continue
        (cx, cy), r = ob.center, ob.radius
        blocked_x += _blocked_length(y_edges[:-1, None], y_edges[1:, None], cy,
                                     _chord(x_edges - cx, r)[None, :])
        blocked_y += _blocked_length(x_edges[None, :-1], x_edges[None, 1:], cx,
                                     _chord(y_edges - cy, r)[:, None])
    dy = np.diff(y_edges)[:, None]
    dx = np.diff(x_edges)[None, :]
    return np.clip(1.0 - blocked_x / dy, 0.0, 1.0), np.clip(1.0 - blocked_y / dx, 0.0, 1.0)


def wall_pieces(x_edges: np.ndarray, y_edges: np.ndarray, scene: Scene) -> np.ndarray:
    """The polygons' edges cut at the grid lines x_edges, y_edges (m) into pieces, one per
    cell an edge crosses: rows (j, i, l_x, l_y), (k, 4), with (l_x, l_y) the piece's
    outward normal (into the fluid) times its length, m. A piece belongs to the cell on its
    fluid side; an edge lying on a grid line is left out (it is a face's, whose aperture
    :func:`face_apertures` gives), and so are pieces outside the grid. Cylinders have none
    (a circle has no corners: its wall stays one summed normal per cell)."""
    rows = []
    nx, ny = len(x_edges) - 1, len(y_edges) - 1
    size = min(float(np.min(np.diff(x_edges))), float(np.min(np.diff(y_edges))))
    for ob in scene.obstacles:
        if _is_cylinder(ob):
            continue
        v = _vertices(ob)
        if signed_area(v) < 0.0:
            v = v[::-1]
        for (x0, y0), (x1, y1) in zip(v, np.roll(v, -1, axis=0), strict=True):
            ex, ey = x1 - x0, y1 - y0
            length = math.hypot(ex, ey)
            on_line = ((ex == 0.0 and np.min(np.abs(x_edges - x0)) <= 1e-12 * size)
                       or (ey == 0.0 and np.min(np.abs(y_edges - y0)) <= 1e-12 * size))
            if length == 0.0 or on_line:
                continue
            # the edge's parameters where it crosses a grid line, its ends included
            cuts = [0.0, 1.0]
            for a, e, lines in ((x0, ex, x_edges), (y0, ey, y_edges)):
                if e != 0.0:
                    t = (np.asarray(lines) - a) / e
                    cuts.extend(t[(t > 0.0) & (t < 1.0)].tolist())
            t = np.unique(cuts)
            t0, t1 = t[:-1], t[1:]
            keep = (t1 - t0) * length > 1e-12 * size
            t0, t1 = t0[keep], t1[keep]
            # each piece's middle, nudged to the fluid side, picks its cell
            nudge = 1e-6 * size / length
            mid = 0.5 * (t0 + t1)
            px = x0 + mid * ex + nudge * ey
            py = y0 + mid * ey - nudge * ex
            i = np.searchsorted(x_edges, px) - 1
            j = np.searchsorted(y_edges, py) - 1
            inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            span = (t1 - t0)[inside]
            rows.append(np.column_stack([j[inside], i[inside], span * ey, -span * ex]))
    return np.concatenate(rows) if rows else np.zeros((0, 4))


@dataclass(frozen=True)
class Stagnation:
    """Where the flow diagnostics read an obstacle (flow along +x).

    ``y_line``: the upstream stagnation line y = const; ``x_front``: where it meets the
    obstacle's upstream face; ``x_rear``: the obstacle's downstream end; ``x_mid``: the
    middle of its downslope extent (the vacuum is sought behind it); ``width``: its
    cross-slope extent (the length the stand-off distance is scaled by, D for a
    cylinder), all m.
    """

    x_front: float
    y_line: float
    x_rear: float
    x_mid: float
    width: float


def stagnation(ob: Any) -> Stagnation:
    """The obstacle's stagnation line and extents (:class:`Stagnation`). A cylinder: its
    centre line, front x_c - D/2, rear x_c + D/2, middle x_c, width D. A polygon: the line through its
    most upstream point (a wedge's apex; the middle of a face across the flow, when a face
    is the most upstream part), front that point's x, rear the largest x, width the
    cross-slope extent."""
    if _is_cylinder(ob):
        xc, yc = ob.center
        return Stagnation(x_front=xc - ob.radius, y_line=yc, x_rear=xc + ob.radius, x_mid=xc,
                          width=ob.diameter)
    v = _vertices(ob)
    x_front, x_rear = float(v[:, 0].min()), float(v[:, 0].max())
    tol = 1e-9 * max(1.0, float(np.abs(v).max()))
    front = v[v[:, 0] <= x_front + tol]
    return Stagnation(x_front=x_front, y_line=float(0.5 * (front[:, 1].min() + front[:, 1].max())),
                      x_rear=x_rear, x_mid=0.5 * (x_front + x_rear),
                      width=float(v[:, 1].max() - v[:, 1].min()))


def span_on_line(ob: Any, y_line: float) -> tuple[float, float] | None:
    """(x_lo, x_hi), m, of the obstacle where the line y = y_line cuts it (a cylinder: its
    whole diameter when the line passes within its radius of the centre), else None."""
    if _is_cylinder(ob):
        if abs(ob.center[1] - y_line) < ob.radius:
            return ob.center[0] - ob.radius, ob.center[0] + ob.radius
        return None
    v = _vertices(ob)
    cuts = np.empty(len(v))
    c = _kernels().crossings(v[:, 1].copy(), v[:, 0].copy(), float(y_line), cuts)
    return (float(cuts[0]), float(cuts[c - 1])) if c >= 2 else None


def near_face(ob: Any, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Points (X, Y) within one obstacle size of the obstacle's face or inside it: a
    cylinder's diameter, a polygon's cross-slope width."""
    if _is_cylinder(ob):
        return np.hypot(X - ob.center[0], Y - ob.center[1]) <= ob.radius + ob.diameter
    return signed_distance(ob, X, Y)[0] <= stagnation(ob).width


def outline(ob: Any, n: int = 256) -> np.ndarray:
    """Closed outline (m, 2) of the cross-section, m: a polygon's vertices, a cylinder
    sampled at n points, the first point repeated at the end."""
    if _is_cylinder(ob):
        phi = np.linspace(0.0, 2.0 * math.pi, n + 1)
        return np.column_stack([ob.center[0] + ob.radius * np.cos(phi), ob.center[1] + ob.radius * np.sin(phi)])
    v = _vertices(ob)
    return np.vstack([v, v[:1]])


def patch(ob: Any, scale: float = 1.0, **style):
    """A matplotlib patch of the cross-section with coordinates times ``scale`` (1e3: mm)."""
    from matplotlib.patches import Circle, Polygon

    if _is_cylinder(ob):
        return Circle((ob.center[0] * scale, ob.center[1] * scale), ob.radius * scale, **style)
    return Polygon(_vertices(ob) * scale, closed=True, **style)

