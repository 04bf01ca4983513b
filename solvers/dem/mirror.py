"""Symmetry planes of the DEM: mirror-image particles across planes y = y_m.

A mirror-symmetric scene is simulated on one side of its mirror plane. Every real particle
closer to the plane than the halo (2 r_max + skin, the list distance) at a neighbour-list
build gets an image, its reflection R = diag(1, -1, 1) across the plane::

    y' = 2 y_m - y,    v' = (v_x, -v_y, v_z),    omega' = det(R) R omega = (-w_x, w_y, -w_z)

(angular velocity is a pseudovector). The images fill the rows after the real particles
(``n .. n + k - 1``) of every particle array, so a real-image pair is listed and evaluated
like any other pair; the list holds pairs only for real first particles and the images come
last, so only the real particle of such a pair receives its force and torque. Images are
chosen at every list build, refilled from their sources every step (never integrated,
never counted in the domain or the mass ledgers, never coarse-grained) and keep the contact
history of their pairs across builds: an image's ``origin`` is the row of the same source's
image at the previous build. ``images[q] = (source row, plane)`` describes image row n + q.

The halo is enough: a real particle stays on its side of the plane (it and its own image
share x and z, so their contact pushes along y only and no tangential force can carry it
across), so a real i and the image of j are at least (y_i - y_m) + (y_j - y_m) apart; with
the list frame's velocity normal to the planes held at zero (the mirror-symmetric frame),
neither moves more than skin / 2 before the next build, so a pair that comes into contact
before then was closer than r_i + r_j + skin, and y_j - y_m below 2 r_max + skin, at the build.
With two planes (a strip between two symmetry lines) single reflections suffice when the
planes are at least the halo apart: a reflection across both is a translation by twice the
strip's width, out of every real particle's reach.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["MIRROR_COLUMNS", "fill_images", "mirror_array", "select_images"]

MIRROR_COLUMNS = 2
"""Columns of the plane array: y_m (m) and the real side (+1: reals at y > y_m, -1: below)."""


def mirror_array(planes) -> np.ndarray:
    """The kernels' (P, 2) plane array from (y_m, side) pairs; side +1 or -1."""
    rows = np.array([(float(y), float(side)) for y, side in planes], dtype=np.float64)
    rows = rows.reshape(-1, MIRROR_COLUMNS)
    if rows.shape[0] > 2:
        raise ValueError(f"at most two mirror planes are supported, got {rows.shape[0]}")
    if not np.isin(rows[:, 1], (-1.0, 1.0)).all():
        raise ValueError(f"mirror plane sides must be +1 or -1, got {rows[:, 1].tolist()}")
    if not np.isfinite(rows[:, 0]).all():
        raise ValueError("mirror plane positions y_m must be finite")
    return rows


@njit(cache=True, parallel=True)
def fill_images(p, n, k, images, mirrors):
    """Set image rows n .. n + k - 1 of every per-particle array from their sources
    (``images``): reflected position, velocity and angular velocity, the source's radius,
    mass, inertia, id and ``driven`` code; never in the domain, no wall contacts."""
    pos, vel, omg, frc, trq, rad, mass = p.pos, p.vel, p.omg, p.frc, p.trq, p.rad, p.mass
    inv_mass, inv_inertia, pid, driven = p.inv_mass, p.inv_inertia, p.pid, p.driven
    in_domain, worst = p.in_domain, p.worst  # unpacked: writes through the tuple are dropped
    for q in prange(k):
        i, s = n + q, images[q, 0]
        y_m = mirrors[images[q, 1], 0]
        pos[i, 0] = pos[s, 0]
        pos[i, 1] = 2.0 * y_m - pos[s, 1]
        pos[i, 2] = pos[s, 2]
        vel[i, 0] = vel[s, 0]
        vel[i, 1] = -vel[s, 1]
        vel[i, 2] = vel[s, 2]
        omg[i, 0] = -omg[s, 0]
        omg[i, 1] = omg[s, 1]
        omg[i, 2] = -omg[s, 2]
        for c in range(3):
            frc[i, c] = 0.0
            trq[i, c] = 0.0
        rad[i] = rad[s]
        mass[i] = mass[s]
        inv_mass[i] = inv_mass[s]
        inv_inertia[i] = inv_inertia[s]
        pid[i] = pid[s]
        driven[i] = driven[s]
        in_domain[i] = 0
        worst[i] = 0.0


@njit(cache=True)
def select_images(p, n, mirrors, halo, images, old_k, origin, old_listed):
    """Choose the images of real particles 0..n-1 (arrays just re-sorted, ``origin[i]`` the
    row of particle i at the previous build, -1 if new) within ``halo`` of a plane, in row
    order plane by plane, write them to ``images`` and fill their rows; set each image's
    ``origin`` to the previous build's image row of the same source and plane (-1 if it had
    none) and clear the origin of particles added since that build (their rows were
    images' rows then). ``images[:old_k]`` describes the previous build's images on entry.
    Returns the number of images k; rows n + k must fit in the arrays."""
    n_planes = mirrors.shape[0]
    listed = max(old_listed, 0)
    previous = np.full((listed, n_planes), -1, dtype=np.int64)
    for q in range(old_k if old_listed >= 0 else 0):
        previous[images[q, 0], images[q, 1]] = listed + q
    for i in range(n):
        if origin[i] >= listed:
            origin[i] = -1
    k = 0
    for plane in range(n_planes):
        y_m, side = mirrors[plane, 0], mirrors[plane, 1]
        for i in range(n):
            if side * (p.pos[i, 1] - y_m) < halo:
                images[k, 0] = i
                images[k, 1] = plane
                o = origin[i]
                origin[n + k] = previous[o, plane] if o >= 0 else -1
                k += 1
    fill_images(p, n, k, images, mirrors)
    return k
