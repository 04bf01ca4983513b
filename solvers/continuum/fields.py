"""The continuum step's arrays, described once: the work arrays and the scene's geometry.

The kernels (:mod:`solvers.continuum.step`, :mod:`solvers.continuum.kernels`,
:mod:`solvers.continuum.hancock`, :mod:`solvers.continuum.earth`) receive them as two named
tuples, built once by the solver: a :class:`Workspace` (the state and everything a step
writes) and a :class:`Geometry` (the obstacles on the grid, read only), next to the scalar
parameter arrays of :mod:`solvers.continuum.params`. A
:class:`~solvers.continuum.batch.SolverBatch` holds one of each per scene in numba typed
lists. Shapes are for a grid of (NY, NX) cells including ghosts; the state, stage and flux
arrays stack the components (h, m, n) = (h, h u, h v) along their first axis, indexed by
:data:`H`, :data:`M`, :data:`N`.

A kernel binds the arrays it uses one per statement (``fx = ws.fx``), never several in one
tuple assignment (``fx, fy, lo, hi = ws.fx, ...``): numba 0.68's parallel loops do not see
arrays unpacked from a built tuple (four or more names) as the arguments' own and drop their
writes (numba PR #7167, open).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Geometry", "H", "M", "N", "Workspace"]

H, M, N = 0, 1, 2
"""Components of the state, stage, flux and content stacks: thickness h (m), momenta
m = h u and n = h v (m^2/s) and their fluxes."""


class Workspace(NamedTuple):
    """Every array a time step reads or writes besides the scene's geometry."""

    U: np.ndarray
    """State (3, NY, NX): h (m), m = h u and n = h v (m^2/s)."""
    U1: np.ndarray
    """First Runge-Kutta stage (3, NY, NX) (kp-rk2 only)."""
    U2: np.ndarray
    """Result of the step (3, NY, NX); the solver swaps it with ``U`` after each step."""
    vel: np.ndarray
    """Desingularised cell velocities u, v (2, NY, NX), m/s."""
    earth: np.ndarray
    """Earth-pressure coefficients K_x, K_y per cell (2, NY, NX); 1 unless Savage-Hutter's."""
    k_rate: np.ndarray
    """Per row, the largest rate nu / dx^2 of the earth-pressure switch's bulk viscosity (NY,), 1/s."""
    faces: np.ndarray
    """Face states of every cell (12, NY, NX): (h, u, v) on its west, east, south and
    north faces (muscl-hancock's half-step predictor; empty for kp-rk2)."""
    fx: np.ndarray
    """Fluxes through the x-faces (3, NY, NX + 1)."""
    fy: np.ndarray
    """Fluxes through the y-faces (3, NY + 1, NX)."""
    content: np.ndarray
    """Cut cells: each cell's content after the step, before merging (3, NY, NX)."""
    share: np.ndarray
    """Scratch per cell (NY, NX) (muscl-hancock only): each cell's content for the draining
    limiter, then (cut cells) the fluid fraction of its merged group."""
    drain: np.ndarray
    """Per cell, the fraction of its outgoing fluxes it can supply in one step (NY, NX)."""
    rest: np.ndarray
    """Cells at rest at the start of the step (NY, NX), bool."""
    row_buffers: np.ndarray
    """Two rows of y-face states per thread block (blocks, 2, 6, NX) (kp-rk2 only)."""
    lo: np.ndarray
    """First active column per row (NY,)."""
    hi: np.ndarray
    """Last active column per row (NY,); lo > hi: nothing active."""
    copied: np.ndarray
    """Rows whose cells west of the uniform block's end are copied from the representative row."""
    ax: np.ndarray
    """Largest |u| + c per row (NY,), m/s."""
    ay: np.ndarray
    """Largest |v| + c per row (NY,), m/s."""
    bad: np.ndarray
    """Per row, the first column holding a non-finite or negative thickness, else -1."""
    out: np.ndarray
    """Step accumulators: inflow volume, outflow volume (m^3 per area factor), cells
    computed, the failing stage."""

    @classmethod
    def allocate(cls, shape: tuple[int, int], threads: int, two_stage: bool, cut: bool) -> Workspace:
        """The arrays for a (NY, NX) grid, as :meth:`clear` sets them; the stage and row
        buffers only for ``two_stage``, the cut-cell arrays only for ``cut``."""
        ny, nx = shape
        stage = (3, ny, nx) if two_stage else (3, 0, 0)
        ws = cls(
            U=np.empty((3, ny, nx)), U1=np.empty(stage), U2=np.empty((3, ny, nx)),
            vel=np.empty((2, ny, nx)), earth=np.empty((2, ny, nx)), k_rate=np.empty(ny),
            faces=np.empty((0, 0, 0) if two_stage else (12, ny, nx)),
            fx=np.empty((3, ny, nx + 1)), fy=np.empty((3, ny + 1, nx)),
            content=np.empty((3, ny, nx) if cut else (3, 0, 0)),
            share=np.empty((0, 0) if two_stage else (ny, nx)),
            drain=np.empty((0, 0) if two_stage else (ny, nx)),
            rest=np.empty((ny, nx), dtype=np.bool_),
            row_buffers=np.empty((min(threads, ny), 2, 6, nx) if two_stage else (1, 2, 6, 0)),
            lo=np.empty(ny, dtype=np.int64), hi=np.empty(ny, dtype=np.int64),
            copied=np.empty(ny, dtype=np.bool_),
            ax=np.empty(ny), ay=np.empty(ny),
            bad=np.empty(ny, dtype=np.int64), out=np.empty(4),
        )
        ws.clear()
        return ws

    def swapped(self) -> Workspace:
        """The same arrays with ``U`` and ``U2`` exchanged (the step's result becomes the state)."""
        return self._replace(U=self.U2, U2=self.U)

    def clear(self) -> None:
        """Every array at its starting value (:data:`START_VALUES`, else 0): a new workspace's,
        a reset's (so a reset solver holds nothing of its previous runs)."""
        for name, array in zip(self._fields, self, strict=True):
            array.fill(START_VALUES.get(name, 0))


