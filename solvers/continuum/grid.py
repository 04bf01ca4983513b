"""The continuum solver's compute grid and the reductions chosen for a scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import obstacle_mask
from ..scene import Scene
from .config import ContinuumConfig
from .kernels import GHOST

__all__ = ["ComputeGrid", "GridPlan", "build_grid", "plan_grid"]


@dataclass(frozen=True)
class ComputeGrid:
    """Cell-centred grid the kernels run on, with ``GHOST`` ghost layers around it.

    ``mode`` is "1d" (one row standing for the whole width), "half" (the lower half
    of a mirror-symmetric scene, mirror plane at the top) or "full". ``x``/``y`` are
    the interior cell centres of the computed region; ``full_y`` the cell centres of
    the whole width (what :meth:`expand` returns fields on).
    """

    mode: str
    reasons: tuple[str, ...]
    nx: int
    ny: int
    ny_full: int
    dx: float
    dy: float
    x: np.ndarray
    y: np.ndarray
    full_y: np.ndarray
    solid: np.ndarray
    """Obstacle mask including ghost layers, (ny + 2G, nx + 2G)."""

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny + 2 * GHOST, self.nx + 2 * GHOST)

    @property
    def interior(self) -> tuple[slice, slice]:
        return (slice(GHOST, GHOST + self.ny), slice(GHOST, GHOST + self.nx))

    def expand(self, field: np.ndarray, odd: bool = False) -> np.ndarray:
        """An interior field on the whole width: broadcast (1d) or mirrored (half).

        ``odd`` flips the sign in the mirrored half (the cross-slope velocity).
        """
        if self.mode == "1d":
            return np.broadcast_to(field, (self.ny_full, self.nx)).copy()
        if self.mode == "half":
            return np.vstack([field, (-field if odd else field)[::-1]])
        return field

    @property
    def area_factor(self) -> float:
        """Whole-domain area represented by one computed cell, in cells."""
        return {"1d": float(self.ny_full), "half": 2.0, "full": 1.0}[self.mode]


@dataclass(frozen=True)
class GridPlan:
    """The sizes of a scene's compute grid, decided before any array is allocated."""

    mode: str
    reasons: tuple[str, ...]
    nx: int
    ny: int
    ny_full: int


def plan_grid(scene: Scene, config: ContinuumConfig) -> GridPlan:
    """Mode (1d, half or full) and cell counts of the grid for ``scene``; allocates nothing."""
    c = scene.chute
    nx = max(4, round(c.length / config.dx))
    ny_full = max(1, round(c.width / config.dx))
    symmetric = scene.mirror_line() is not None
    if symmetric and ny_full % 2:
        ny_full += 1
    reasons: list[str] = []
    if config.fidelity == "full":
        mode = "full"
        reasons.append("fidelity='full': whole 2D grid, every cell computed")
    elif scene.is_one_dimensional():
        mode = "1d"
        reasons.append("no obstacle and a uniform full-width inlet with v0 = 0: nothing varies "
                       "across the slope, so one row is solved (the paper's 1D solution)")
    elif symmetric:
        mode = "half"
        reasons.append(f"obstacles and inlet mirror-symmetric about y = {scene.mirror_line():.6g} m: "
                       "the lower half is solved with a symmetry plane")
    else:
        mode = "full"
        reasons.append("scene is not mirror-symmetric and varies across the slope: whole 2D grid")
    if config.fidelity == "auto":
        reasons.append("cells more than 4 cells from material at least h_dry thick are skipped "
                       "(a film thinner than h_dry there is held in place)")
    ny = {"1d": 1, "half": ny_full // 2, "full": ny_full}[mode]
    return GridPlan(mode=mode, reasons=tuple(reasons), nx=nx, ny=ny, ny_full=ny_full)


def build_grid(scene: Scene, config: ContinuumConfig) -> ComputeGrid:
    """The grid for ``scene``: 1D, half or full domain as fidelity and symmetry allow."""
    c = scene.chute
    plan = plan_grid(scene, config)
    nx, ny, ny_full, mode = plan.nx, plan.ny, plan.ny_full, plan.mode
    dx, dy = c.length / nx, c.width / ny_full
    x = c.x_min + dx * (np.arange(nx) + 0.5)
    full_y = c.y_min + dy * (np.arange(ny_full) + 0.5)
    y = full_y[:ny] if mode != "1d" else np.array([0.5 * (c.y_min + c.y_max)])
    solid = np.zeros((ny + 2 * GHOST, nx + 2 * GHOST), dtype=np.bool_)
    if mode != "1d":
        solid[GHOST:GHOST + ny, GHOST:GHOST + nx] = obstacle_mask(x, y, scene)
    return ComputeGrid(mode=mode, reasons=plan.reasons, nx=nx, ny=ny, ny_full=ny_full,
                       dx=dx, dy=dy, x=x, y=y, full_y=full_y, solid=solid)
