"""Numerical settings of the depth-averaged continuum solver."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ContinuumConfig", "SERIAL_CELLS"]

SERIAL_CELLS = 20_000
"""Grids with fewer computed cells run on one thread unless ``threads`` says otherwise."""


class ContinuumConfig(BaseModel):
    """Grid, time stepping and reductions of the continuum solver."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    dx: Annotated[float, Field(gt=0.0, le=0.05)] = 1.0e-3
    """Grid spacing (both directions), m, in (0, 0.05]."""
    cfl: Annotated[float, Field(gt=0.0, le=0.5)] = 0.45
    """Courant number: dt = cfl / (max|a_x|/dx + max|a_y|/dy), in (0, 0.5] (positivity needs <= 0.5)."""
    limiter: Literal["minmod", "mc"] = "minmod"
    """Slope limiter: minmod (the paper's NOC choice) or the sharper monotonized-central."""
    fidelity: Literal["auto", "full"] = "auto"
    """auto: run 1D for uniform obstacle-free scenes, the half domain for mirror-symmetric
    scenes and skip cells far from any material; full: the whole 2D grid, every cell."""
    h_dry: Annotated[float, Field(gt=0.0, le=1e-3)] = 1.0e-6
    """Dry threshold, m: cells thinner than this carry no momentum."""
    threads: Annotated[int, Field(ge=1, le=1024)] | None = None
    """numba threads for the kernels; None: one thread below ``SERIAL_CELLS`` computed
    cells (where starting threads costs more than it saves), else all available."""
