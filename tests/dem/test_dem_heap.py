"""Angle of repose of a poured heap rises with sliding and rolling friction.

A quasi-two-dimensional ridge: a column of 2 mm spheres poured in a slot five diameters
wide (periodic across) onto a rough base of glued spheres, settled, and its flanks fitted.
Contacts are softened (E = 0.1 MPa) to keep the test short; the angle of a settled heap
hardly depends on stiffness. Pours are chaotic: over four jitter seeds the angles were
(mu_pp, mu_r) = (0.1, 0.1): 9.6 +- 0.8 deg, (0.5, 0.1): 23.4 +- 1.0, (0.5, 0.0): 12.2 +- 2.3,
(0.5, 0.2): 36.7 +- 0.5, so the compared cases are several standard deviations apart.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.dem import ParticleSystem, PlaneWall
from solvers.scene import Material

D = 0.002
SLOT = 5 * D
HALF_BASE = 16 * D


def repose_angle(friction_pp: float, rolling: float) -> float:
    """Settled ridge flank angle, degrees, from a linear fit of the surface height."""
    material = Material(diameter=D, youngs_modulus=1e5, friction_pp=friction_pp,
                        friction_wall=friction_pp, rolling_friction=rolling)
    xs = np.arange(-HALF_BASE, HALF_BASE + 1e-9, D)
    ys = (np.arange(5) + 0.5) * D
    base = np.array([[x, y, 0.5 * D] for x in xs for y in ys])
    a = 1.1 * D
    pour = np.array([[x, y + 0.25 * D * (k % 2), 1.5 * D + k * a]
                     for k in range(16) for x in (-2 * a, -a, 0.0, a, 2 * a) for y in ys])
    rng = np.random.default_rng(0)
    pour[:, :2] += rng.uniform(-0.02 * D, 0.02 * D, (len(pour), 2))
    pos = np.vstack([base, pour])
    fixed = np.arange(len(pos)) < len(base)
    system = ParticleSystem(pos, np.full(len(pos), 0.5 * D), material, fixed=fixed,
                            walls=[PlaneWall((0, 0, 0), (0, 0, 1))], gravity=(0, 0, -9.8),
                            periodic_y=(0.0, SLOT),
                            keep=((-HALF_BASE, HALF_BASE), (0.0, SLOT), (0.0, 1.0)))
    system.advance(0.5)
    p = system.positions[system.free]
    top = p[:, 2] + 0.5 * D
    edges = np.arange(-HALF_BASE, HALF_BASE + 1e-9, D)
    which = np.digitize(p[:, 0], edges)
    x_bin, h_bin = [], []
    for b in np.unique(which):
        sel = which == b
        x_bin.append(abs(0.5 * (edges[b - 1] + edges[b])))
        h_bin.append(top[sel].max())
    x_bin, h_bin = np.array(x_bin), np.array(h_bin)
    flank = (x_bin > 2 * D) & (h_bin > 2.5 * D)
    slope = np.polyfit(x_bin[flank], h_bin[flank], 1)[0]
    return math.degrees(math.atan(-slope))


@pytest.fixture(scope="module")
def angles():
    cases = ((0.1, 0.1), (0.5, 0.1), (0.5, 0.0), (0.5, 0.2))
    out = {case: repose_angle(*case) for case in cases}
    print("repose angles (mu_pp, mu_r) -> deg:",
          {k: round(v, 1) for k, v in out.items()})
    return out


def test_repose_angle_increases_with_sliding_friction(angles):
    assert angles[(0.1, 0.1)] < angles[(0.5, 0.1)]


def test_repose_angle_increases_with_rolling_friction(angles):
    assert angles[(0.5, 0.0)] < angles[(0.5, 0.1)] < angles[(0.5, 0.2)]


def test_repose_angles_are_those_of_granular_heaps(angles):
    assert all(5.0 < a < 60.0 for a in angles.values())
