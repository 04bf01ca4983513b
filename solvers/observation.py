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
        h: flow thickness, m.
        u: depth-averaged downslope velocity, m/s.
        v: depth-averaged cross-slope velocity, m/s.
        V_pa: the paper's average particle speed (Eq. 16 over N_p), m/s.
        x: cell-centre x coordinates (nx,), m.
        y: cell-centre y coordinates (ny,), m.
        solid: obstacle mask (ny, nx).
        inlet: whether the inlet was delivering material at time t.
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

    @property
    def speed(self) -> np.ndarray:
        """Depth-averaged speed |u|, m/s."""
        return np.hypot(self.u, self.v)
