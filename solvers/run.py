"""The output loop: step a solver frame by frame and write a run file.

The solver owns its time step (CFL or contact stability); this loop only decides
when frames are taken and written, reports progress and honours a stop request.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from tqdm.auto import tqdm

from .base import Solver
from .errors import SolverStopped
from .observation import Observation
from .runfile import EXTRA_FIELDS, RunWriter

__all__ = ["run_to_file"]

FrameCallback = Callable[[int, Observation, dict[str, float]], None]


def run_to_file(solver: Solver, path: str | Path, *, t_end: float | None = None,
                output_interval: float | None = None, progress: bool = True,
                on_frame: FrameCallback | None = None,
                should_stop: Callable[[], bool] | None = None, particles: bool = False,
                resume: bool = False) -> int:
    """Run ``solver`` from its current state to ``t_end`` writing a frame every ``output_interval``.

    Defaults come from the scene. Frame 0 is the current state. ``on_frame(k, obs,
    diagnostics)`` is called after each frame is on disk; ``should_stop()`` is polled
    between two solver time steps and ends the run early (the file keeps every finished
    frame; the one being computed is dropped), so it must be cheap.
    ``particles`` also stores particle positions, velocities, radii, ids and angular velocities
    per frame (solvers with ``particle_positions()``, i.e. the DEM).
    ``resume`` continues an existing run file from the solver's current time (a solver
    restored from a checkpoint), dropping the file's frames from then on; without the file
    it starts a new one.
    Returns the number of frames written.
    """
    scene = solver.scene
    t_end = scene.t_end if t_end is None else float(t_end)
    interval = scene.output_interval if output_interval is None else float(output_interval)
    if not (math.isfinite(t_end) and t_end > solver.t):
        raise ValueError(f"t_end must be finite and after the current time {solver.t} s, got {t_end}")
    if not (math.isfinite(interval) and interval > 0):
        raise ValueError(f"output_interval must be a finite number of seconds > 0, got {interval}")
    n_frames = math.ceil((t_end - solver.t) / interval - 1e-9)
    if particles and not hasattr(solver, "particle_positions"):
        raise ValueError(f"the {solver.kind} solver has no particles to store")

    def particle_arrays():
        return solver.particle_positions() if particles else {}

    obs = solver.observe()
    diag = solver.diagnostics()
    extra = tuple(name for name in EXTRA_FIELDS if getattr(obs, name) is not None)
    with RunWriter(path, solver_kind=solver.kind, scene=scene, config=solver.config,
                   x=obs.x, y=obs.y, solid=obs.solid, diagnostic_names=list(diag),
                   describe=solver.describe(), particles=particles, extra_fields=extra,
                   resume_at=solver.t if resume else None) as writer:
        writer.append(obs, diag, **particle_arrays())
        if on_frame:
            on_frame(0, obs, diag)
        bar = tqdm(total=round(t_end - solver.t, 6), unit="sim s", disable=not progress,
                   desc=f"{solver.kind} {scene.name}",
                   bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s simulated [{elapsed}<{remaining}]{postfix}")
        solver.stop_when(should_stop)
        try:
            with bar:
                t0 = solver.t
                for k in range(1, n_frames + 1):
                    target = min(t_end, t0 + k * interval)
                    try:
                        obs = solver.step(target - solver.t)
                    except SolverStopped:
                        break
                    diag = solver.diagnostics()
                    writer.append(obs, diag, **particle_arrays())
                    bar.set_postfix(V_pa=f"{obs.V_pa:.3f}", inlet="on" if obs.inlet else "off", refresh=False)
                    bar.update(round(obs.t - t0, 6) - bar.n)
                    if on_frame:
                        on_frame(k, obs, diag)
        finally:
            solver.stop_when(None)
        return writer.frames
