"""Coarse-graining: a uniform lattice layer has known solid fraction, thicknesses and velocity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.dem.coarse_grain import column_fields


def _layer(spacing: float, d: float, nx: int, ny: int, nz: int):
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    pos = (np.stack([i, j, k], axis=-1).reshape(-1, 3) + 0.5) * spacing
    rad = np.full(len(pos), 0.5 * d)
    mass = 1000.0 * 4 / 3 * math.pi * rad**3
    vel = np.zeros_like(pos)
    vel[:, 0] = 1.0 + pos[:, 2] / spacing  # faster higher up
    vel[:, 1] = 0.25
    return pos, vel, rad, mass


def test_uniform_layer_gives_its_solid_fraction_thickness_and_mass_weighted_velocity():
    d, a, nz = 1e-3, 1.25e-3, 6
    pos, vel, rad, mass = _layer(a, d, 8, 8, nz)
    cell = 4 * a  # four lattice columns per cell side
    cols = column_fields(pos, vel, rad, mass, np.ones(len(pos), bool), (0.0, cell, 2),
                         (0.0, cell, 2))
    phi = math.pi / 6 * (d / a) ** 3
    assert cols.bulk_solid_fraction(d) == pytest.approx(phi, rel=1e-12)
    assert np.allclose(cols.surface, nz * a, rtol=1e-12)
    assert np.allclose(cols.thickness, phi * nz * a, rtol=1e-12)  # solid-equivalent
    assert np.allclose(cols.solid_fraction, phi, rtol=1e-12)
    assert np.allclose(cols.u, 1.5 + (nz - 1) / 2, rtol=1e-12)  # centres at (k + 1/2) a
    assert np.allclose(cols.v, 0.25, rtol=1e-12)


def test_mirror_images_fill_the_other_half_with_reflected_cross_slope_velocity():
    d, a = 1e-3, 1.25e-3
    pos, vel, rad, mass = _layer(a, d, 4, 4, 3)
    pos[:, 1] += 4 * a  # the simulated half y in [4a, 8a], mirror line y = 4a
    cols = column_fields(pos, vel, rad, mass, np.ones(len(pos), bool), (0.0, 4 * a, 1),
                         (0.0, 4 * a, 2), mirror_y=4 * a)
    assert cols.volume[0, 0] == pytest.approx(cols.volume[1, 0], rel=1e-12)
    assert cols.v[0, 0] == pytest.approx(-0.25) and cols.v[1, 0] == pytest.approx(0.25)


def test_a_sphere_is_shared_among_columns_by_its_volume_in_each():
    """Cap fraction (1 + t)^2 (2 - t) / 4 below a plane at t = s / r from the centre."""
    r = 1e-3
    pos = np.array([[0.5 * r, 0.5 * r, r]])  # centre r/2 above the cell edges at x = y = 0
    vel, rad, mass = np.zeros((1, 3)), np.array([r]), np.array([1.0])
    cols = column_fields(pos, vel, rad, mass, np.ones(1, bool), (-2 * r, 2 * r, 2), (-2 * r, 2 * r, 2))
    low = 0.25 * 0.5**2 * 2.5  # t = -1/2
    expected = np.outer([low, 1 - low], [low, 1 - low])
    assert np.allclose(cols.mass, expected, rtol=1e-12)
    assert cols.volume.sum() == pytest.approx(4 / 3 * math.pi * r**3, rel=1e-12)


@pytest.mark.parametrize("mirror", [False, True])
def test_columns_narrower_than_a_particle_read_a_wall_bounded_layer_uniformly(mirror):
    """A layer of touching spheres (d) between walls, on columns d / 2 wide: the columns next
    to a wall hold half of each sphere, as every other column does (binning centres would
    leave them empty). With a mirror line on one wall the images fill the other side."""
    d = 1e-3
    pos, vel, rad, mass = _layer(d, d, 8, 8, 3)
    y_cells = 16
    mirror_y = None
    if mirror:  # simulate y in [0, 8d], mirror line at y = 8d, observe [0, 16d]
        mirror_y, y_cells = 8 * d, 32
    cols = column_fields(pos, vel, rad, mass, np.ones(len(pos), bool), (0.0, 0.5 * d, 16),
                         (0.0, 0.5 * d, y_cells), mirror_y=mirror_y)
    assert np.allclose(cols.volume, cols.volume.mean(), rtol=1e-12)
    assert np.allclose(cols.surface, 3 * d, rtol=1e-12)
