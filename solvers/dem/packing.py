"""Parcels for the scene's ``initial`` material blocks: a seeded loose packing of each block.

A block of thickness h (solid-equivalent, like the continuum's: mass rho_s h per area)
over a rectangle becomes parcels on a jittered simple-cubic packing of spacing
a = ``PACK_SPACING`` d_max (solid fraction about 0.5 for one size), columns spread
evenly over the rectangle (at least a/2 from its edges, so no parcel crosses a side wall)
and filled from the bed up. Each column owes rho_s h times its area; parcels (diameters
uniform in d (1 -/+ s), from a generator seeded by the run's seed and the block's index)
are stacked while the next one fits in what is owed, the remainder carried on to the next
column, so a block holds its mass to within one parcel. Columns inside an obstacle get
none (as the continuum leaves solid cells empty). Every parcel moves at the block's (u, v, 0)
without spin.

The packing is **not settled**: it is looser than a dense flow (about 0.5 against 0.55-0.6)
and collapses under gravity in its first moments, as the continuum's block, which starts
at rest in its own hydrostatic state, does not. A later block replaces the parcels of the
earlier ones within it and within a/2 around it (no overlapping parcels), as the
continuum's later blocks override earlier ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..scene import MaterialBlock, Obstacle
from .inlet import mean_cube

__all__ = ["PACK_SPACING", "pack_blocks"]

PACK_SPACING = 1.02
"""Lattice spacing of a block's packing / largest parcel diameter."""


def _block_parcels(block: MaterialBlock, x_range, y_range, obstacles: Sequence[Obstacle],
                   diameter: float, dispersity: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(positions (n, 3), radii (n,)) of one block's packing over x_range x y_range."""
    d_lo, d_hi = diameter * (1.0 - dispersity), diameter * (1.0 + dispersity)
    a = PACK_SPACING * d_hi
    jitter = 0.45 * (a - d_hi)
    (x0, x1), (y0, y1) = x_range, y_range
    nx, ny = max(1, int((x1 - x0) / a)), max(1, int((y1 - y0) / a))
    dx, dy = (x1 - x0) / nx, (y1 - y0) / ny
    xs, ys = x0 + dx * (np.arange(nx) + 0.5), y0 + dy * (np.arange(ny) + 0.5)
    mean_volume = math.pi / 6.0 * mean_cube(diameter, dispersity)
    owed_per_column = block.h * dx * dy / mean_volume
    pos, rad = [], []
    owed = 0.0
    for x in xs:
        for y in ys:
            if any(math.hypot(x - ob.center[0], y - ob.center[1]) < ob.radius + 0.5 * a
                   for ob in obstacles):
                continue
            owed += owed_per_column
            k = 0
            while True:
                d = rng.uniform(d_lo, d_hi) if d_hi > d_lo else diameter
                share = math.pi / 6.0 * d**3 / mean_volume
                if share > owed + 1e-9:
                    break
                owed -= share
                pos.append((x, y, (k + 0.5) * a))
                rad.append(0.5 * d)
                k += 1
    if not pos:
        return np.zeros((0, 3)), np.zeros(0)
    pos = np.array(pos) + rng.uniform(-jitter, jitter, size=(len(pos), 3))
    return pos, np.array(rad)


def pack_blocks(blocks: Sequence[MaterialBlock], y_span: tuple[float, float],
                full_y: tuple[float, float], obstacles: Sequence[Obstacle], diameter: float,
                dispersity: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (n, 3), velocities (n, 3) and radii (n,) of every block's parcels within
    the simulated cross-slope span ``y_span`` (``full_y`` stands for a block's missing
    y_range), later blocks replacing earlier ones (see the module docstring)."""
    a = PACK_SPACING * diameter * (1.0 + dispersity)
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for k, block in enumerate(blocks):
        (x0, x1) = block.x_range
        y0, y1 = block.y_range or full_y
        y0, y1 = max(y0, y_span[0]), min(y1, y_span[1])
        if y1 <= y0:
            continue
        rng = np.random.default_rng([int(seed), k])
        pos, rad = _block_parcels(block, (x0, x1), (y0, y1), obstacles, diameter, dispersity,
                                  rng)
        vel = np.tile([block.u, block.v, 0.0], (len(pos), 1))
        for j, (p, v, r) in enumerate(parts):
            covered = ((p[:, 0] > x0 - 0.5 * a) & (p[:, 0] < x1 + 0.5 * a)
                       & (p[:, 1] > y0 - 0.5 * a) & (p[:, 1] < y1 + 0.5 * a))
            parts[j] = (p[~covered], v[~covered], r[~covered])
        parts.append((pos, vel, rad))
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return tuple(np.concatenate(arrays) for arrays in zip(*parts, strict=True))  # type: ignore[return-value]
