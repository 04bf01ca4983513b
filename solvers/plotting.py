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
from .runfile import Run, read_run
from .scene import Scene

__all__ = ["PLOT_FIELDS", "centre_line_index", "colour_limits", "draw_obstacles", "draw_overhead",
           "draw_v_pa_history", "draw_vacuum_boundary", "field_values", "literal", "mark_obstacles_on_line",
           "vacuum_lines",
           "plot_figure", "plot_frames", "plot_run", "select_frames", "side_surface"]

PLOT_FIELDS = {
    "h": ("thickness h", "mm", 1e3),
    "surface_height": ("free-surface height", "mm", 1e3),
    "u": ("downslope velocity u", "m/s", 1.0),
    "v": ("cross-slope velocity v", "m/s", 1.0),
    "speed": ("speed |(u, v)|", "m/s", 1.0),
    "solid_fraction": ("solid fraction", "1", 1.0),
}
"""Fields a map can show: (label, display unit, factor from SI to the display unit)."""
ROBUST_PERCENTILE = 99.0
"""The default colour scale ends at this percentile of the field over the wet cells
(h >= 1 mm) of the frames shown, so a local shock does not turn the bulk flow into one colour."""
_SAMPLE = 20_000
"""Wet-cell values per frame kept for the percentile (evenly strided)."""
MAP_PARTICLES = 2_000
"""At most this many particles (evenly strided) are dotted on an overhead map, small and
translucent, so that they mark where the particles are without hiding the field."""


def literal(text: str) -> str:
    """``text`` (a scene name) as matplotlib draws it literally: ``$`` escaped, no mathtext."""
    return text.replace("$", r"\$")


def field_values(obs: Observation, field: str) -> np.ma.MaskedArray:
    """``field`` of ``obs`` in its display unit (:data:`PLOT_FIELDS`), obstacle cells masked.
    ValueError naming the field when it is unknown or the run does not hold it."""
    if field not in PLOT_FIELDS:
        raise ValueError(f"field must be one of {sorted(PLOT_FIELDS)}, got {field!r}")
    if field == "speed":
        values = np.hypot(obs.u, obs.v)
    else:
        values = getattr(obs, field)
        if values is None:
            raise ValueError(f"field {field!r} is not in this run (the DEM stores surface_height and "
                             "solid_fraction); choose one of h, u, v, speed")
    return np.ma.masked_where(obs.solid, values * PLOT_FIELDS[field][2])


