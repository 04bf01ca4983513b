"""How many parcels a DEM run holds, from the inlet stream's own numbers (nothing is allocated)."""

from __future__ import annotations

import math

from ..registry import SolverCost
from ..scene import Scene
from .config import DEMConfig
from .inlet import mean_cube
from .particles import SKIN_FRACTION
from .solver import _plan_strip

__all__ = ["estimate_cost", "expected_parcels"]


def expected_parcels(scene: Scene, config: DEMConfig, images: bool = True) -> float:
    """Array rows a run fills at steady inflow: parcels plus mirror images. The parcels are
    the inlet's mass flow m_dot = h0 W u0 rho_s (Eq. 15) over the simulated strip's share W
    of the inlet span (half of it when the solver simulates the half domain), times the
    transit time length / u0, over the mean parcel mass (diameter ``particle_scale`` d, the
    solver's size spread). With mirror-image parcels (``images``) each mirror side adds the
    parcels of a band of the halo's width 2 r_max + skin, taking the parcels as spread
    evenly across the strip. Computed in floats, so absurd sizes give a number, not an
    allocation."""
    strip = _plan_strip(scene, config, images)
    lo, hi = scene.inlet_span()
    span = max(0.0, min(hi, strip.hi) - max(lo, strip.lo))
    if scene.inlet.u0 <= 0.0:
        return 0.0
    parcel = scene.material.diameter * config.particle_scale
    spread = max(scene.material.size_dispersity, config.size_spread)
    solid_volume = scene.inlet.h0 * span * scene.chute.length
    parcels = solid_volume / (math.pi / 6.0 * mean_cube(parcel, spread))
    if not images or strip.mirror_y is None:
        return parcels
    halo = (1.0 + SKIN_FRACTION) * parcel * (1.0 + spread)
    sides = (strip.lo_side, strip.hi_side).count("mirror")
    return parcels * (1.0 + sides * min(1.0, halo / strip.width))


def estimate_cost(scene: Scene, config: DEMConfig) -> SolverCost:
    """Expected parcels and images (see :func:`expected_parcels`)."""
    return SolverCost(particles=expected_parcels(scene, config),
                      basis=f"config.particle_scale = {config.particle_scale:g}")
