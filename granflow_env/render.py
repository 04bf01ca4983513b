"""``render_mode="rgb_array"``: the overhead thickness map of a granflow snapshot.

The map itself (h in mm, the obstacles, the granular-vacuum contour h = 1 mm and, when
given, particle positions) is :func:`solvers.plotting.draw_overhead`, the same picture as
``granflow plot``; this module puts it on an off-screen Agg canvas with a title and a
colour bar and returns the pixels.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from solvers import Observation, Scene

__all__ = ["render_thickness_map"]


def render_thickness_map(obs: Observation, scene: Scene, h_scale: float,
                         particles: np.ndarray | None = None, width_px: int = 640) -> np.ndarray:
    """RGB image (height, width, 3) uint8 of ``obs.h`` with obstacles and the vacuum contour.

    ``h_scale`` (m) is the top of the colour scale, fixed so frames of an episode compare
    (thicker cells saturate); ``particles`` is an optional (n, 2) array of particle
    centres (x, y), m.
    """
    from solvers.plotting import draw_overhead

    c = scene.chute
    fig = Figure(figsize=(6.4, max(1.6, 6.4 * c.width / c.length + 1.0)), dpi=width_px / 6.4,
                 layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    image = draw_overhead(ax, obs, scene, vmax=h_scale * 1e3, particles=particles)
    ax.set_title(f"{scene.name}  t = {obs.t:.3f} s  inlet {'on' if obs.inlet else 'off'}")
    fig.colorbar(image, ax=ax, label="h (mm)")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
