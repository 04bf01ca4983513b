"""Cut cells: the obstacles' exact geometry on the compute grid, and how small cells merge.

For ``ContinuumConfig.obstacles = "cut-cell"`` every cell carries its fluid area fraction
(volume fraction) ``alpha`` and every face its open fraction (aperture), computed from the
obstacles themselves (:func:`solvers.geometry.solid_area` and
:func:`~solvers.geometry.face_apertures`: exact for polygons, corners included; a circle's
areas by 48-point quadrature), so they change continuously with an obstacle's position (the
staircase of whole cells changes in steps of a cell). The finite-volume update of a cut
cell (:func:`solvers.continuum.hancock.cut_contents`) weights each face's flux by its
aperture, adds the wall's pressure from a Riemann problem normal to the wall (the mirror
state, as the staircase's wall faces do) and passes no mass through the wall. The wall's
normal times its length in a cell is the imbalance of the apertures (the divergence
theorem), exact for any shape: in a cell holding a polygon's corner it is the sum of both
faces' pieces. A cell that a polygon's edges cross also keeps those edges' pieces
(:func:`~solvers.geometry.wall_pieces`): each piece pushes along its own normal (at a corner
the single summed normal would meet the flow head-on), and together they sum to the same
wall. A cell whose fraction is below ``MERGE_BELOW`` is merged with its fullest
neighbour: the pair shares one state, updated from the sum of their contents, so no step
sees a tiny cell (the small-cell time-step limit). Cells with no fluid at all are solid,
and so are the slivers that have no neighbour to merge into (gaps narrower than a cell).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import face_apertures, solid_area, wall_pieces
from ..scene import Scene

__all__ = ["MERGE_BELOW", "CutCells", "build_cut_cells", "face_apertures", "solid_area"]

MERGE_BELOW = 0.5
"""Cells with less fluid area than this fraction are merged into a neighbour."""
EMPTY = 1e-9
"""Cells with less fluid area than this fraction are solid (all their faces closed)."""
@dataclass(frozen=True)
class CutCells:
    """Volume fractions, apertures and merge targets on the padded compute grid.

    ``alpha`` (NY, NX): fluid area fraction of each cell (1 in ghost cells); ``ap_x``
    (NY, NX + 1) and ``ap_y`` (NY + 1, NX): open fraction of each face (face i of row j
    between cells i - 1 and i, as the flux arrays); ``target`` (NY, NX): flat index of the
    cell a small cell merges into, -1 for none; ``solid``: cells with no fluid; ``pieces``
    (K, 3): the polygons' wall pieces in fluid cells, (flat cell index, the normal into the
    fluid times length along x, along y (m)).
    """

    alpha: np.ndarray
    ap_x: np.ndarray
    ap_y: np.ndarray
    target: np.ndarray
    solid: np.ndarray
    pieces: np.ndarray

    def wall_normals(self, dx: float, dy: float) -> np.ndarray:
        """Per cell (3, NY, NX), the aperture imbalances (ap_e - ap_w) / dx and (ap_n - ap_s) / dy
        (1/m: minus the outward normal times length of the cell's wall over its area; 0 away from
        walls) and their vector's length, for grid spacings dx, dy (m): the scene constants of
        :func:`solvers.continuum.hancock.cut_contents`."""
        wx = np.diff(self.ap_x, axis=1) / dx
        wy = np.diff(self.ap_y, axis=0) / dy
        return np.stack([wx, wy, np.sqrt(wx * wx + wy * wy)])

    def wall_pieces(self, dx: float, dy: float) -> tuple[np.ndarray, np.ndarray]:
        """The walls of the cells with two wall pieces or more (a polygon's corner), piece by
        piece, for grid spacings dx, dy (m): (start, pieces), the pieces of flat cell index f
        at ``pieces[:, start[f]:start[f + 1]]`` (none: the cell's wall is the single summed
        normal of :meth:`wall_normals`, as for cylinders and straight walls); rows: each
        piece's normal into the fluid times its length over the cell's area along x and y
        (1/m) and their vector's length. A cell's pieces sum to its summed normal: what the
        polygons' pieces leave of it (a face closed by an edge on it or by a neighbour made
        solid, another obstacle's wall) is one more piece."""
        cell = self.pieces[:, 0].astype(np.int64)
        w = self.pieces[:, 1:] / (dx * dy)
        ncell = self.alpha.size
        summed = np.zeros((ncell, 2))
        np.add.at(summed, cell, w)
        cells = np.unique(cell)
        walls = self.wall_normals(dx, dy)[:2].reshape(2, -1)
        rest = walls[:, cells].T - summed[cells]
        left = np.hypot(rest[:, 0], rest[:, 1]) > 1e-9 / min(dx, dy)
        cell = np.concatenate([cell, cells[left]])
        w = np.concatenate([w, rest[left]])
        order = np.argsort(cell, kind="stable")
        cell, w = cell[order], w[order]
        split = np.bincount(cell, minlength=ncell)[cell] >= 2
        cell, w = cell[split], w[split]
        start = np.zeros(ncell + 1, dtype=np.int64)
        np.add.at(start, cell + 1, 1)
        return np.cumsum(start), np.stack([w[:, 0], w[:, 1], np.hypot(w[:, 0], w[:, 1])])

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
    pieces = wall_pieces(x_edges, y_edges, scene)
    # a sliver with no neighbour to merge into (in a gap narrower than a cell, where a cylinder
    # touches a wall) becomes solid: it would limit the time step
    alpha[(alpha < MERGE_BELOW) & (target < 0)] = 0.0
    solid = alpha == 0.0
    # a face of a cell without fluid is closed
    ap_x[:, 1:] *= ~solid
    ap_x[:, :-1] *= ~solid
    ap_y[1:, :] *= ~solid
    ap_y[:-1, :] *= ~solid
    flat = (pieces[:, 0].astype(np.int64) + g) * alpha.shape[1] + pieces[:, 1].astype(np.int64) + g
    fluid_piece = ~solid.ravel()[flat]
    return CutCells(alpha, ap_x, ap_y, target, solid,
                    np.column_stack([flat, pieces[:, 2:]])[fluid_piece])
