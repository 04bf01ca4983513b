"""Linked-cell neighbour search on a dense grid over the particles' bounding box (O(N)).

Every step the particles are counting-sorted into cubic cells no smaller than the largest
contact distance, so each contact partner of a particle lies in its own or one of the 26
adjacent cells. Cells are numbered x fastest, so the three cells adjacent along x are one
contiguous run of the sorted order: a particle scans 9 runs. The grid spans the bounding
box of the particles; should it need more than ``max_cells`` cells (a particle flung far
away) the cells are enlarged until it fits, which stays exact and only costs speed. A
periodic cross-slope direction wraps the y index; with fewer than three cells across it
uses a single cell column (every particle within the period is a candidate).

Layout of the small state arrays: ``grid_f = (x0, y0, z0, 1/size_x, 1/size_y, 1/size_z)``
and ``grid_i = (nx, ny, nz)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["CellGrid", "build_cells"]

GROWTH = 1.26
"""Factor on the cell size when the grid would exceed ``max_cells`` (about 2^(1/3))."""


@njit(cache=True)
def build_cells(pos, n, base_size, period, y_origin, grid_f, grid_i, cell_of, cell_start,
                order):
    """Choose the grid for particles 0..n-1 and sort them into it.

    ``base_size`` is the smallest allowed cell size (m), ``period`` the periodic width in y
    (0 for none) starting at ``y_origin``. Fills ``grid_f``, ``grid_i``, ``cell_of`` (cell
    of each particle), ``cell_start`` (start of each cell in ``order``, one past the end
    last) and ``order`` (particles by cell, in index order within a cell).
    """
    max_cells = cell_start.shape[0] - 1
    x_lo = x_hi = y_lo = y_hi = z_lo = z_hi = 0.0
    if n > 0:
        x_lo = x_hi = pos[0, 0]
        y_lo = y_hi = pos[0, 1]
        z_lo = z_hi = pos[0, 2]
        for i in range(1, n):
            x_lo = min(x_lo, pos[i, 0])
            x_hi = max(x_hi, pos[i, 0])
            y_lo = min(y_lo, pos[i, 1])
            y_hi = max(y_hi, pos[i, 1])
            z_lo = min(z_lo, pos[i, 2])
            z_hi = max(z_hi, pos[i, 2])
    size = base_size
    while True:
        nx = int((x_hi - x_lo) / size) + 1
        nz = int((z_hi - z_lo) / size) + 1
        if period > 0.0:
            ny = int(period / size)
            if ny < 3:
                ny = 1
            size_y = period / ny
        else:
            ny = int((y_hi - y_lo) / size) + 1
            size_y = size
        if nx * ny * nz <= max_cells:
            break
        size *= GROWTH
    grid_f[0] = x_lo
    grid_f[1] = y_origin if period > 0.0 else y_lo
    grid_f[2] = z_lo
    grid_f[3] = 1.0 / size
    grid_f[4] = 1.0 / size_y
    grid_f[5] = 1.0 / size
    grid_i[0] = nx
    grid_i[1] = ny
    grid_i[2] = nz
    n_cells = nx * ny * nz
    for c in range(n_cells + 1):
        cell_start[c] = 0
    for i in range(n):
        cx = min(nx - 1, max(0, int((pos[i, 0] - grid_f[0]) * grid_f[3])))
        cy = min(ny - 1, max(0, int((pos[i, 1] - grid_f[1]) * grid_f[4])))
        cz = min(nz - 1, max(0, int((pos[i, 2] - grid_f[2]) * grid_f[5])))
        c = cx + nx * (cy + ny * cz)
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(n_cells):
        cell_start[c + 1] += cell_start[c]
    # fill from the back so each cell lists its particles in index order, then shift
    for i in range(n - 1, -1, -1):
        c = cell_of[i]
        cell_start[c + 1] -= 1
        order[cell_start[c + 1]] = i
    for c in range(n_cells):
        cell_start[c] = cell_start[c + 1]
    cell_start[n_cells] = n


class CellGrid:
    """Scratch arrays of the cell grid for up to ``capacity`` particles.

    ``cell_size`` (m) is the largest contact distance; ``y_period`` the periodic width.
    """

    def __init__(self, capacity: int, cell_size: float, y_period: float | None,
                 y_origin: float = 0.0):
        self.cell_size = float(cell_size)
        self.period = float(y_period or 0.0)
        self.y_origin = float(y_origin)
        self.grid_f = np.zeros(6)
        self.grid_i = np.ones(3, dtype=np.int64)
        self.resize(capacity)

    def resize(self, capacity: int) -> None:
        self.cell_of = np.zeros(capacity, dtype=np.int64)
        self.order = np.zeros(capacity, dtype=np.int64)
        self.cell_start = np.zeros(8 * capacity + 4097, dtype=np.int64)

    def build(self, pos: np.ndarray, n: int) -> None:
        build_cells(pos, n, self.cell_size, self.period, self.y_origin, self.grid_f,
                    self.grid_i, self.cell_of, self.cell_start, self.order)

