"""Size limits on what a job may ask for (cells, particles, simulated time, frames)."""

from __future__ import annotations

import math

from solvers import Scene

from .schemas import JobSpec
from .settings import Settings

__all__ = ["LimitError", "check_job_limits", "check_scene_limits", "estimated_particles"]

_PACKING = 0.6
"""Solid volume fraction of a dense granular flow, used to estimate DEM particle counts."""


class LimitError(ValueError):
    """A request exceeds one of the server's configured limits (the message names it)."""


def estimated_particles(spec: JobSpec) -> float:
    """DEM particles to cover the chute at the inlet thickness: area h0 phi / (pi d^3 / 6)."""
    scene = spec.scene
    d = scene.material.diameter
    volume = scene.chute.length * scene.chute.width * scene.inlet.h0 * _PACKING
    return volume / (math.pi * d**3 / 6.0)


def check_scene_limits(scene: Scene, settings: Settings) -> None:
    """Raise LimitError naming the first limit the scene exceeds (t_end, frames, observation
    cells); sizes are computed in floats, so absurd grids get a message, not an overflow."""
    length, width = scene.chute.length, scene.chute.width
    if scene.t_end > settings.max_t_end:
        raise LimitError(f"t_end {scene.t_end} s exceeds the server limit max_t_end = {settings.max_t_end} s")
    frames = scene.t_end / scene.output_interval + 1
    if not frames <= settings.max_frames:
        raise LimitError(
            f"t_end / output_interval gives {frames:.4g} frames, over the server "
            f"limit max_frames = {settings.max_frames}"
        )
    cells = (length / scene.obs_dx) * (width / scene.obs_dx)
    if not cells <= settings.max_cells:
        raise LimitError(
            f"obs_dx = {scene.obs_dx} m gives {cells:.4g} observation cells, over "
            f"the server limit max_cells = {settings.max_cells}"
        )


def check_job_limits(spec: JobSpec, settings: Settings) -> None:
    """Raise LimitError naming the first limit ``spec`` exceeds."""
    scene = spec.scene
    length, width = scene.chute.length, scene.chute.width
    check_scene_limits(scene, settings)
    if spec.solver == "continuum":
        dx = spec.config.get("dx", scene.obs_dx)
        cells = (length / dx) * (width / dx)
        if not cells <= settings.max_cells:
            raise LimitError(
                f"config.dx = {dx} m gives {cells:.4g} continuum cells, over the "
                f"server limit max_cells = {settings.max_cells}"
            )
    else:
        particles = estimated_particles(spec)
        if not particles <= settings.max_particles:
            raise LimitError(
                f"the scene needs about {particles:.4g} DEM particles, over the "
                f"server limit max_particles = {settings.max_particles}"
            )
