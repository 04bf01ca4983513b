"""What a continuum run allocates, from the solver's own grid plan (nothing is allocated)."""

from __future__ import annotations

from ..registry import SolverCost
from ..scene import Scene
from .config import ContinuumConfig
from .grid import plan_grid

__all__ = ["estimate_cost"]


def estimate_cost(scene: Scene, config: ContinuumConfig) -> SolverCost:
    """Cells of the whole-width grid the solver holds its fields on (the computed region
    may be one row or half of it, but observations and diagnostics use the whole width)."""
    plan = plan_grid(scene, config)
    return SolverCost(cells=float(plan.nx) * float(plan.ny_full),
                      basis=f"config.dx = {config.dx:g} m ({plan.nx} x {plan.ny_full} cells)")
