"""Size limits on what a job may ask for (cells, particles, simulated time, frames)."""

from __future__ import annotations

import math

from .schemas import JobSpec
from .settings import Settings

__all__ = ["LimitError", "check_job_limits", "estimated_particles"]

_PACKING = 0.6
"""Solid volume fraction of a dense granular flow, used to estimate DEM particle counts."""


class LimitError(ValueError):
    """A request exceeds one of the server's configured limits (the message names it)."""


def estimated_particles(spec: JobSpec) -> int:
    """DEM particles to cover the chute at the inlet thickness: area h0 phi / (pi d^3 / 6)."""
    scene = spec.scene
    d = scene.material.diameter
    volume = scene.chute.length * scene.chute.width * scene.inlet.h0 * _PACKING
    return math.ceil(volume / (math.pi * d**3 / 6.0))


def check_job_limits(spec: JobSpec, settings: Settings) -> None:
    """Raise LimitError naming the first limit ``spec`` exceeds."""
    scene = spec.scene
    if scene.t_end > settings.max_t_end:
        raise LimitError(
            f"t_end {scene.t_end} s exceeds the server limit max_t_end = {settings.max_t_end} s"
        )
    frames = spec.n_frames()
    if frames > settings.max_frames:
        raise LimitError(
            f"t_end / output_interval gives {frames} frames, over the server limit "
            f"max_frames = {settings.max_frames}"
        )
    ny, nx = scene.obs_shape()
    if nx * ny > settings.max_cells:
        raise LimitError(
            f"the observation grid has {nx * ny} cells (obs_dx {scene.obs_dx} m), over the "
            f"server limit max_cells = {settings.max_cells}"
        )
    if spec.solver == "continuum":
        dx = spec.config.get("dx", scene.obs_dx)
        cells = max(1, round(scene.chute.length / dx)) * max(1, round(scene.chute.width / dx))
        if cells > settings.max_cells:
            raise LimitError(
                f"config.dx = {dx} m gives {cells} continuum cells, over the server limit "
                f"max_cells = {settings.max_cells}"
            )
    else:
        particles = estimated_particles(spec)
        if particles > settings.max_particles:
            raise LimitError(
                f"the scene needs about {particles} DEM particles, over the server limit "
                f"max_particles = {settings.max_particles}"
            )