START_VALUES = {"earth": 1.0, "drain": 1.0, "bad": -1}
"""The work arrays that do not start at 0, and their value: K = 1 (hydrostatic), all of a
cell's outgoing fluxes suppliable, no bad cell."""


class Geometry(NamedTuple):
    """The obstacles on the padded compute grid, read only by the step (see
    :mod:`solvers.continuum.cutcell`); the cut-cell arrays are read only with cut cells
    (``iparams[CUT]``) and are empty stand-ins otherwise."""

    solid: np.ndarray
    """Cells without fluid (NY, NX), bool, ghost rows filled by the lateral rules."""
    blocked: np.ndarray
    """Cells that are not wholly fluid (NY, NX), bool: the uniform-row block ends at them
    (``solid`` on the staircase)."""
    alpha: np.ndarray
    """Fluid area fraction of each cell (NY, NX); (0, 0) on the staircase."""
    ap_x: np.ndarray
    """Open fraction of each x-face (NY, NX + 1); (0, 0) on the staircase."""
    ap_y: np.ndarray
    """Open fraction of each y-face (NY + 1, NX); (0, 0) on the staircase."""
    wall: np.ndarray
    """Per cell, the aperture imbalances along x and y over dx, dy and their vector's length
    (3, NY, NX), 1/m (:meth:`~solvers.continuum.cutcell.CutCells.wall_normals`); (3, 0, 0) on
    the staircase."""
    piece_start: np.ndarray
    """Per flat cell index f (NY NX + 1,), int64: the cell's wall pieces are
    ``pieces[:, piece_start[f]:piece_start[f + 1]]`` (:meth:`~solvers.continuum.cutcell.
    CutCells.wall_pieces`; none: the cell's wall is ``wall``'s single normal); (0,) on the
    staircase."""
    pieces: np.ndarray
    """The wall pieces of the cells a polygon's edges cross (3, P), as ``wall`` per piece,
    1/m; (3, 0) on the staircase."""
    merge_from: np.ndarray
    """Flat index (j NX + i) of each small cell merged into a neighbour (K,), int64."""
    merge_to: np.ndarray
    """Flat index of the cell each ``merge_from`` cell merges into (K,), int64."""
