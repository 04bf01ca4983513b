"""Coarse-graining DEM particles onto the scene's observation grid and a side view.

Each particle's mass is shared among the columns (cells of the x-y observation grid) with
cell-integrated weights of a separable kernel about its centre, in the spirit of MercuryCG:

* width w = 0: the sphere's own volume (separable sphere-cap fractions, ``_below``), so a
  column only as wide as a particle, or next to a wall, still reads the material over it;
* width w > 0: a Gaussian of standard deviation w per axis, cut off at ``CUTOFF`` w and
  normalised over the cut. Wider kernels trade resolution for smoothness: with parcels
  larger than the cells the w = 0 fields are grainy.

Kernel tails beyond the grid's edges are folded back into it (mirrored at walls, inlet and
outflow; wrapped across periodic sides), and columns inside obstacles (``fluid`` False)
receive nothing: each particle's weights are renormalised over the fluid columns it
reaches. Every particle's weights sum to one, so the columns hold exactly (to round-off)
the mass of the selected particles. Per column:

* ``volume`` (m^3): the solid volume, ``mass`` (kg) and mass-weighted depth-averaged
  velocities ``u``, ``v`` (m/s; 0 where the column is empty);
* the **solid-equivalent thickness** h = mass / (rho_s x cell area) = volume / cell area
  (``thickness``): the depth of the column's material packed solid, the continuum's
  convention (the paper's inlet m_dot = h0 W u0 rho_s, Eq. 15);
* the **free-surface height** h_fs = 2 z_bar, z_bar the solid-volume-weighted mean height of
  particle centres over the column above the bed (exact for a uniform layer, insensitive to a
  few saltating particles, unlike the highest particle);
* the column **solid fraction** h / h_fs (0 where empty).

The bulk solid fraction of the dense flow is sum V / sum (A h_fs) over columns at least
``DENSE_DEPTH`` particle diameters deep. A mirror line makes every particle count twice
(itself and its image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["CUTOFF", "ColumnFields", "DENSE_DEPTH", "column_fields", "side_view"]

DENSE_DEPTH = 3.0
"""Free-surface height, in parcel diameters, from which a column counts as dense flow."""
CUTOFF = 3.0
"""Gaussian kernels are cut off at this many widths from the particle centre."""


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
def _kernel_cdf(s, r, width):
    """Kernel weight below signed offset s from the centre: the sphere's volume fraction
    (width 0) or the Gaussian's cumulative distribution (standard deviation ``width``)."""
    if width == 0.0:
        return _below(s, r)
    return 0.5 * (1.0 + math.erf(s / (width * math.sqrt(2.0))))


@njit(cache=True, inline="always")
def _fold(k, count, periodic):
    """Slab k of the unbounded 1D grid mapped into [0, count): wrapped when periodic,
    else mirrored at both edges (a tail beyond an edge lands on the slabs inside it)."""
    if periodic:
        return k % count
    k = k % (2 * count)
    return k if k < count else 2 * count - 1 - k


@njit(cache=True, inline="always")
def _footprint(c, r, width, start, step, count, periodic, index, weights):
    """Kernel weights of a particle centred at c over the slabs of a 1D grid, folded into it.

    Fills ``index`` / ``weights`` (entries may repeat a slab after folding; the weights sum
    to one) and returns the number of entries.
    """
    reach = r if width == 0.0 else CUTOFF * width
    k0 = int(math.floor((c - reach - start) / step))
    k1 = int(math.floor((c + reach - start) / step))
    below = _kernel_cdf(-reach, r, width)
    total = _kernel_cdf(reach, r, width) - below
    for k in range(k0, k1 + 1):
        upper = _kernel_cdf(min(start + (k + 1) * step - c, reach), r, width)
        index[k - k0] = _fold(k, count, periodic)
        weights[k - k0] = (upper - below) / total
        below = upper
    return k1 - k0 + 1


@njit(cache=True)
def _nearest_fluid(x, y, x0, dx, nx, y0, dy, ny, fluid):
    """(j, i) of the fluid column nearest to the point (x, y) (its cell's own, if fluid)."""
    ic = max(0, min(nx - 1, int(math.floor((x - x0) / dx))))
    jc = max(0, min(ny - 1, int(math.floor((y - y0) / dy))))
    best, bj, bi = math.inf, jc, ic
    for ring in range(max(nx, ny)):
        for j in range(max(0, jc - ring), min(ny, jc + ring + 1)):
            for i in range(max(0, ic - ring), min(nx, ic + ring + 1)):
                if fluid[j, i]:
                    d2 = (x0 + (i + 0.5) * dx - x) ** 2 + (y0 + (j + 0.5) * dy - y) ** 2
                    if d2 < best:
                        best, bj, bi = d2, j, i
        if best < math.inf:
            return bj, bi
    return jc, ic