def colour_limits(observations, field: str, vmin: float | None = None,
                  vmax: float | None = None) -> tuple[float, float]:
    """(vmin, vmax) of a map of ``field`` over ``observations`` (display units): the given
    limits, else 0 (-vmax for v) to the :data:`ROBUST_PERCENTILE` th percentile over the wet
    cells (1 for an empty run). ValueError if vmin >= vmax."""
    if vmin is None or vmax is None:
        samples = []
        for obs in observations:
            wet = (obs.h >= VACUUM_THICKNESS) & ~obs.solid
            values = field_values(obs, field).data[wet]
            samples.append(np.abs(values[:: max(1, values.size // _SAMPLE)]))
        values = np.concatenate(samples) if samples else np.zeros(0)
        top = float(np.percentile(values, ROBUST_PERCENTILE)) if values.size else 0.0
        top = top if top > 0 else 1.0
        vmax = top if vmax is None else vmax
        vmin = (-vmax if field == "v" else 0.0) if vmin is None else vmin
    if not (np.isfinite(vmin) and np.isfinite(vmax) and vmin < vmax):
        raise ValueError(f"vmin must be below vmax (both finite), got vmin={vmin}, vmax={vmax}")
    return float(vmin), float(vmax)


def select_frames(t: np.ndarray, t_range: tuple[float, float] | None = None, stride: int = 1) -> np.ndarray:
    """Indices of the frames with t_range[0] <= t <= t_range[1] (s), every ``stride``-th.
    ValueError naming the argument when nothing is left or an argument is out of range."""
    if int(stride) != stride or stride < 1:
        raise ValueError(f"stride must be an integer >= 1, got {stride}")
    keep = np.arange(len(t))
    if t_range is not None:
        t0, t1 = t_range
        if not t0 <= t1:
            raise ValueError(f"t_range must be (t_start, t_end) with t_start <= t_end, got {t_range}")
        keep = keep[(t >= t0 - 1e-9) & (t <= t1 + 1e-9)]
        if not keep.size:
            raise ValueError(f"t_range {t_range} s holds no frame: the run spans {t[0]:.6g}-{t[-1]:.6g} s")
    return keep[:: int(stride)]


def side_surface(obs: Observation, j: int) -> tuple[np.ndarray, str]:
    """The free surface along row ``j`` (m, 0 in obstacle cells) and its name: the DEM's
    ``surface_height`` where the run has it, else the depth-averaged thickness h."""
    if obs.surface_height is not None:
        return np.where(obs.solid[j], 0.0, obs.surface_height[j]), "free surface (surface_height)"
    return np.where(obs.solid[j], 0.0, obs.h[j]), "free surface (h)"


def draw_overhead(ax, obs: Observation, scene: Scene, *, vmax: float | None = None,
                  particles: np.ndarray | None = None, field: str = "h", vmin: float | None = None,
                  cmap: str | None = None):
    """Overhead map of ``field`` (display units, :data:`PLOT_FIELDS`) with the obstacles and
    the h = 1 mm vacuum boundary; limits default to :func:`colour_limits` of this frame."""
    mm = 1e3
    values = field_values(obs, field)
    vmin, vmax = colour_limits([obs], field, vmin, vmax)
    extent = (obs.x[0] * mm, obs.x[-1] * mm, obs.y[0] * mm, obs.y[-1] * mm)
    dx = (obs.x[1] - obs.x[0]) * mm if len(obs.x) > 1 else 0.0
    dy = (obs.y[1] - obs.y[0]) * mm if len(obs.y) > 1 else 0.0
    extent = (extent[0] - dx / 2, extent[1] + dx / 2, extent[2] - dy / 2, extent[3] + dy / 2)
    image = ax.imshow(values, origin="lower", extent=extent, cmap=cmap or default_cmap(field), aspect="equal",
                      vmin=vmin, vmax=vmax, interpolation="nearest")
    draw_vacuum_boundary(ax, obs)
    draw_obstacles(ax, scene)
    if particles is not None and len(particles):
        ax.scatter(particles[:, 0] * mm, particles[:, 1] * mm, s=0.2, c="white", alpha=0.3)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    return image


def default_cmap(field: str) -> str:
    """viridis, or a diverging map for the signed cross-slope velocity v."""
    return "RdBu_r" if field == "v" else "viridis"


def colour_label(field: str) -> str:
    label, unit, _ = PLOT_FIELDS[field]
    return f"{label} ({unit})" if unit != "1" else label


def vacuum_lines(obs: Observation) -> list[np.ndarray]:
    """The h = 1 mm contour of ``obs`` as lines of (x, y) points in mm, obstacle cells
    masked: the lines matplotlib's ``contour`` draws (contourpy's mpl2014 algorithm with
    corner masking, its defaults), computed without building a contour artist."""
    if len(obs.x) < 2 or len(obs.y) < 2 or not (obs.h < VACUUM_THICKNESS).any():
        return []
    import contourpy

    lines = contourpy.contour_generator(obs.x * 1e3, obs.y * 1e3, np.ma.masked_where(obs.solid, obs.h * 1e3),
                                        name="mpl2014", corner_mask=True, line_type="SeparateCode")
    return lines.lines(VACUUM_THICKNESS * 1e3)[0]  # (points of each line, their path codes)


def draw_vacuum_boundary(ax, obs: Observation):
    """The h = 1 mm contour (white) of ``obs`` on an overhead map in mm, a LineCollection
    (set new lines with ``set_segments(vacuum_lines(obs))``)."""
    from matplotlib.collections import LineCollection

    return ax.add_collection(LineCollection(vacuum_lines(obs), colors="white", linewidths=1.0), autolim=False)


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
             particles: bool = False, field: str = "h", vmin: float | None = None,
             vmax: float | None = None, cmap: str | None = None) -> Path:
    """Write a PNG of a run file: overhead map of ``field``, centre-line free surface, V_pa history.

    ``t`` picks the snapshot (default: the last frame with the inlet open, i.e. the
    steady state of a run that ends in run-out; the last frame if the inlet never was
    open); ``particles`` overlays the particle positions stored by DEM runs
    (``granflow run --particles``), if present; ``field`` is one of :data:`PLOT_FIELDS`,
    ``vmin``/``vmax`` its colour limits in display units (default :func:`colour_limits`),
    ``cmap`` a matplotlib colour map name.
    """
    out = Path(out) if out else Path(path).with_suffix(".png")
    fig = plot_figure(read_run(path), t=t, particles=particles, field=field, vmin=vmin, vmax=vmax, cmap=cmap)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out


def plot_figure(run: Run, *, t: float | None = None, particles: bool = False, field: str = "h",
                vmin: float | None = None, vmax: float | None = None, cmap: str | None = None) -> Figure:
    """The figure :func:`plot_run` writes, of a read :class:`~solvers.runfile.Run`."""
    k = default_snapshot(run.inlet) if t is None else run.index_at(t)
    obs = run.frame(k)
    scene = run.scene
    positions = run.particles(k) if particles else None
    if positions is not None:  # a thinned sample marks where they are without hiding the map
        positions = positions[:: max(1, -(-len(positions) // MAP_PARTICLES))]

    fig = Figure(figsize=(11, 8.5), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=(1.3, 1))
    ax_map = top.subplots()
    image = draw_overhead(ax_map, obs, scene, particles=positions, field=field, vmin=vmin, vmax=vmax, cmap=cmap)
    top.colorbar(image, ax=ax_map, label=colour_label(field), fraction=0.03, extend="both" if field == "v" else "max")
    ax_map.set_title(f"{literal(scene.name)} ({run.solver}): {PLOT_FIELDS[field][0]} at t = {obs.t:.3f} s, "
                     "white: h = 1 mm vacuum boundary")

    ax_prof, ax_v = bottom.subplots(1, 2)
    j = centre_line_index(obs.y, scene)
    surface, label = side_surface(obs, j)
    ax_prof.plot(obs.x * 1e3, surface * 1e3, color="C0", label=label)
    if obs.surface_height is not None:
        ax_prof.plot(obs.x * 1e3, np.where(obs.solid[j], 0.0, obs.h[j]) * 1e3, color="C0", linestyle=":",
                     label="h (mass per area over particle density)")
    mark_obstacles_on_line(ax_prof, scene, obs.y[j])
    ax_prof.set_xlabel("x (mm)")
    ax_prof.set_ylabel("z (mm)")
    ax_prof.set_ylim(0.0, max(1.1 * float(surface.max()) * 1e3, 1.0))
    ax_prof.legend(loc="upper right", fontsize="small")
    ax_prof.set_title(f"centre line y = {obs.y[j] * 1e3:.0f} mm")

    draw_v_pa_history(ax_v, run.t, run.V_pa, run.inlet)
    ax_v.axvline(obs.t, color="C0", linewidth=0.8)
    ax_v.set_title("average particle speed (run-up, steady state, run-out)")
    return fig


def plot_frames(path: str | Path, frames_dir: str | Path, *, t_range: tuple[float, float] | None = None,
                stride: int = 1, particles: bool = False, field: str = "h", vmin: float | None = None,
                vmax: float | None = None, cmap: str | None = None) -> list[Path]:
    """:func:`plot_run` of every chosen frame (``t_range`` in s, every ``stride``-th) as
    ``frames_dir/frame_NNNNN.png`` (NNNNN the run frame), all on one colour scale (by default
    :func:`colour_limits` over the chosen frames). Returns the files written."""
    run = read_run(path)
    chosen = select_frames(run.t, t_range, stride)
    vmin, vmax = colour_limits((run.frame(int(k)) for k in chosen), field, vmin, vmax)
    frames_dir = Path(frames_dir)
    return [plot_run(path, frames_dir / f"frame_{int(k):05d}.png", t=float(run.t[k]), particles=particles,
                     field=field, vmin=vmin, vmax=vmax, cmap=cmap) for k in chosen]
