"""How many parcels a DEM run holds, from its parcel plan (nothing is allocated)."""

from __future__ import annotations

from ..registry import SolverCost
from ..scene import Scene
from .config import DEMConfig
from .parcels import ParcelPlan

__all__ = ["estimate_cost", "expected_parcels"]


def expected_parcels(scene: Scene, config: DEMConfig, images: bool = True) -> float:
    """Array rows a run fills (:attr:`ParcelPlan.expected_rows`): the parcels on the chute
    at steady inflow, m_dot = h0 W u0 rho_s (Eq. 15) over the simulated strip's share W of
    the inlet span times the transit time length / u0 over the mean parcel mass (or the
    initial blocks' parcels when more), plus mirror images when ``images``."""
    return ParcelPlan.of(scene, config, images).expected_rows


def estimate_cost(scene: Scene, config: DEMConfig) -> SolverCost:
    """Expected parcels and images (see :func:`expected_parcels`)."""
    return SolverCost(particles=expected_parcels(scene, config),
                      basis=f"config.particle_scale = {config.particle_scale:g}")