@njit(cache=True)
def _deposit(pos, vel, rad, mass, select, x0, dx, nx, y0, dy, ny, width, periodic_y,
             mirror_y, fluid, out):
    """Accumulate volume, mass, x- and y-momentum and volume x height per column.

    Each particle is spread over the columns with the separable weights f_x f_y of
    ``_footprint``, renormalised over the ``fluid`` columns it reaches (a particle reaching
    none, e.g. a sharp kernel over a staircase obstacle's corner cell, goes whole to the
    nearest fluid column). ``out`` (5, ny, nx) is zeroed first. ``mirror_y`` (NaN for none) adds
    each particle's image about y = mirror_y. Particles whose centres lie outside the x
    range are left out.
    """
    out[:] = 0.0
    images = 1 if math.isnan(mirror_y) else 2
    r_max = rad.max() if rad.shape[0] > 0 else 0.0
    reach = r_max if width == 0.0 else CUTOFF * width
    ix = np.empty(int(2.0 * reach / dx) + 2, dtype=np.int64)
    wx = np.empty(ix.shape[0])
    iy = np.empty(int(2.0 * reach / dy) + 2, dtype=np.int64)
    wy = np.empty(iy.shape[0])
    x_end = x0 + dx * nx
    for p in range(pos.shape[0]):
        if not select[p] or pos[p, 0] < x0 or pos[p, 0] >= x_end:
            continue
        r = rad[p]
        vol = 4.0 / 3.0 * math.pi * r**3
        for image in range(images):
            ni = _footprint(pos[p, 0], r, width, x0, dx, nx, False, ix, wx)
            y = pos[p, 1] if image == 0 else 2.0 * mirror_y - pos[p, 1]
            vy = vel[p, 1] if image == 0 else -vel[p, 1]
            nj = _footprint(y, r, width, y0, dy, ny, periodic_y, iy, wy)
            reached = 0.0
            for b in range(nj):
                for a in range(ni):
                    if fluid[iy[b], ix[a]]:
                        reached += wx[a] * wy[b]
            if reached == 0.0:
                j, i = _nearest_fluid(pos[p, 0], y, x0, dx, nx, y0, dy, ny, fluid)
                ix[0], wx[0], iy[0], wy[0] = i, 1.0, j, 1.0
                ni, nj, reached = 1, 1, 1.0
            for b in range(nj):
                for a in range(ni):
                    j, i = iy[b], ix[a]
                    if not fluid[j, i]:
                        continue
                    w = wx[a] * wy[b] / reached
                    if w == 0.0:
                        continue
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

    @property
    def thickness(self) -> np.ndarray:
        """Solid-equivalent thickness volume / cell area (mass / (rho_s cell area)), m."""
        return self.volume / self.cell_area

    @property
    def solid_fraction(self) -> np.ndarray:
        """Column solid fraction thickness / free-surface height (0 where empty)."""
        h = self.thickness
        return np.divide(h, self.surface, out=np.zeros_like(h), where=self.surface > 0.0)

    def bulk_solid_fraction(self, diameter: float) -> float | None:
        """phi_b over columns with h_fs >= DENSE_DEPTH diameters, or None if there are none."""
        dense = self.surface >= DENSE_DEPTH * diameter
        if not dense.any():
            return None
        return float(self.volume[dense].sum() / (self.cell_area * self.surface[dense].sum()))


def column_fields(pos, vel, rad, mass, select, x_edges: tuple[float, float, int],
                  y_edges: tuple[float, float, int], mirror_y: float | None = None, *,
                  width: float = 0.0, periodic_y: bool = False,
                  fluid: np.ndarray | None = None) -> ColumnFields:
    """Coarse-grain the selected particles on the grid ``(start, spacing, count)`` per axis.

    ``width`` (m) is the Gaussian kernel's standard deviation (0: the sphere's volume);
    ``periodic_y`` wraps tails across the y edges instead of mirroring them; ``fluid``
    (ny, nx) bool marks the columns that may receive material (default all).
    """
    x0, dx, nx = x_edges
    y0, dy, ny = y_edges
    if not (math.isfinite(width) and width >= 0.0):
        raise ValueError(f"coarse-graining width must be a finite length >= 0 m, got {width!r}")
    fluid = np.ones((ny, nx), np.bool_) if fluid is None else np.asarray(fluid, np.bool_)
    if fluid.shape != (ny, nx):
        raise ValueError(f"fluid mask shape {fluid.shape} must be the grid's {(ny, nx)}")
    out = np.zeros((5, ny, nx))
    _deposit(pos, vel, rad, mass, np.asarray(select, dtype=np.bool_), x0, dx, nx, y0, dy, ny,
             float(width), bool(periodic_y), math.nan if mirror_y is None else mirror_y, fluid,
             out)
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
