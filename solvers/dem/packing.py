"""Parcels for the scene's ``initial`` material blocks: a seeded loose packing.

The blocks are laid on one lattice of columns of spacing a >= ``PACK_SPACING`` d_max
(d_max the largest parcel diameter) spread evenly over the domain's x range and the
simulated cross-slope span (at least a/2 from its edges, so no parcel crosses a side
wall). Each column owes the mass rho_s h of the blocks over it (rho_s the scene's
``material.density``; parcels rho_p dense owe solid volume h rho_s / rho_p), integrated on a
``SUBSAMPLES`` x ``SUBSAMPLES`` grid of points (a later block replaces earlier ones where
they overlap, as in the continuum; h is the continuum's solid-equivalent thickness), and
moves at their mass-weighted velocity (u, v, 0), without spin. Parcels (diameters uniform
in d (1 -/+ s), from a generator seeded by the run's seed) are stacked from the bed up,
jittered by less than (a - d_max) / 2 per axis, while the next one fits in what is owed
(a parcel that does not fit waits for the next column), the remainder carried on: the packing holds the blocks' mass to
within one parcel (and the sub-sampling of the blocks' edges). Points inside an obstacle
owe nothing (the continuum's solid cells stay empty); columns within a/2 of its surface
hand what they owe on to the next column.

The packing is **not settled**: a jittered simple-cubic arrangement (solid fraction about
0.5 for one size, looser than a dense flow's 0.55-0.6) that compacts under gravity in its
first moments, whereas the continuum's block starts in its own hydrostatic state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..geometry import signed_distance
from ..scene import MaterialBlock, Obstacle
from .inlet import mean_cube

__all__ = ["PACK_SPACING", "SUBSAMPLES", "pack_blocks"]

PACK_SPACING = 1.02
"""Smallest lattice spacing of the packing / largest parcel diameter."""
SUBSAMPLES = 8
"""Points per column side at which the blocks' thickness is sampled."""


def _blocks(ob: Obstacle, x: float, y: float, clearance: float) -> bool:
    """Whether a parcel at (x, y) would lie within ``clearance`` (m) of the obstacle."""
    if ob.shape == "cylinder":
        return math.hypot(x - ob.center[0], y - ob.center[1]) < ob.radius + clearance
    return float(signed_distance(ob, x, y)[0]) < clearance


def _column_loads(blocks: Sequence[MaterialBlock], full_y: tuple[float, float],
                  obstacles: Sequence[Obstacle], xs, ys, dx: float, dy: float):
    """Solid-equivalent volume (m^3) and mean (u, v) owed by each column (nx, ny)."""
    offsets = (np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES - 0.5
    px = (xs[:, None] + dx * offsets[None, :]).reshape(-1)
    py = (ys[:, None] + dy * offsets[None, :]).reshape(-1)
    h = np.zeros((len(px), len(py)))
    u, v = np.zeros_like(h), np.zeros_like(h)
    for block in blocks:
        (x0, x1), (y0, y1) = block.x_range, block.y_range or full_y
        inside = np.outer((px >= x0) & (px <= x1), (py >= y0) & (py <= y1))
        h[inside], u[inside], v[inside] = block.h, block.u, block.v
    for ob in obstacles:
        if ob.shape == "cylinder":
            h[np.hypot(px[:, None] - ob.center[0], py[None, :] - ob.center[1]) < ob.radius] = 0.0
        else:
            PX, PY = np.meshgrid(px, py, indexing="ij")
            h[signed_distance(ob, PX, PY)[0] < 0.0] = 0.0
    shape = (len(xs), SUBSAMPLES, len(ys), SUBSAMPLES)
    area = dx * dy / SUBSAMPLES**2
    volume = (h * area).reshape(shape).sum(axis=(1, 3))
    mom_u = (h * u * area).reshape(shape).sum(axis=(1, 3))
    mom_v = (h * v * area).reshape(shape).sum(axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        return volume, np.nan_to_num(mom_u / volume), np.nan_to_num(mom_v / volume)


def pack_blocks(blocks: Sequence[MaterialBlock], x_range: tuple[float, float],
                y_span: tuple[float, float], full_y: tuple[float, float],
                obstacles: Sequence[Obstacle], diameter: float, dispersity: float,
                seed: int, solid_per_depth: float = 1.0
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (n, 3), velocities (n, 3) and radii (n,) of the blocks' parcels over
    ``x_range`` x ``y_span`` (``full_y`` stands for a block's missing y_range);
    ``solid_per_depth``: solid volume per block volume (the scene's solid fraction when
    its h is a bulk depth, ``docs/density.md``; 1 when h is solid-equivalent)."""
    if not blocks:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    d_lo, d_hi = diameter * (1.0 - dispersity), diameter * (1.0 + dispersity)
    a = PACK_SPACING * d_hi
    (x0, x1), (y0, y1) = x_range, y_span
    nx, ny = max(1, int((x1 - x0) / a)), max(1, int((y1 - y0) / a))
    dx, dy = (x1 - x0) / nx, (y1 - y0) / ny
    xs, ys = x0 + dx * (np.arange(nx) + 0.5), y0 + dy * (np.arange(ny) + 0.5)
    volume, u, v = _column_loads(blocks, full_y, obstacles, xs, ys, dx, dy)
    mean_volume = math.pi / 6.0 * mean_cube(diameter, dispersity)
    rng = np.random.default_rng(int(seed))

    def draw() -> float:
        return float(rng.uniform(d_lo, d_hi)) if d_hi > d_lo else diameter

    pos, vel, rad = [], [], []
    owed, d = 0.0, draw()
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            owed += volume[i, j] * solid_per_depth / mean_volume
            if any(_blocks(ob, x, y, 0.5 * a) for ob in obstacles):
                continue
            k = 0
            while math.pi / 6.0 * d**3 / mean_volume <= owed + 1e-9:
                owed -= math.pi / 6.0 * d**3 / mean_volume
                pos.append((x, y, (k + 0.5) * a))
                vel.append((u[i, j], v[i, j], 0.0))
                rad.append(0.5 * d)
                k += 1
                d = draw()
    if not pos:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    jitter = 0.45 * (a - d_hi)
    positions = np.array(pos) + rng.uniform(-jitter, jitter, size=(len(pos), 3))
    return positions, np.array(vel), np.array(rad)
