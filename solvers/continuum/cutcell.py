"""Cut cells: the obstacles' exact geometry on the compute grid, and how small cells merge.

For ``ContinuumConfig.obstacles = "cut-cell"`` every cell carries its fluid area fraction
(volume fraction) ``alpha`` and every face its open fraction (aperture), computed from
the cylinders themselves, so they change continuously with an obstacle's position (the
staircase of whole cells changes in steps of a cell). The finite-volume update of a cut
cell (:func:`solvers.continuum.hancock.cut_update`) weights each face's flux by its
aperture, adds the wall's pressure from a Riemann problem normal to the wall (the mirror
state, as the staircase's wall faces do) and passes no mass through the wall. A cell whose
fraction is below ``MERGE_BELOW`` is merged with its fullest neighbour: the pair shares one
state, updated from the sum of their contents, so no step sees a tiny cell (the small-cell
time-step limit). Cells with no fluid at all are solid, and so are the slivers that have no
neighbour to merge into (gaps narrower than a cell).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene import Scene

__all__ = ["MERGE_BELOW", "CutCells", "build_cut_cells"]

MERGE_BELOW = 0.5
"""Cells with less fluid area than this fraction are merged into a neighbour."""
EMPTY = 1e-9
"""Cells with less fluid area than this fraction are solid (all their faces closed)."""
_GAUSS = np.polynomial.legendre.leggauss(48)


def _blocked_length(a0: np.ndarray, a1: np.ndarray, centre: float, half: np.ndarray) -> np.ndarray:
    """Length of [a0, a1] inside [centre - half, centre + half] (half = 0 where no chord)."""
    return np.clip(np.minimum(a1, centre + half) - np.maximum(a0, centre - half), 0.0, None)


def _chord(offset: np.ndarray, radius: float) -> np.ndarray:
    """Half-length of the chord at ``offset`` from a circle's centre (0 outside it)."""
    return np.sqrt(np.clip(radius * radius - offset * offset, 0.0, None))


def solid_area(x_edges: np.ndarray, y_edges: np.ndarray, scene: Scene) -> np.ndarray:
    """Area of each cell (ny, nx) inside the obstacles, m^2: per obstacle, the integral over
    x of the blocked length of the cell's y-extent (48-point Gauss-Legendre in x, the blocked
    length exact)."""
    nodes, weights = _GAUSS
    area = np.zeros((len(y_edges) - 1, len(x_edges) - 1))
    for ob in scene.obstacles:
        (cx, cy), r = ob.center, ob.radius
        i0 = max(np.searchsorted(x_edges, cx - r) - 1, 0)
        i1 = min(np.searchsorted(x_edges, cx + r) + 1, len(x_edges) - 1)
        j0 = max(np.searchsorted(y_edges, cy - r) - 1, 0)
        j1 = min(np.searchsorted(y_edges, cy + r) + 1, len(y_edges) - 1)
        if i0 >= i1 or j0 >= j1:
            continue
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
        (cx, cy), r = ob.center, ob.radius
        blocked_x += _blocked_length(y_edges[:-1, None], y_edges[1:, None], cy,
                                     _chord(x_edges - cx, r)[None, :])
        blocked_y += _blocked_length(x_edges[None, :-1], x_edges[None, 1:], cx,
                                     _chord(y_edges - cy, r)[:, None])
    dy = np.diff(y_edges)[:, None]
    dx = np.diff(x_edges)[None, :]
    return np.clip(1.0 - blocked_x / dy, 0.0, 1.0), np.clip(1.0 - blocked_y / dx, 0.0, 1.0)


@dataclass(frozen=True)
class CutCells:
    """Volume fractions, apertures and merge targets on the padded compute grid.

    ``alpha`` (NY, NX): fluid area fraction of each cell (1 in ghost cells); ``ap_x``
    (NY, NX + 1) and ``ap_y`` (NY + 1, NX): open fraction of each face (face i of row j
    between cells i - 1 and i, as the flux arrays); ``target`` (NY, NX): flat index of the
    cell a small cell merges into, -1 for none; ``solid``: cells with no fluid.
    """

    alpha: np.ndarray
    ap_x: np.ndarray
    ap_y: np.ndarray
    target: np.ndarray
    solid: np.ndarray

    @property
    def merged(self) -> tuple[np.ndarray, np.ndarray]:
        """(flat index of each merging cell, flat index of its target)."""
        source = np.flatnonzero(self.target >= 0)
        return source, self.target.ravel()[source]


def _merge_targets(alpha: np.ndarray, interior: tuple[slice, slice]) -> np.ndarray:
    """Per interior cell with 0 < alpha < MERGE_BELOW, the flat index of its fullest
    neighbour among the 8 around it with alpha >= MERGE_BELOW (-1 if none, and elsewhere)."""
    nx_tot = alpha.shape[1]
    target = np.full(alpha.shape, -1, dtype=np.int64)
    jlo, jhi = interior[0].start, interior[0].stop
    ilo, ihi = interior[1].start, interior[1].stop
    for j, i in zip(*np.nonzero((alpha > 0.0) & (alpha < MERGE_BELOW)), strict=True):
        if not (jlo <= j < jhi and ilo <= i < ihi):
            continue
        best, best_alpha = -1, -1.0
        for dj, di in ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            jj, ii = j + dj, i + di
            if (jlo <= jj < jhi and ilo <= ii < ihi and alpha[jj, ii] >= MERGE_BELOW
                    and alpha[jj, ii] > best_alpha):
                best, best_alpha = jj * nx_tot + ii, alpha[jj, ii]
        target[j, i] = best
    return target


def build_cut_cells(scene: Scene, x: np.ndarray, y: np.ndarray, dx: float, dy: float,
                    ghost: int) -> CutCells:
    """The cut-cell geometry of ``scene``'s obstacles for interior cell centres x, y (m)."""
    x_edges = x[0] - 0.5 * dx + dx * np.arange(len(x) + 1)
    y_edges = y[0] - 0.5 * dy + dy * np.arange(len(y) + 1)
    fluid = 1.0 - solid_area(x_edges, y_edges, scene) / (dx * dy)
    ap_x_in, ap_y_in = face_apertures(x_edges, y_edges, scene)
    ny, nx = len(y), len(x)
    g = ghost
    alpha = np.ones((ny + 2 * g, nx + 2 * g))
    alpha[g:g + ny, g:g + nx] = np.where(fluid < EMPTY, 0.0, np.clip(fluid, 0.0, 1.0))
    ap_x = np.ones((ny + 2 * g, nx + 2 * g + 1))
    ap_y = np.ones((ny + 2 * g + 1, nx + 2 * g))
    ap_x[g:g + ny, g:g + nx + 1] = ap_x_in
    ap_y[g:g + ny + 1, g:g + nx] = ap_y_in
    target = _merge_targets(alpha, (slice(g, g + ny), slice(g, g + nx)))
    # a sliver with no neighbour to merge into (in a gap narrower than a cell, where a cylinder
    # touches a wall) becomes solid: it would limit the time step
    alpha[(alpha < MERGE_BELOW) & (target < 0)] = 0.0
    solid = alpha == 0.0
    # a face of a cell without fluid is closed
    ap_x[:, 1:] *= ~solid
    ap_x[:, :-1] *= ~solid
    ap_y[1:, :] *= ~solid
    ap_y[:-1, :] *= ~solid
    return CutCells(alpha, ap_x, ap_y, target, solid)
