"""The largest overlap in a gathered LAMMPS state, to stop a run whose contacts are too soft.

granflow's DEM stops when an overlap exceeds ``max_overlap_fraction`` of a radius; LAMMPS
does not report overlaps, so the lammps kind measures them on every gathered state:
particle pairs through a k-d tree (scipy), walls from granflow's wall list. Pairs across a
periodic seam are not examined.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from ..dem.walls import CylinderWall, PlaneWall, PrismWall
from .translate import RoundedPrism

__all__ = ["worst_overlap"]


def worst_overlap(pos: np.ndarray, rad: np.ndarray,
                  walls: Sequence[PlaneWall | CylinderWall | PrismWall], corner_radius: float,
                  at_least: float = 0.0) -> tuple[float, int]:
    """(largest overlap / radius, index of that particle) among the particle pairs
    overlapping by at least ``at_least`` radii (only those are searched, which keeps the
    per-frame check cheap) and all wall contacts; (0, -1) without such contacts. Prisms are
    measured as LAMMPS holds them, their convex corners rounded by ``corner_radius`` (m;
    :class:`~solvers.lammps.translate.RoundedPrism`)."""
    n = len(pos)
    if n == 0:
        return 0.0, -1
    frac = np.zeros(n)
    if n > 1:
        reach = 2.0 * float(rad.max()) - at_least * float(rad.min())
        pairs = cKDTree(pos).query_pairs(reach, output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            delta = rad[i] + rad[j] - np.linalg.norm(pos[i] - pos[j], axis=1)
            np.maximum.at(frac, i, delta / rad[i])
            np.maximum.at(frac, j, delta / rad[j])
    for w in walls:
        if isinstance(w, CylinderWall):
            d = np.hypot(pos[:, 0] - w.center[0], pos[:, 1] - w.center[1]) - w.radius
        elif isinstance(w, PrismWall):
            d = RoundedPrism.of(w, corner_radius).gaps(pos[:, :2])
        else:
            normal = np.asarray(w.normal, float) / np.linalg.norm(w.normal)
            d = (pos - np.asarray(w.point, float)) @ normal
        frac = np.maximum(frac, (rad - d) / rad)
    k = int(np.argmax(frac))
    return float(frac[k]), k
