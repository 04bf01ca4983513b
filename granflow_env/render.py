"""``render_mode="rgb_array"``: the overhead thickness map of a granflow snapshot.

Draws h (mm) over the chute, the obstacles as grey discs, the granular-vacuum
contour h = 1 mm (:data:`solvers.diagnostics.VACUUM_THICKNESS`) and, when given,
particle positions (DEM). Uses matplotlib's object-oriented Agg canvas, no pyplot,
so it is safe in worker processes and threads.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from solvers import Observation, Scene
from solvers.diagnostics import VACUUM_THICKNESS

__all__ = ["render_thickness_map"]


def render_thickness_map(obs: Observation, scene: Scene, h_scale: float,
                         particles: np.ndarray | None = None, width_px: int = 640) -> np.ndarray:
    """RGB image (height, width, 3) uint8 of ``obs.h`` with obstacles and the vacuum contour.

    ``h_scale`` (m) is the top of the colour scale, fixed so frames of an episode compare
    (thicker cells saturate); ``particles``
    is an optional (n, 2) array of particle centres (x, y), m.
    """
    c = scene.chute
    aspect = c.width / c.length
    fig = Figure(figsize=(6.4, max(1.6, 6.4 * aspect + 0.9)), dpi=width_px / 6.4)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    extent = (c.x_min * 1e3, c.x_max * 1e3, c.y_min * 1e3, c.y_max * 1e3)
    image = ax.imshow(obs.h * 1e3, origin="lower", extent=extent, cmap="viridis",
                      vmin=0.0, vmax=h_scale * 1e3, interpolation="nearest")
    if obs.h.shape[0] > 1 and obs.h.shape[1] > 1:
        ax.contour(obs.x * 1e3, obs.y * 1e3, np.where(obs.solid, np.inf, obs.h),
                   levels=[VACUUM_THICKNESS], colors="white", linewidths=1.0)
    if particles is not None and len(particles):
        ax.scatter(particles[:, 0] * 1e3, particles[:, 1] * 1e3, s=0.2, c="black", alpha=0.3)
    for ob in scene.obstacles:
        ax.add_patch(Circle((ob.center[0] * 1e3, ob.center[1] * 1e3), ob.radius * 1e3,
                            color="0.6", zorder=3))
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"{scene.name}  t = {obs.t:.3f} s  inlet {'on' if obs.inlet else 'off'}")
    fig.colorbar(image, ax=ax, label="h (mm)")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
