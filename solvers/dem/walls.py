"""Rigid walls the DEM particles touch: infinite planes and vertical circular cylinders.

Walls are fixed, have the particles' Young's modulus and Poisson ratio (the paper's
Table I gives no wall moduli) and their own sliding and rolling friction; a plane with
zero friction is a mirror (symmetry) wall.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["CylinderWall", "PlaneWall", "WallArrays", "wall_arrays"]

WallArrays = namedtuple("WallArrays", ["planes", "cylinders", "mu", "mu_r"])
"""The walls as the kernels take them: planes (P, 4): unit normal and normal . point;
cylinders (Q, 3): x, y, R (m); mu, mu_r (P + Q): sliding and rolling friction, planes
first."""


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


def wall_arrays(walls: Sequence[PlaneWall | CylinderWall], friction: float,
                rolling: float) -> WallArrays:
    """The kernels' :data:`WallArrays` of ``walls``; ``friction`` and ``rolling`` are the
    material's wall values for walls that give none."""
    planes = [w for w in walls if isinstance(w, PlaneWall)]
    cylinders = [w for w in walls if isinstance(w, CylinderWall)]
    unknown = [w for w in walls if not isinstance(w, PlaneWall | CylinderWall)]
    if unknown:
        raise TypeError(f"walls must be PlaneWall or CylinderWall, got {type(unknown[0]).__name__}")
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
    return WallArrays(
        np.array(plane_rows, dtype=np.float64).reshape(-1, 4),
        np.array([[*w.center, w.radius] for w in cylinders], dtype=np.float64).reshape(-1, 3),
        mu,
        mu_r,
    )
