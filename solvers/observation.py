"""The observation every solver reports: fields on the scene's observation grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Observation"]


@dataclass(frozen=True)
class Observation:
    """A snapshot of the flow on the scene's observation grid.

    Arrays are shaped (ny, nx); cells inside obstacles (``solid``) hold 0, never NaN.

    Attributes:
        t: simulated time, s.
        h: flow thickness, m: mass per area over the particle density rho_s (the paper's
            Eq. 15 convention, a solid-equivalent depth), the same meaning for every solver,
            so rho_s * sum(h) * cell area is the mass on the grid.
        u: depth-averaged downslope velocity, m/s.
        v: depth-averaged cross-slope velocity, m/s.
        V_pa: the paper's average particle speed (Eq. 16 over N_p), m/s.
        x: cell-centre x coordinates (nx,), m.
        y: cell-centre y coordinates (ny,), m.
        solid: obstacle mask (ny, nx).
        inlet: whether the inlet was delivering material at time t.
        surface_height: DEM only (None otherwise): free-surface height of the granular
            layer (ny, nx), m, twice the solid-volume-weighted mean height of the particle
            centres (the bulk depth a profilometer reads); 0 in empty and solid cells.
        solid_fraction: DEM only (None otherwise): column solid fraction h / surface_height
            (ny, nx); 0 in empty and solid cells.
    """

    t: float
    h: np.ndarray
    u: np.ndarray
    v: np.ndarray
    V_pa: float
    x: np.ndarray
    y: np.ndarray
    solid: np.ndarray
    inlet: bool = True
    surface_height: np.ndarray | None = None
    solid_fraction: np.ndarray | None = None

    @property
    def speed(self) -> np.ndarray:
        """Depth-averaged speed |u|, m/s."""
        return np.hypot(self.u, self.v)
