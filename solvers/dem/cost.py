"""How many parcels a DEM run holds, from the inlet stream's own numbers (nothing is allocated)."""

from __future__ import annotations

import math

from ..registry import SolverCost
from ..scene import Scene
from .config import DEMConfig
from .inlet import mean_cube

__all__ = ["estimate_cost", "expected_parcels"]


def expected_parcels(scene: Scene, config: DEMConfig) -> float:
    """Parcels in the domain at steady inflow: the inlet's mass flow m_dot = h0 W u0 rho_s
    (Eq. 15) over the strip's inlet span W, times the transit time length / u0, over the mean
    parcel mass (diameter ``particle_scale`` d, the scene's dispersity). Computed in floats,
    so absurd sizes give a number, not an allocation. An upper bound for mirror-symmetric
    scenes, whose half domain the solver may simulate instead."""
    c = scene.chute
    lo, hi = scene.inlet_span()
    if config.lateral_width is not None and config.lateral_width < c.width:
        centre = 0.5 * (c.y_min + c.y_max)
        lo = max(lo, centre - 0.5 * config.lateral_width)
        hi = min(hi, centre + 0.5 * config.lateral_width)
    span = max(0.0, hi - lo)
    if scene.inlet.u0 <= 0.0:
        return 0.0
    parcel = scene.material.diameter * config.particle_scale
    solid_volume = scene.inlet.h0 * span * c.length
    return solid_volume / (math.pi / 6.0 * mean_cube(parcel, scene.material.size_dispersity))


def estimate_cost(scene: Scene, config: DEMConfig) -> SolverCost:
    """Expected parcels (see :func:`expected_parcels`)."""
    return SolverCost(particles=expected_parcels(scene, config),
                      basis=f"config.particle_scale = {config.particle_scale:g}")
