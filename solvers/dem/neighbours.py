"""Linked-cell neighbour search with a hashed cell table (O(N), no per-step allocation).

Space is cut into cubic cells no smaller than the largest contact distance, so every
contact partner of a particle lies in its own or one of the 26 adjacent cells. Cells are
hashed into a table of ``2^k >= 2 N`` buckets and the particles counting-sorted by bucket,
which keeps memory proportional to the particle count whatever the size of the chute.
Each particle's exact cell key is stored too, so a bucket shared by two cells never yields
a particle twice. A periodic cross-slope direction wraps cell indices; it needs at least
three cells across.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["CellGrid", "build_cells", "cell_key", "hash_key"]

_OFFSET = 1 << 20
_MASK21 = (1 << 21) - 1


@njit(cache=True, inline="always")
def cell_key(cx, cy, cz):
    """One int64 per cell from its integer indices (each in (-2^20, 2^20))."""
    return ((cx + _OFFSET) << 42) | ((cy + _OFFSET) << 21) | (cz + _OFFSET)


@njit(cache=True, inline="always")
def hash_key(key, table_mask):
    """Bucket of a cell key in a table of ``table_mask + 1`` buckets."""
    h = (key * 0x9E3779B97F4A7C15) & 0x7FFFFFFFFFFFFFFF
    return (h >> 17) & table_mask


@njit(cache=True, inline="always")
def cell_index(value, origin, inv_size):
    return int(math.floor((value - origin) * inv_size))


@njit(cache=True)
def build_cells(pos, n, origin, inv_size, periodic_cells, keys, bucket_start, order,
                table_mask):
    """Sort particles 0..n-1 into hashed cells.

    ``origin`` (3,) and ``inv_size`` (3,) map positions to integer cell indices; when
    ``periodic_cells`` > 0 the y index wraps modulo that many cells. Fills ``keys`` (cell
    key per particle), ``bucket_start`` (table_mask + 2,) and ``order`` (particles by bucket).
    """
    nb = table_mask + 1
    for b in range(nb + 1):
        bucket_start[b] = 0
    for i in range(n):
        cx = cell_index(pos[i, 0], origin[0], inv_size[0])
        cy = cell_index(pos[i, 1], origin[1], inv_size[1])
        if periodic_cells > 0:
            cy = cy % periodic_cells
        cz = cell_index(pos[i, 2], origin[2], inv_size[2])
        k = cell_key(cx, cy, cz)
        keys[i] = k
        bucket_start[hash_key(k, table_mask) + 1] += 1
    for b in range(nb):
        bucket_start[b + 1] += bucket_start[b]
    # fill from the back of each bucket so each bucket lists particles in index order
    for i in range(n - 1, -1, -1):
        b = hash_key(keys[i], table_mask)
        bucket_start[b + 1] -= 1
        order[bucket_start[b + 1]] = i
    # bucket_start[b + 1] now holds the start of bucket b: shift down by one slot
    for b in range(nb):
        bucket_start[b] = bucket_start[b + 1]
    bucket_start[nb] = n

class CellGrid:
    """Scratch arrays and geometry of the hashed cell grid for up to ``capacity`` particles."""

    def __init__(self, capacity: int, cell_size: float, origin, y_period: float | None):
        self.cell_size = float(cell_size)
        self.origin = np.asarray(origin, dtype=np.float64)
        inv = 1.0 / self.cell_size
        self.periodic_cells = 0
        self.inv_size = np.array([inv, inv, inv])
        if y_period is not None:
            cells = int(y_period / self.cell_size)
            if cells < 3:
                raise ValueError(
                    f"a periodic width of {y_period:.4g} m holds fewer than 3 cells of "
                    f"{self.cell_size:.4g} m; widen lateral_width to at least "
                    f"{3 * self.cell_size:.4g} m"
                )
            self.periodic_cells = cells
            self.inv_size[1] = cells / y_period
        self.resize(capacity)

    def resize(self, capacity: int) -> None:
        nb = 1 << max(4, math.ceil(math.log2(2 * max(capacity, 1))))
        self.table_mask = nb - 1
        self.keys = np.zeros(capacity, dtype=np.int64)
        self.order = np.zeros(capacity, dtype=np.int64)
        self.bucket_start = np.zeros(nb + 1, dtype=np.int64)
