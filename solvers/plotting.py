"""Pictures of run files in the style of the paper's figures.

Uses matplotlib's object-oriented ``Figure`` (no pyplot), so it needs no screen and
never switches the user's backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .diagnostics import VACUUM_THICKNESS
from .geometry import patch, span_on_line, stagnation
from .observation import Observation
from .runfile import read_run
from .scene import Scene

__all__ = ["centre_line_index", "draw_obstacles", "draw_overhead", "draw_v_pa_history",
           "draw_vacuum_boundary", "mark_obstacles_on_line", "plot_run"]


def draw_overhead(ax, obs: Observation, scene: Scene, *, vmax: float | None = None,
                  particles: np.ndarray | None = None):
    """Overhead map of h (mm) with the obstacles and the h = 1 mm vacuum boundary."""
    mm = 1e3
    h = np.ma.masked_where(obs.solid, obs.h * mm)
    extent = (obs.x[0] * mm, obs.x[-1] * mm, obs.y[0] * mm, obs.y[-1] * mm)
    dx = (obs.x[1] - obs.x[0]) * mm if len(obs.x) > 1 else 0.0
    dy = (obs.y[1] - obs.y[0]) * mm if len(obs.y) > 1 else 0.0
    extent = (extent[0] - dx / 2, extent[1] + dx / 2, extent[2] - dy / 2, extent[3] + dy / 2)
    image = ax.imshow(h, origin="lower", extent=extent, cmap="viridis", aspect="equal",
                      vmin=0.0, vmax=vmax or max(float(h.max()), 1.0), interpolation="nearest")
    draw_vacuum_boundary(ax, obs)
    draw_obstacles(ax, scene)
    if particles is not None and len(particles):
        ax.scatter(particles[:, 0] * mm, particles[:, 1] * mm, s=0.2, c="white", alpha=0.3)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    return image


def draw_vacuum_boundary(ax, obs: Observation):
    """The h = 1 mm contour (white) of ``obs`` on an overhead map in mm; None if there is none."""
    if len(obs.x) > 1 and len(obs.y) > 1 and (obs.h < VACUUM_THICKNESS).any():
        return ax.contour(obs.x * 1e3, obs.y * 1e3, np.where(obs.solid, np.inf, obs.h * 1e3),
                          levels=[VACUUM_THICKNESS * 1e3], colors="white", linewidths=1.0)
    return None


def draw_obstacles(ax, scene: Scene) -> None:
    """The scene's obstacles as grey shapes on an overhead map in mm."""
    for ob in scene.obstacles:
        ax.add_patch(patch(ob, 1e3, facecolor="0.6", edgecolor="black"))


def centre_line_index(y: np.ndarray, scene: Scene) -> int:
    """Row of the observation grid nearest the primary obstacle's centre line (else the chute's)."""
    c = scene.chute
    yc = stagnation(scene.obstacles[0]).y_line if scene.obstacles else 0.5 * (c.y_min + c.y_max)
    return int(np.argmin(np.abs(y - yc)))


def mark_obstacles_on_line(ax, scene: Scene, y_line: float) -> None:
    """Shade the x extent (mm) of the obstacles cut by the line y = ``y_line`` (m)."""
    for ob in scene.obstacles:
        if (span := span_on_line(ob, y_line)) is not None:
            ax.axvspan(span[0] * 1e3, span[1] * 1e3, color="0.7", label=ob.shape)


def draw_v_pa_history(ax, t: np.ndarray, v_pa: np.ndarray, inlet: np.ndarray) -> None:
    """V_pa (m/s) against t (s), with a dashed line where the inlet first turns off."""
    ax.plot(t, v_pa, color="C1")
    off = np.nonzero(~np.asarray(inlet, dtype=bool))[0]
    if off.size:
        ax.axvline(t[off[0]], color="0.5", linestyle="--", label="inlet off")
        ax.legend(loc="best")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("V_pa (m/s)")


def default_snapshot(inlet: np.ndarray) -> int:
    """Index of the last frame with the inlet open (the last frame if none is)."""
    open_frames = np.flatnonzero(np.asarray(inlet, dtype=bool))
    return int(open_frames[-1]) if open_frames.size else len(inlet) - 1


def plot_run(path: str | Path, out: str | Path | None = None, *, t: float | None = None,
             particles: bool = False) -> Path:
    """Write a PNG of a run file: overhead h map, centre-line thickness, V_pa history.

    ``t`` picks the snapshot (default: the last frame with the inlet open, i.e. the
    steady state of a run that ends in run-out; the last frame if the inlet never was
    open); ``particles`` overlays the particle positions stored by DEM runs
    (``granflow run --particles``), if present.
    """
    run = read_run(path)
    out = Path(out) if out else Path(path).with_suffix(".png")
    k = default_snapshot(run.inlet) if t is None else run.index_at(t)
    obs = run.frame(k)
    scene = run.scene
    positions = run.particles(k) if particles else None

    fig = Figure(figsize=(11, 8.5), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=(1.3, 1))
    ax_map = top.subplots()
    image = draw_overhead(ax_map, obs, scene, particles=positions)
    top.colorbar(image, ax=ax_map, label="h (mm)", fraction=0.03)
    ax_map.set_title(f"{scene.name} ({run.solver}): thickness at t = {obs.t:.3f} s, "
                     "white: h = 1 mm vacuum boundary")

    ax_prof, ax_v = bottom.subplots(1, 2)
    j = centre_line_index(obs.y, scene)
    ax_prof.plot(obs.x * 1e3, obs.h[j] * 1e3, color="C0")
    mark_obstacles_on_line(ax_prof, scene, obs.y[j])
    ax_prof.set_xlabel("x (mm)")
    ax_prof.set_ylabel("h (mm)")
    ax_prof.set_title(f"centre-line thickness at y = {obs.y[j] * 1e3:.0f} mm")

    draw_v_pa_history(ax_v, run.t, run.V_pa, run.inlet)
    ax_v.axvline(obs.t, color="C0", linewidth=0.8)
    ax_v.set_title("average particle speed (run-up, steady state, run-out)")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
