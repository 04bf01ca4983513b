"""Conservative remap of the continuum's computed cells onto the scene's observation grid.

The observation grid (``Scene.obs_axes``, spacing ``obs_dx``) need not align with the
compute grid. Each observation cell takes the area average of the computed fields over
the fluid part of its area: h, and u = (h u) / h, v = (h v) / h from the averaged
momenta (0 where the average thickness is below the dry threshold). The map goes straight
from the computed cells (one row, the lower half or the whole width, see
:class:`~solvers.continuum.grid.ComputeGrid`) to the observation cells: rows of the mirrored
half enter with their cross-slope momentum reversed, the single row of a 1D run stands for
every row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..geometry import obstacle_mask
from ..scene import Scene
from .grid import ComputeGrid
from .kernels import GHOST

__all__ = ["ObservationRemap", "build_remap", "overlap_matrix"]


def overlap_matrix(src_edges: np.ndarray, dst_edges: np.ndarray) -> np.ndarray:
    """R[k, i] = length of overlap of source cell i with destination cell k / width of k.

    ``R @ f`` is the conservative (interval-average) remap of a cell field f.
    """
    lo = np.maximum(dst_edges[:-1, None], src_edges[None, :-1])
    hi = np.minimum(dst_edges[1:, None], src_edges[None, 1:])
    return np.clip(hi - lo, 0.0, None) / np.diff(dst_edges)[:, None]


def _csr(dense: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row pointers, column indices, values) of the nonzeros of a 2D array, row by row."""
    rows, cols = np.nonzero(dense)
    pointers = np.searchsorted(rows, np.arange(dense.shape[0] + 1)).astype(np.int64)
    return pointers, cols.astype(np.int64), dense[rows, cols]


@dataclass(frozen=True)
class ObservationRemap:
    """Sparse maps from the computed cells to the observation grid, ready for the kernel.

    ``rows``: per observation row, the computed rows and their weights for h and h u
    (``even``) and for h v (``odd``: negative for rows standing mirrored); ``cols``: per
    observation column, the computed columns and weights; ``scale``: 1 / fluid fraction
    of each observation cell, 0 in obstacles and in cells without fluid.
    """

    row_pointers: np.ndarray
    row_index: np.ndarray
    row_even: np.ndarray
    row_odd: np.ndarray
    col_pointers: np.ndarray
    col_index: np.ndarray
    col_weight: np.ndarray
    scale: np.ndarray
    solid: np.ndarray
    """Observation cells whose centres lie inside an obstacle."""

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """The kernel's arguments (row_pointers ... scale) in :func:`remap_fields`' order."""
        return (self.row_pointers, self.row_index, self.row_even, self.row_odd,
                self.col_pointers, self.col_index, self.col_weight, self.scale)


def build_remap(grid: ComputeGrid, scene: Scene, fluid: np.ndarray | None = None) -> ObservationRemap:
    """The remap of ``grid``'s computed cells onto ``scene``'s observation grid.

    ``fluid``: the fluid fraction of each computed cell (ny, nx); default 1 outside the
    obstacle mask, 0 inside. With cut cells the fields remapped are the fraction times the
    state (content per cell area).
    """
    c = scene.chute
    ny_o, nx_o = scene.obs_shape()
    Ry = overlap_matrix(np.linspace(c.y_min, c.y_max, grid.ny_full + 1), np.linspace(c.y_min, c.y_max, ny_o + 1))
    Rx = overlap_matrix(np.linspace(c.x_min, c.x_max, grid.nx + 1), np.linspace(c.x_min, c.x_max, nx_o + 1))
    # whole-width row -> computed row and the sign of v there
    full_rows = np.arange(grid.ny_full)
    if grid.mode == "1d":
        source, sign = np.zeros(grid.ny_full, dtype=int), np.ones(grid.ny_full)
    elif grid.mode == "half":
        mirrored = full_rows >= grid.ny
        source = np.where(mirrored, grid.ny_full - 1 - full_rows, full_rows)
        sign = np.where(mirrored, -1.0, 1.0)
    else:
        source, sign = full_rows, np.ones(grid.ny_full)
    even = np.zeros((ny_o, grid.ny))
    odd = np.zeros((ny_o, grid.ny))
    for row in full_rows:
        even[:, source[row]] += Ry[:, row]
        odd[:, source[row]] += sign[row] * Ry[:, row]
    pattern = (even != 0.0) | (odd != 0.0)
    row_pointers, row_index, _ = _csr(pattern.astype(float))
    if fluid is None:
        fluid = ~grid.solid[grid.interior]
    # einsum, not @: a BLAS matrix product leaves OpenBLAS's worker threads spinning for
    # ~0.1 s of CPU after every solver construction
    fraction = np.einsum("ij,jk->ik", np.einsum("ij,jk->ik", Ry, grid.expand(fluid).astype(float)), Rx.T)
    solid = obstacle_mask(*scene.obs_axes(), scene)
    scale = np.where(solid | (fraction <= 0.0), 0.0, 1.0 / np.where(fraction > 0.0, fraction, 1.0))
    col_pointers, col_index, col_weight = _csr(Rx)
    return ObservationRemap(row_pointers=row_pointers, row_index=row_index,
                            row_even=even[pattern], row_odd=odd[pattern],
                            col_pointers=col_pointers, col_index=col_index, col_weight=col_weight,
                            scale=scale, solid=solid)


@njit(cache=True)
def remap_fields(h, m, n, row_pointers, row_index, row_even, row_odd, col_pointers, col_index,
                 col_weight, scale, h_dry, out, work):
    """Observation h (m), u and v (m/s) into ``out`` (3, NY_obs, NX_obs) from the computed
    fields with ghosts (see :class:`ObservationRemap`); ``work`` is (3, nx) scratch."""
    ny_o, nx_o = scale.shape
    nx = work.shape[1]
    g = GHOST
    for k in range(ny_o):
        work[:] = 0.0
        for p in range(row_pointers[k], row_pointers[k + 1]):
            j = row_index[p] + g
            we, wo = row_even[p], row_odd[p]
            for i in range(nx):
                work[0, i] += we * h[j, g + i]
                work[1, i] += we * m[j, g + i]
                work[2, i] += wo * n[j, g + i]
        for col in range(nx_o):
            s = scale[k, col]
            hs = 0.0
            ms = 0.0
            ns = 0.0
            if s > 0.0:
                for p in range(col_pointers[col], col_pointers[col + 1]):
                    i = col_index[p]
                    w = col_weight[p]
                    hs += w * work[0, i]
                    ms += w * work[1, i]
                    ns += w * work[2, i]
                hs *= s
            out[0, k, col] = hs
            if hs > h_dry:
                out[1, k, col] = ms * s / hs
                out[2, k, col] = ns * s / hs
            else:
                out[1, k, col] = 0.0
                out[2, k, col] = 0.0
