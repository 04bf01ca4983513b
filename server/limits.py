"""Size limits on what a request may make a solver do: simulated time, frames, observation
cells, and the solver's own cost estimate (compute cells, expected particles).

Every path that reaches a solver (jobs, sweep points, sessions and their resets) passes
through :func:`check_run_limits`; the refusal names the setting (``GRANFLOW_<NAME>``).
"""

from __future__ import annotations

import shutil

from pydantic import BaseModel

from solvers import Scene, estimate_cost
from solvers.errors import GranflowError

from .schemas import JobSpec
from .settings import Settings

__all__ = ["DiskSpaceError", "LimitError", "check_disk_space", "check_job_limits", "check_run_limits",
           "check_scene_limits", "disk_free_bytes", "run_file_bytes"]


class LimitError(GranflowError, ValueError):
    """A request exceeds one of the server's configured limits (the message names it)."""


def _over(what: str, setting: str, settings: Settings) -> LimitError:
    limit = getattr(settings, setting)
    return LimitError(f"{what}, over the server limit {setting} = {limit} (GRANFLOW_{setting.upper()})")


class DiskSpaceError(LimitError):
    """The data directory has not the free disk a job's run file needs (the message says how much)."""


_FIELD_BYTES = 3 * 4
"""h, u, v per observation cell and frame, float32."""
_FRAME_BYTES = 512
"""t, inlet, V_pa and the diagnostics of one frame, with HDF5's chunk overhead, bytes (generous)."""
_FILE_BYTES = 64 * 1024
"""The run file's header, attributes and grid datasets beyond the cells, bytes (generous)."""


def run_file_bytes(scene: Scene) -> float:
    """Estimated size of a job's run file, bytes: frames x observation cells x fields x 4 bytes,
    plus per-frame scalars and the grid (x, y, solid)."""
    frames = scene.t_end / scene.output_interval + 1
    nx, ny = scene.chute.length / scene.obs_dx, scene.chute.width / scene.obs_dx
    return frames * (nx * ny * _FIELD_BYTES + _FRAME_BYTES) + nx * ny * 9 + _FILE_BYTES


def disk_free_bytes(settings: Settings) -> int:
    """Free bytes of the data directory's file system, available to this user."""
    return shutil.disk_usage(settings.data_dir).free


def check_disk_space(scene: Scene, settings: Settings, free: int | None = None) -> None:
    """DiskSpaceError unless the run file of ``scene`` fits in the data directory's free disk
    (``free`` bytes, default: measured now) above ``disk_reserve_bytes``."""
    free = disk_free_bytes(settings) if free is None else free
    needed = run_file_bytes(scene)
    if not needed + settings.disk_reserve_bytes <= free:
        raise DiskSpaceError(
            f"the run file needs about {needed / 2**20:.4g} MiB but {settings.data_dir} has "
            f"{free / 2**20:.4g} MiB free, less the server's reserve disk_reserve_bytes = "
            f"{settings.disk_reserve_bytes} (GRANFLOW_DISK_RESERVE_BYTES)")


def check_scene_limits(scene: Scene, settings: Settings) -> None:
    """Raise LimitError naming the first limit the scene exceeds (t_end, frames, observation
    cells); sizes are computed in floats, so absurd grids get a message, not an overflow."""
    if scene.t_end > settings.max_t_end:
        raise _over(f"t_end {scene.t_end} s", "max_t_end", settings)
    frames = scene.t_end / scene.output_interval + 1
    if not frames <= settings.max_frames:
        raise _over(f"t_end / output_interval gives {frames:.4g} frames", "max_frames", settings)
    cells = (scene.chute.length / scene.obs_dx) * (scene.chute.width / scene.obs_dx)
    if not cells <= settings.max_cells:
        raise _over(f"obs_dx = {scene.obs_dx} m gives {cells:.4g} observation cells", "max_cells", settings)


def check_run_limits(kind: str, scene: Scene, config: BaseModel, settings: Settings) -> None:
    """Raise LimitError naming the first limit a ``kind`` solver for ``scene`` and ``config``
    would exceed, from the scene and the solver's own cost estimate."""
    check_scene_limits(scene, settings)
    cost = estimate_cost(kind, scene, config)
    if not cost.cells <= settings.max_cells:
        raise _over(f"{cost.basis} gives {cost.cells:.4g} {kind} cells", "max_cells", settings)
    if not cost.particles <= settings.max_particles:
        raise _over(f"the scene needs about {cost.particles:.4g} {kind} particles with {cost.basis}",
                    "max_particles", settings)


def check_job_limits(spec: JobSpec, settings: Settings) -> None:
    """Raise LimitError naming the first limit ``spec`` exceeds, the free disk included."""
    check_run_limits(spec.solver, spec.scene, spec.config, settings)
    check_disk_space(spec.scene, settings)
