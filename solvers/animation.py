"""Animations of run files: overhead h map, centre-line side view and V_pa history over time.

matplotlib draws each frame (the object-oriented ``Figure``, no screen needed; the axes
once, then only the artists that change) and they are encoded as MP4 (H.264, imageio and
the ffmpeg binary that the imageio-ffmpeg wheel ships) or GIF (Pillow, one palette for all
frames). One video frame per chosen run frame.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from tqdm.auto import tqdm

from .plotting import (
    MAP_PARTICLES,
    PLOT_FIELDS,
    centre_line_index,
    colour_label,
    colour_limits,
    default_cmap,
    draw_obstacles,
    draw_v_pa_history,
    draw_vacuum_boundary,
    field_values,
    literal,
    mark_obstacles_on_line,
    select_frames,
    side_surface,
    vacuum_lines,
)
from .runfile import Run, read_run

__all__ = ["ANIMATION_FORMATS", "animate_run"]

ANIMATION_FORMATS = (".mp4", ".gif")
FIGURE_INCHES = (12.8, 7.2)
"""Figure size, in; at the default 100 dpi a 1280 x 720 video (a multiple of the 16-pixel
macroblocks of H.264)."""


def _side_top(run: Run, obs, k: int, j: int, band: float, particles: bool) -> float:
    """Top of the side view in frame ``k`` (``obs``), m: the highest free surface on row
    ``j`` and, with ``particles``, the highest particle top (z + radius) within ``band`` of
    the row."""
    top = float(side_surface(obs, j)[0].max())
    if particles:
        snap = run.particle_snapshot(k)
        if snap is not None and len(snap["positions"]):
            pos = snap["positions"]
            near = np.abs(pos[:, 1] - run.y[j]) < band
            if near.any():
                radii = snap.get("radii", np.zeros(len(pos)))
                top = max(top, float((pos[near, 2] + radii[near]).max()))
    return top


GIF_PALETTE_FRAMES = 8
"""The GIF's one palette is made from this many frames, evenly spread over those shown."""


class _GifWriter:
    """A GIF (Pillow) whose frames share one 256-colour palette, made (maximum coverage, no
    dithering) from a few of the animation's own frames: what does not change between frames
    stays the same bytes, so the GIF is a fraction of per-frame palettes' size and encodes
    several times faster. The quantised frames (one byte a pixel) are held until the end."""

    def __init__(self, out: Path, fps: float, samples: list[np.ndarray]):
        from PIL import Image

        self._Image, self.out, self.duration, self.frames = Image, out, 1000.0 / fps, []
        self.palette = Image.fromarray(np.concatenate(samples, axis=0)).quantize(
            colors=256, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE)

    def append_data(self, picture: np.ndarray) -> None:
        self.frames.append(self._Image.fromarray(picture).quantize(palette=self.palette,
                                                                   dither=self._Image.Dither.NONE))

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.frames[0].save(self.out, save_all=True, append_images=self.frames[1:],
                                duration=self.duration, loop=0)


def _frame_writer(out: Path, fps: float, frames: _Frames):
    """The video writer of ``out``: H.264 MP4 through imageio's ffmpeg, or a one-palette GIF."""
    if out.suffix == ".mp4":
        import imageio.v2 as imageio

        return imageio.get_writer(out, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                  macro_block_size=16, pixelformat="yuv420p")
    spread = np.unique(np.linspace(0, len(frames.frames) - 1, GIF_PALETTE_FRAMES).round().astype(int))
    return _GifWriter(out, fps, [frames.draw(int(frames.frames[i])) for i in spread])


