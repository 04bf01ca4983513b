"""Coarse-graining DEM particles onto the scene's observation grid and a side view.

Each particle is shared among the columns (cells of the x-y observation grid) its sphere
overlaps, in proportion to its volume in each (separable sphere-cap weights, see
``_deposit``): a column only as wide as a particle, or next to a wall or the mirror line of
a half domain, still reads the material over it. Per column:

* ``volume`` (m^3): the solid volume, ``mass`` (kg) and mass-weighted depth-averaged
  velocities ``u``, ``v`` (m/s; 0 where the column is empty);
* the **solid-volume thickness** h = volume / (cell area x phi_b), phi_b the bulk solid
  fraction: the depth of a dense layer holding the column's material, comparable with a
  flow depth. (volume / cell area alone is the solid-equivalent thickness, phi = 1, the
  convention of the paper's inlet m_dot = h0 W u0 rho_s.)
* the **free-surface height** h_fs = 2 z_bar, z_bar the solid-volume-weighted mean height of
  particle centres over the column above the bed (exact for a uniform layer, insensitive to a
  few saltating particles, unlike the highest particle).

phi_b is measured in the dense flow: the total solid volume over the total volume under the
free surface, sum V / sum (A h_fs), over columns at least ``DENSE_DEPTH`` particle
diameters deep. A mirror line makes every particle count twice (itself and its image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["ColumnFields", "DENSE_DEPTH", "column_fields", "side_view"]

DENSE_DEPTH = 3.0
"""Free-surface height, in parcel diameters, from which a column counts as dense flow."""


@njit(cache=True, inline="always")
def _below(s, r):
    """Fraction of a sphere's volume (radius r) below a plane at signed offset s from its centre."""
    if s <= -r:
        return 0.0
    if s >= r:
        return 1.0
    t = s / r
    return 0.25 * (1.0 + t) ** 2 * (2.0 - t)


@njit(cache=True, inline="always")
def _footprint(c, r, start, step, count, weights):
    """Fractions of a sphere (centre c, radius r) over the slabs of a 1D grid into ``weights``.

    The first and last slab extend to infinity, so the fractions always sum to one.
    Returns the first slab index and the number of slabs touched.
    """
    k0 = max(0, min(count - 1, int(math.floor((c - r - start) / step))))
    k1 = max(0, min(count - 1, int(math.floor((c + r - start) / step))))
    below = 0.0
    for k in range(k0, k1 + 1):
        upper = 1.0 if k == count - 1 else _below(start + (k + 1) * step - c, r)
        weights[k - k0] = upper - below
        below = upper
    return k0, k1 - k0 + 1


@njit(cache=True)
def _deposit(pos, vel, rad, mass, select, x0, dx, nx, y0, dy, ny, mirror_y, out):
    """Accumulate volume, mass, x- and y-momentum and volume x height per column.

    Each particle is spread over the columns its sphere overlaps, with the separable
    weights f_x f_y of its volume fractions per slab along x and along y (sphere caps),
    so a column holds the parts of the spheres inside it rather than the spheres whose
    centres it contains; particles overhanging the grid's edges count in the edge
    columns. ``out`` (5, ny, nx) is zeroed first. ``mirror_y`` (NaN for none) adds each
    particle's image about y = mirror_y. Particles whose centres lie outside the x
    range are left out.
    """
    out[:] = 0.0
    images = 1 if math.isnan(mirror_y) else 2
    r_max = rad.max() if rad.shape[0] > 0 else 0.0
    wx = np.empty(min(nx, int(2.0 * r_max / dx) + 2))
    wy = np.empty(min(ny, int(2.0 * r_max / dy) + 2))
    x_end = x0 + dx * nx
    for p in range(pos.shape[0]):
        if not select[p] or pos[p, 0] < x0 or pos[p, 0] >= x_end:
            continue
        r = rad[p]
        vol = 4.0 / 3.0 * math.pi * r**3
        i0, ni = _footprint(pos[p, 0], r, x0, dx, nx, wx)
        for image in range(images):
            y = pos[p, 1] if image == 0 else 2.0 * mirror_y - pos[p, 1]
            vy = vel[p, 1] if image == 0 else -vel[p, 1]
            j0, nj = _footprint(y, r, y0, dy, ny, wy)
            for b in range(nj):
                for a in range(ni):
                    w = wx[a] * wy[b]
                    if w == 0.0:
                        continue
                    j, i = j0 + b, i0 + a
                    out[0, j, i] += w * vol
                    out[1, j, i] += w * mass[p]
                    out[2, j, i] += w * mass[p] * vel[p, 0]
                    out[3, j, i] += w * mass[p] * vy
                    out[4, j, i] += w * vol * pos[p, 2]


@dataclass(frozen=True)
class ColumnFields:
    """Column sums and averages on an (ny, nx) grid (see the module docstring)."""

    volume: np.ndarray
    mass: np.ndarray
    u: np.ndarray
    v: np.ndarray
    surface: np.ndarray
    cell_area: float

    def thickness(self, solid_fraction: float) -> np.ndarray:
        """Solid-volume thickness volume / (cell area x solid_fraction), m."""
        return self.volume / (self.cell_area * solid_fraction)

    def bulk_solid_fraction(self, diameter: float) -> float | None:
        """phi_b over columns with h_fs >= DENSE_DEPTH diameters, or None if there are none."""
        dense = self.surface >= DENSE_DEPTH * diameter
        if not dense.any():
            return None
        return float(self.volume[dense].sum() / (self.cell_area * self.surface[dense].sum()))


def column_fields(pos, vel, rad, mass, select, x_edges: tuple[float, float, int],
                  y_edges: tuple[float, float, int], mirror_y: float | None = None) -> ColumnFields:
    """Coarse-grain the selected particles on the grid ``(start, spacing, count)`` per axis."""
    x0, dx, nx = x_edges
    y0, dy, ny = y_edges
    out = np.zeros((5, ny, nx))
    _deposit(pos, vel, rad, mass, np.asarray(select, dtype=np.bool_), x0, dx, nx, y0, dy, ny,
             math.nan if mirror_y is None else mirror_y, out)
    volume, m, px, py, vz = out
    filled = m > 0.0
    u = np.divide(px, m, out=np.zeros_like(m), where=filled)
    v = np.divide(py, m, out=np.zeros_like(m), where=filled)
    surface = 2.0 * np.divide(vz, volume, out=np.zeros_like(m), where=volume > 0.0)
    return ColumnFields(volume=volume, mass=m, u=u, v=v, surface=surface, cell_area=dx * dy)


def side_view(pos, vel, mass, select, y_centre: float, band: float,
              x_edges: np.ndarray, z_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mass-weighted downslope u and bed-normal w (m/s) on an (nz, nx) x-z grid from the
    selected particles within ``band / 2`` of y = y_centre (the paper's Fig. 12 view);
    empty bins hold 0."""
    near = np.asarray(select, bool) & (np.abs(pos[:, 1] - y_centre) <= 0.5 * band)
    x, z, m = pos[near, 0], pos[near, 2], mass[near]
    bins = (z_edges, x_edges)
    total, _, _ = np.histogram2d(z, x, bins=bins, weights=m)
    mu, _, _ = np.histogram2d(z, x, bins=bins, weights=m * vel[near, 0])
    mw, _, _ = np.histogram2d(z, x, bins=bins, weights=m * vel[near, 2])
    filled = total > 0.0
    return (np.divide(mu, total, out=np.zeros_like(total), where=filled),
            np.divide(mw, total, out=np.zeros_like(total), where=filled))
