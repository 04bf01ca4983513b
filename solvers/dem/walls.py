"""Rigid walls the DEM particles touch: infinite planes, vertical circular cylinders and
vertical polygonal prisms, and the wall law they share.

Walls are fixed, have the particles' Young's modulus and Poisson ratio (the paper's
Table I gives no wall moduli) and their own sliding and rolling friction; a plane with
zero friction is a mirror (symmetry) wall. A prism's faces and vertical edges are found by
:mod:`solvers.dem.prism_walls`; every wall contact then takes :func:`wall_response`.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from .contact import contact_force, rolling_torque

__all__ = ["CylinderWall", "PlaneWall", "PrismWall", "WallArrays", "wall_arrays", "wall_columns",
           "wall_response"]

WallArrays = namedtuple("WallArrays", ["planes", "cylinders", "mu", "mu_r", "prisms"])
"""The walls as the kernels take them: planes (P, 4): unit normal and normal . point;
cylinders (Q, 3): x, y, R (m); mu, mu_r (P + Q): sliding and rolling friction, planes
first; prisms: :class:`solvers.dem.prism_walls.PrismArrays` (empty without prisms)."""


@dataclass(frozen=True)
class PlaneWall:
    """The plane through ``point`` (m) with unit ``normal`` pointing to the particles' side.

    ``friction`` and ``rolling_friction`` default to the material's wall values.
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    friction: float | None = None
    rolling_friction: float | None = None


@dataclass(frozen=True)
class CylinderWall:
    """A cylinder of ``radius`` (m) about the z axis through ``center`` (x, y) (m); particles
    stay outside. Hertz contact uses R* = R r / (R + r) (the curvature across the axis)."""

    center: tuple[float, float]
    radius: float
    friction: float | None = None
    rolling_friction: float | None = None


@dataclass(frozen=True)
class PrismWall:
    """A vertical prism of unbounded height whose cross-section is the simple polygon
    ``vertices`` ((n, 2) x, y in m, n >= 3, either orientation); particles stay outside.
    Faces and vertical edges both use the plane's R* = r (a sharp edge has no curvature
    radius of its own), so an edge is as stiff as a face."""

    vertices: tuple[tuple[float, float], ...]
    friction: float | None = None
    rolling_friction: float | None = None
    label: str = "prism"
    """What the prism is in the scene (``obstacles[k]``), for error messages."""


def wall_arrays(walls: Sequence[PlaneWall | CylinderWall | PrismWall], friction: float,
                rolling: float, reach: float = 0.0) -> WallArrays:
    """The kernels' :data:`WallArrays` of ``walls``; ``friction`` and ``rolling`` are the
    material's wall values for walls that give none, ``reach`` (m) the largest particle
    radius, which sizes the bins of prism features (needed when there are prisms)."""
    from .prism_walls import prism_arrays

    kinds = PlaneWall | CylinderWall | PrismWall
    unknown = [w for w in walls if not isinstance(w, kinds)]
    if unknown:
        raise TypeError(f"walls must be PlaneWall, CylinderWall or PrismWall, got "
                        f"{type(unknown[0]).__name__}")
    planes = [w for w in walls if isinstance(w, PlaneWall)]
    cylinders = [w for w in walls if isinstance(w, CylinderWall)]
    prisms = [w for w in walls if isinstance(w, PrismWall)]
    plane_rows = []
    for w in planes:
        normal = np.asarray(w.normal, dtype=np.float64)
        norm = float(np.linalg.norm(normal))
        if not norm > 0.0:
            raise ValueError(f"PlaneWall normal {w.normal} must be a non-zero vector")
        normal = normal / norm
        plane_rows.append([*normal, float(normal @ np.asarray(w.point, dtype=np.float64))])
    for w in cylinders:
        if not w.radius > 0.0:
            raise ValueError(f"CylinderWall radius must be > 0 m, got {w.radius}")
    ordered = planes + cylinders
    mu = np.array([friction if w.friction is None else w.friction for w in ordered],
                  dtype=np.float64)
    mu_r = np.array([rolling if w.rolling_friction is None else w.rolling_friction
                     for w in ordered], dtype=np.float64)
    prism_mu = [friction if w.friction is None else w.friction for w in prisms]
    prism_mu_r = [rolling if w.rolling_friction is None else w.rolling_friction for w in prisms]
    return WallArrays(
        np.array(plane_rows, dtype=np.float64).reshape(-1, 4),
        np.array([[*w.center, w.radius] for w in cylinders], dtype=np.float64).reshape(-1, 3),
        mu,
        mu_r,
        prism_arrays([np.asarray(w.vertices, dtype=np.float64) for w in prisms], prism_mu,
                     prism_mu_r, reach),
    )


def wall_columns(arrays: WallArrays) -> int:
    """Wall-contact columns of the particle arrays (``W`` of :mod:`solvers.dem.fields`):
    one per plane and cylinder, then the prism contact slots."""
    return len(arrays.mu) + int(arrays.prisms.slots)


@njit(cache=True, inline="always")
def wall_response(i, col, nx, ny, nz, delta, r_star, mu, mu_r, vel, omg, rad, mass,
                  inv_inertia, wxi, wfn, wft, e_star, g_star, c_damp, dt):
    """The Hertz-Mindlin force and rolling torque on particle i touching a fixed wall with
    overlap ``delta`` > 0 (m) along the unit normal ``(nx, ny, nz)`` from the particle to
    the wall; its tangential history is wall column ``col`` of ``wxi``, its forces are stored
    in ``wfn``/``wft``. Returns (overlap / radius, force (3) N, torque (3) N m)."""
    r_i = rad[i]
    arm = r_i - delta
    wx, wy, wz = arm * omg[i, 0], arm * omg[i, 1], arm * omg[i, 2]
    vx = vel[i, 0] + (wy * nz - wz * ny)
    vy = vel[i, 1] + (wz * nx - wx * nz)
    vz = vel[i, 2] + (wx * ny - wy * nx)
    f_n, ftx, fty, ftz = contact_force(
        nx, ny, nz, delta, vx, vy, vz, r_star, mass[i], e_star, g_star, c_damp, mu, wxi[i], col,
        0, dt)
    wfn[i, col] = f_n
    wft[i, col, 0] = ftx
    wft[i, col, 1] = fty
    wft[i, col, 2] = ftz
    rx, ry, rz = rolling_torque(i, omg, nx, ny, nz, f_n, arm, mu_r, inv_inertia, dt)
    return (delta / r_i, ftx - f_n * nx, fty - f_n * ny, ftz - f_n * nz,
            arm * (ny * ftz - nz * fty) + rx, arm * (nz * ftx - nx * ftz) + ry,
            arm * (nx * fty - ny * ftx) + rz)