class _Frames:
    """The animation's figure and the artists that change from one run frame to the next."""

    def __init__(self, run: Run, dpi: float, particles: bool, *, field: str = "h",
                 vmin: float | None = None, vmax: float | None = None, cmap: str | None = None,
                 frames: np.ndarray | None = None):
        scene = run.scene
        mm = 1e3
        self.run, self.scene, self.field = run, scene, field
        self.particles = particles
        self.frames = np.arange(len(run)) if frames is None else np.asarray(frames)
        self.j = centre_line_index(run.y, scene)
        ny, nx = run.solid.shape
        dx = (run.x[1] - run.x[0]) * mm if nx > 1 else 1.0
        dy = (run.y[1] - run.y[0]) * mm if ny > 1 else 1.0
        extent = (run.x[0] * mm - dx / 2, run.x[-1] * mm + dx / 2, run.y[0] * mm - dy / 2, run.y[-1] * mm + dy / 2)
        self.band = max(abs(run.y[1] - run.y[0]) if len(run.y) > 1 else 0.0, 2e-3)
        tops = []

        def scanned():  # one read of each frame gives the colour scale and the side view's top
            for k in self.frames:
                obs = run.frame(k)
                tops.append(_side_top(run, obs, k, self.j, self.band, particles))
                yield obs

        frames_read = scanned()
        self.vmin, self.vmax = colour_limits(frames_read, field, vmin, vmax)
        deque(frames_read, maxlen=0)  # the frames colour_limits did not need (given limits)
        side_top_mm = max(max(tops) * mm, 1.0)

        self.fig = fig = Figure(figsize=FIGURE_INCHES, dpi=dpi, layout="constrained")
        self.canvas = FigureCanvasAgg(fig)
        left, right = fig.subfigures(1, 2, width_ratios=(1.45, 1))
        self.ax_map = left.subplots()
        self.image = self.ax_map.imshow(np.ma.masked_all((ny, nx)), origin="lower", extent=extent,
                                        cmap=cmap or default_cmap(field), aspect="equal", vmin=self.vmin,
                                        vmax=self.vmax, interpolation="nearest")
        self.vacuum = draw_vacuum_boundary(self.ax_map, run.frame(int(self.frames[0])))
        draw_obstacles(self.ax_map, scene)
        left.colorbar(self.image, ax=self.ax_map, label=colour_label(field), location="bottom", fraction=0.05,
                      shrink=0.6, extend="both" if field == "v" else "max")
        self.ax_map.set_xlabel("x (mm)")
        self.ax_map.set_ylabel("y (mm)")
        self.ax_map.set_title(f"{literal(scene.name)} ({run.solver}): {PLOT_FIELDS[field][0]}, "
                              "white: h = 1 mm vacuum boundary")
        self.clock = self.ax_map.text(0.01, 0.98, "", transform=self.ax_map.transAxes, ha="left", va="top",
                                      bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
        self.scatter_map = (self.ax_map.scatter([], [], s=0.2, c="k", alpha=0.25, linewidths=0)
                            if particles else None)

        self.ax_side, self.ax_v = right.subplots(2, 1)
        x_mm = run.x * mm
        self.side = Polygon(np.zeros((2 * nx, 2)), closed=True, facecolor="C0", alpha=0.35, edgecolor="none")
        self.ax_side.add_patch(self.side)
        first = run.frame(int(self.frames[0]))
        (self.surface,) = self.ax_side.plot(x_mm, np.zeros(nx), color="C0", label=side_surface(first, self.j)[1])
        self.thickness = (self.ax_side.plot(x_mm, np.zeros(nx), color="C0", linestyle=":",
                                            label="h (mass per area over particle density)")[0]
                          if first.surface_height is not None else None)
        mark_obstacles_on_line(self.ax_side, scene, run.y[self.j])
        self.scatter_side = (self.ax_side.scatter([], [], s=1.0, c="k", alpha=0.5, label="particles")
                             if particles else None)
        self.ax_side.set_xlim(extent[0], extent[1])
        self.ax_side.set_ylim(0.0, 1.1 * side_top_mm)
        self.ax_side.set_xlabel("x (mm)")
        self.ax_side.set_ylabel("z (mm)")
        self.ax_side.set_title(f"side view on the centre line y = {run.y[self.j] * mm:.0f} mm")
        self.ax_side.legend(loc="upper right", fontsize="small")

        draw_v_pa_history(self.ax_v, run.t, run.V_pa, run.inlet)
        self.ax_v.set_title("average particle speed V_pa")
        self.time_line = self.ax_v.axvline(run.t[0], color="C0", linewidth=1.0)
        (self.time_dot,) = self.ax_v.plot([run.t[0]], [run.V_pa[0]], "o", color="C0")
        self._x_mm = x_mm
        # blitting: everything else is drawn once, these are drawn over it frame by frame
        self._moving = [self.image, self.vacuum, *self.ax_map.patches, self.scatter_map, self.clock, self.side,
                        self.surface, self.thickness, self.scatter_side, self.time_line, self.time_dot]
        self._moving = [artist for artist in self._moving if artist is not None]
        for artist in self._moving:
            artist.set_animated(True)
        self.canvas.draw()
        fig.set_layout_engine("none")  # the layout drawn without the moving artists holds for all frames
        self._background = self.canvas.copy_from_bbox(fig.bbox)

    def draw(self, k: int) -> np.ndarray:
        """Render run frame ``k``; returns the RGB picture (height, width, 3) uint8."""
        mm = 1e3
        run = self.run
        obs = run.frame(k)
        self.image.set_data(field_values(obs, self.field))
        self.vacuum.set_segments(vacuum_lines(obs))
        self.clock.set_text(f"t = {obs.t:.3f} s, inlet {'on' if obs.inlet else 'off'}")
        profile = side_surface(obs, self.j)[0] * mm
        self.surface.set_ydata(profile)
        if self.thickness is not None:
            self.thickness.set_ydata(np.where(obs.solid[self.j], 0.0, obs.h[self.j]) * mm)
        self.side.set_xy(np.column_stack([np.concatenate([self._x_mm, self._x_mm[::-1]]),
                                          np.concatenate([profile, np.zeros_like(profile)])]))
        if self.particles:
            snapshot = run.particle_snapshot(k)
            pos = snapshot["positions"] if snapshot is not None else np.zeros((0, 3))
            self.scatter_map.set_offsets(pos[:: max(1, -(-len(pos) // MAP_PARTICLES)), :2] * mm)
            near = np.abs(pos[:, 1] - run.y[self.j]) < self.band
            self.scatter_side.set_offsets(pos[near][:, [0, 2]] * mm)
        self.time_line.set_xdata([obs.t, obs.t])
        self.time_dot.set_data([obs.t], [obs.V_pa])
        self.canvas.restore_region(self._background)
        for artist in self._moving:
            self.fig.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def animate_run(path: str | Path, out: str | Path | None = None, *, fps: float = 10.0,
                dpi: float = 100.0, particles: bool | None = None, progress: bool = True,
                field: str = "h", vmin: float | None = None, vmax: float | None = None,
                cmap: str | None = None, t_range: tuple[float, float] | None = None, stride: int = 1,
                frames_dir: str | Path | None = None) -> Path:
    """Write an animation (``.mp4`` or ``.gif``) of a run file, one video frame per run frame.

    Each frame: the overhead map of ``field`` (:data:`solvers.plotting.PLOT_FIELDS`, default
    h in mm) with the obstacles and the h = 1 mm vacuum boundary, a side view along the
    primary obstacle's centre line (the free surface: the DEM's surface_height, with h
    dotted, or the continuum's h; for DEM runs stored with ``--particles`` the particles
    within one observation cell or 2 mm of that line), and the V_pa history with a marker
    at the frame's time. ``fps`` frames per second of video; ``dpi`` scales the 12.8 x 7.2
    in figure; ``particles`` overlays stored particles (None: when the run has them; True on
    a run without raises ValueError). ``vmin``/``vmax`` fix the colour scale (display units;
    default 0 to the 99th percentile over the wet cells of the frames shown), ``cmap`` names
    a matplotlib colour map; ``t_range`` (s) and ``stride`` choose the frames; ``frames_dir``
    also writes each frame as ``frame_NNNNN.png`` there (NNNNN the run frame). Returns the
    path written.
    """
    run = read_run(path)
    out = Path(out) if out else Path(path).with_suffix(".mp4")
    if out.suffix not in ANIMATION_FORMATS:
        raise ValueError(f"animation file must end in one of {ANIMATION_FORMATS}, got {out.name!r}")
    if not (np.isfinite(fps) and 0 < fps <= 240):
        raise ValueError(f"fps must be in (0, 240] frames per second, got {fps}")
    if not (np.isfinite(dpi) and 10 <= dpi <= 600):
        raise ValueError(f"dpi must be in [10, 600], got {dpi}")
    if len(run) == 0:
        raise ValueError(f"{path} holds no frames")
    if particles and not run.has_particles:
        raise ValueError(f"{path} stores no particles (run the DEM with granflow run --particles)")
    if cmap is not None:
        import matplotlib

        if cmap not in matplotlib.colormaps:
            raise ValueError(f"cmap {cmap!r} is not a matplotlib colour map (e.g. viridis, magma, RdBu_r)")
    field_values(run.frame(0), field)  # an unknown field, or one the run lacks, fails before any work
    chosen = select_frames(run.t, t_range, stride)
    frames = _Frames(run, dpi, run.has_particles if particles is None else particles, field=field,
                     vmin=vmin, vmax=vmax, cmap=cmap, frames=chosen)
    out.parent.mkdir(parents=True, exist_ok=True)
    pictures = Path(frames_dir) if frames_dir is not None else None
    if pictures is not None:
        pictures.mkdir(parents=True, exist_ok=True)
    with _frame_writer(out, fps, frames) as writer:
        for k in tqdm(chosen, unit="frame", desc=f"animating {Path(path).name}", disable=not progress):
            picture = frames.draw(int(k))
            writer.append_data(picture)
            if pictures is not None:
                from PIL import Image

                Image.fromarray(picture).save(pictures / f"frame_{int(k):05d}.png")
    return out
