"""Flow diagnostics shared by every solver: shock, granular vacuum, speeds.

All functions take fields on a uniform cell-centred grid (arrays shaped (ny, nx),
coordinates ``x`` (nx,) and ``y`` (ny,), m) so the continuum (on its compute grid)
and the DEM (on its coarse-graining grid) are measured by the same code.

Shock diagnostics are read on the upstream stagnation line y = y_c of the *primary*
obstacle (``scene.obstacles[0]``; the others shape the flow but are not read), from the
fields interpolated linearly in y. :func:`solvers.geometry.stagnation` gives the line, the
front x_f, the rear and the size D per shape: a cylinder's centre line, x_f = x_c - D/2,
D its diameter; a polygon's line through its most upstream point (a wedge's apex, the
middle of a face across the flow), x_f that point, D its cross-slope width:

* ``h2`` (m): the largest thickness within two sizes D upstream of the obstacle's
  forward point x_f (the shock height at the obstacle's front; ahead of a wedge whose
  jumps stay attached to the apex it is the undisturbed thickness, and the quantities
  below are NaN: there is no jump on the line).
* the shock foot: scanning upstream from the position of ``h2`` past the first cell
  thinner than h2 / 2 (inside the jump), the first cell at which the thickness stops
  falling faster than one part in ``FOOT_SCALE`` (0.1 m) per metre, i.e. by more than
  dx / FOOT_SCALE of itself per cell: the upstream edge of the captured jump. A
  gradient, not a drop per cell, so the foot is the same on every grid (the paper's
  incoming flow thins by about 0.2 % per mm, a captured jump rises by 5 % or more per
  cell down to dx = 0.5 mm). ``h1`` (m) and ``u1`` (m/s, the speed |u|) are read
  there; ``Fr1 = u1 / sqrt(g h1 cos zeta)``.
* the shock position x_s: where the thickness crosses (h1 + h2) / 2 between the foot
  and the peak (linear interpolation); ``ssd_over_d = (x_f - x_s) / D``.
* ``h2_theory`` (m): the normal-shock prediction of Eq. (19) from h1 and Fr1.
* ``ssd_over_d`` is therefore the **mid-height** reading; ``ssd_mid_over_d`` is the
  same number under an explicit name. The **foot** reading is ``x_foot`` (m), the
  downstream edge of the foot cell (where the rise begins), and
  ``ssd_foot_over_d = (x_f - x_foot) / D``: the larger of the two, by the width of the
  jump's upstream half.

The upstream average (``*_upstream``): the paper reads its upstream state from profiles,
not from one cell ("the upstream velocity u1 has used an averaged value according to the
velocity profile given in Fig. 15", Sec. IV C; h1 from the thickness profiles of Fig. 14,
"the flow thickness upstream of the shock, say, around x = 270 mm", Sec. V B). On a diffuse
jump (the DEM's, with the "upstream influence" region of its Figs. 11-13, where "the
velocity of the flow becomes substantially lower than the rest of the upstream flow") the
foot lies inside that region, where the flow is already slowed and thickened. So:

* the undisturbed upstream state is the centre-line speed maximum between the domain's
  upstream edge and the jump (the incoming flow accelerates down the chute until the
  obstacle slows it; cells thinner than ``VACUUM_THICKNESS`` are not searched);
* the upstream window is the contiguous band of centre-line cells around that maximum
  whose speed is within ``UPSTREAM_TOLERANCE`` (2 %) of it: upstream it ends where the
  accelerating flow was 2 % slower, downstream where the upstream influence has taken
  2 % off the speed. Its edges are ``x_upstream_start`` and ``x_upstream_end`` (m);
* ``h1_upstream`` (m) and ``u1_upstream`` (m/s) are the means of the centre-line
  thickness and speed over the window, ``Fr1_upstream = u1_upstream /
  sqrt(g h1_upstream cos zeta)``, ``h2_theory_upstream`` Eq. (19) from them.

Given the DEM's free-surface height (``surface``), :func:`flow_diagnostics` also reads the
same rules on it: ``h1_surface`` and ``h2_surface`` (foot and peak rules on the
free-surface profile, whose jump is found on that profile), ``h1_upstream_surface`` (the
mean free surface over the window found from the speed, the same window as
``h1_upstream``) and ``Fr1_upstream_surface``; the names without ``_surface`` are read on
the mass-equivalent depth h.

They are NaN when there is no primary obstacle or no shock in front of it (peak
thinner than ``VACUUM_THICKNESS``, or no jump by at least a factor 2 within the
domain).

The granular vacuum is the set of fluid cells with h < ``VACUUM_THICKNESS`` (the
paper's h = 1 mm contour) that is connected (4-neighbour) to the downstream half of
the primary obstacle: ``vacuum_area`` (m^2) and ``vacuum_length`` (m, from the rear
face x_c + D/2, a polygon's largest x, to the farthest vacuum cell edge);
``vacuum_open`` is 1 when the region reaches the outflow edge. ``front_x`` (m) is the downstream edge of the
farthest cell thicker than ``VACUUM_THICKNESS``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from .geometry import obstacle_mask, stagnation
from .scene import Scene

__all__ = [
    "FOOT_SCALE",
    "UPSTREAM_TOLERANCE",
    "VACUUM_THICKNESS",
    "DIAGNOSTIC_NAMES",
    "SURFACE_DIAGNOSTIC_NAMES",
    "flow_diagnostics",
    "mean_speeds",
    "normal_shock_ratio",
    "obstacle_mask",
    "upstream_window",
    "vacuum_diagnostics",
]

VACUUM_THICKNESS = 1.0e-3
"""Thickness below which a cell counts as granular vacuum, m (the paper's contour)."""
FOOT_SCALE = 0.1
"""Length, m: the thickness varying over a shorter scale h / |dh/dx| counts as inside the
shock (see the module docstring)."""
UPSTREAM_TOLERANCE = 0.02
"""Relative speed departure from the undisturbed upstream state (the centre-line speed
maximum) that bounds the upstream window (see the module docstring)."""

DIAGNOSTIC_NAMES = (
    "h1",
    "u1",
    "Fr1",
    "h2",
    "h2_theory",
    "ssd_over_d",
    "x_shock",
    "vacuum_area",
    "vacuum_length",
    "vacuum_open",
    "front_x",
    "ssd_mid_over_d",
    "ssd_foot_over_d",
    "x_foot",
    "h1_upstream",
    "u1_upstream",
    "Fr1_upstream",
    "h2_theory_upstream",
    "x_upstream_start",
    "x_upstream_end",
)
"""Names returned by :func:`flow_diagnostics`; solvers add V_pa, V_pa_wet and the masses."""
SURFACE_DIAGNOSTIC_NAMES = ("h1_surface", "h2_surface", "h1_upstream_surface", "Fr1_upstream_surface")
"""Names :func:`flow_diagnostics` adds when given the free-surface height (the DEM's)."""


def normal_shock_ratio(fr1: float) -> float:
    """h2 / h1 across a stationary normal shock, Eq. (19)."""
    return 0.5 * (math.sqrt(1.0 + 8.0 * fr1 * fr1) - 1.0)


def mean_speeds(h: np.ndarray, u: np.ndarray, v: np.ndarray, solid: np.ndarray) -> tuple[float, float]:
    """(V_pa, V_pa_wet), m/s: mean speed over all fluid cells, and over cells with h >= 1 mm."""
    speed = np.hypot(u, v)
    fluid = ~solid
    wet = fluid & (h >= VACUUM_THICKNESS)
    v_all = float(speed[fluid].mean()) if fluid.any() else 0.0
    v_wet = float(speed[wet].mean()) if wet.any() else 0.0
    return v_all, v_wet


def _centre_line(field: np.ndarray, y: np.ndarray, yc: float) -> np.ndarray:
    """Field interpolated linearly in y to y = yc, per column."""
    if field.shape[0] == 1:
        return field[0]
    j = int(np.clip(np.searchsorted(y, yc) - 1, 0, len(y) - 2))
    w = float(np.clip((yc - y[j]) / (y[j + 1] - y[j]), 0.0, 1.0))
    return (1.0 - w) * field[j] + w * field[j + 1]


_SHOCK_NAMES = ("h1", "u1", "Fr1", "h2", "h2_theory", "ssd_over_d", "x_shock", "ssd_mid_over_d",
                "ssd_foot_over_d", "x_foot")
_UPSTREAM_NAMES = ("h1_upstream", "u1_upstream", "Fr1_upstream", "h2_theory_upstream",
                   "x_upstream_start", "x_upstream_end")


def _jump(hc: np.ndarray, sc: np.ndarray, x: np.ndarray, scene: Scene) -> tuple[dict[str, float], int]:
    """Foot, peak and mid-height readings on one centre-line thickness profile ``hc``
    (speed ``sc``), and the index of the first cell inside the jump (-1 when there is none)."""
    out = dict.fromkeys(_SHOCK_NAMES, math.nan)
    st = stagnation(scene.obstacles[0])
    x_front = st.x_front
    upstream = np.nonzero((x < x_front) & (x >= x_front - 2.0 * st.width))[0]
    if upstream.size == 0:
        return out, -1
    i2 = int(upstream[np.argmax(hc[upstream])])
    h2 = float(hc[i2])
    if h2 < VACUUM_THICKNESS:
        return out, -1
    i_s = i2
    while i_s > 0 and hc[i_s] >= 0.5 * h2:
        i_s -= 1
    i1 = i_s
    dx = x[1] - x[0] if len(x) > 1 else 0.0
    drop = dx / FOOT_SCALE
    while i1 > 0 and hc[i1 - 1] < hc[i1] * (1.0 - drop):
        i1 -= 1
    h1 = float(hc[i1])
    out["h2"] = h2
    if i_s == 0 or h1 <= 0.0:
        return out, -1
    u1 = float(sc[i1])
    fr1 = u1 / math.sqrt(_g_normal(scene) * h1)
    h_mid = 0.5 * (h1 + h2)
    k = i1
    while hc[k + 1] < h_mid:
        k += 1
    frac = (h_mid - hc[k]) / (hc[k + 1] - hc[k])
    x_s = float(x[k] + frac * (x[k + 1] - x[k]))
    x_foot = float(x[i1] + 0.5 * dx)
    ssd = (x_front - x_s) / st.width
    out.update(
        h1=h1, u1=u1, Fr1=fr1, h2_theory=h1 * normal_shock_ratio(fr1),
        ssd_over_d=ssd, x_shock=x_s, ssd_mid_over_d=ssd,
        ssd_foot_over_d=(x_front - x_foot) / st.width, x_foot=x_foot,
    )
    return out, i_s


def _g_normal(scene: Scene) -> float:
    return scene.chute.g * math.cos(scene.chute.zeta)


def upstream_window(hc: np.ndarray, sc: np.ndarray, end: int) -> tuple[int, int] | None:
    """(first, last) index of the upstream window on a centre-line profile: the cells around
    the speed maximum of the wet cells before index ``end`` whose speed is within
    ``UPSTREAM_TOLERANCE`` of it (see the module docstring); None when no cell is wet."""
    wet = np.nonzero(hc[:end] >= VACUUM_THICKNESS)[0]
    if wet.size == 0:
        return None
    peak = int(wet[np.argmax(sc[wet])])
    floor = (1.0 - UPSTREAM_TOLERANCE) * sc[peak]
    first = last = peak
    while first > 0 and sc[first - 1] >= floor and hc[first - 1] >= VACUUM_THICKNESS:
        first -= 1
    while last + 1 < end and sc[last + 1] >= floor and hc[last + 1] >= VACUUM_THICKNESS:
        last += 1
    return first, last


def _upstream(hc: np.ndarray, sc: np.ndarray, x: np.ndarray, window: tuple[int, int] | None,
              scene: Scene) -> dict[str, float]:
    if window is None:
        return dict.fromkeys(_UPSTREAM_NAMES, math.nan)
    a, b = window
    dx = x[1] - x[0] if len(x) > 1 else 0.0
    h1 = float(hc[a:b + 1].mean())
    u1 = float(sc[a:b + 1].mean())
    fr1 = u1 / math.sqrt(_g_normal(scene) * h1)
    return {"h1_upstream": h1, "u1_upstream": u1, "Fr1_upstream": fr1,
            "h2_theory_upstream": h1 * normal_shock_ratio(fr1),
            "x_upstream_start": float(x[a] - 0.5 * dx), "x_upstream_end": float(x[b] + 0.5 * dx)}


def _shock(h: np.ndarray, u: np.ndarray, v: np.ndarray, x: np.ndarray, y: np.ndarray,
           scene: Scene, surface: np.ndarray | None) -> dict[str, float]:
    names = _SHOCK_NAMES + _UPSTREAM_NAMES + (SURFACE_DIAGNOSTIC_NAMES if surface is not None else ())
    if not scene.obstacles:
        return dict.fromkeys(names, math.nan)
    yc = stagnation(scene.obstacles[0]).y_line
    hc = _centre_line(h, y, yc)
    sc = np.hypot(_centre_line(u, y, yc), _centre_line(v, y, yc))
    out, i_s = _jump(hc, sc, x, scene)
    window = upstream_window(hc, sc, i_s + 1) if i_s > 0 else None
    out.update(_upstream(hc, sc, x, window, scene))
    if surface is not None:
        zc = _centre_line(surface, y, yc)
        on_surface = _jump(zc, sc, x, scene)[0]
        up = _upstream(zc, sc, x, window, scene)
        out.update(h1_surface=on_surface["h1"], h2_surface=on_surface["h2"],
                   h1_upstream_surface=up["h1_upstream"], Fr1_upstream_surface=up["Fr1_upstream"])
    return out


def vacuum_diagnostics(h: np.ndarray, x: np.ndarray, y: np.ndarray, solid: np.ndarray,
                       scene: Scene, threshold: float = VACUUM_THICKNESS) -> dict[str, float]:
    """``vacuum_area`` (m^2), ``vacuum_length`` (m) and ``vacuum_open`` of one snapshot (see
    the module docstring), the vacuum being the cells thinner than ``threshold`` (m)."""
    if not scene.obstacles:
        return {"vacuum_area": math.nan, "vacuum_length": math.nan, "vacuum_open": math.nan}
    st = stagnation(scene.obstacles[0])
    dx = float(x[1] - x[0]) if len(x) > 1 else scene.chute.length
    dy = float(y[1] - y[0]) if len(y) > 1 else scene.chute.width
    vacuum = (h < threshold) & ~solid
    labels, _ = ndimage.label(vacuum)
    body = obstacle_mask(x, y, scene, only=0)
    X, _ = np.meshgrid(x, y)
    rim = ndimage.binary_dilation(body) & ~body & (X > st.x_mid)
    ids = np.unique(labels[rim & vacuum])
    ids = ids[ids > 0]
    if ids.size == 0:
        return {"vacuum_area": 0.0, "vacuum_length": 0.0, "vacuum_open": 0.0}
    region = np.isin(labels, ids)
    far = float(X[region].max() + 0.5 * dx)
    return {
        "vacuum_area": float(region.sum() * dx * dy),
        "vacuum_length": max(0.0, far - st.x_rear),
        "vacuum_open": float(region[:, -1].any()),
    }


def flow_diagnostics(h: np.ndarray, u: np.ndarray, v: np.ndarray, x: np.ndarray,
                     y: np.ndarray, solid: np.ndarray, scene: Scene,
                     surface: np.ndarray | None = None) -> dict[str, float]:
    """Shock, vacuum and front diagnostics of one snapshot (see the module docstring);
    with ``surface`` (the free-surface height, m, same grid) also ``SURFACE_DIAGNOSTIC_NAMES``."""
    out = _shock(h, u, v, x, y, scene, surface)
    out.update(vacuum_diagnostics(h, x, y, solid, scene))
    wet_cols = np.nonzero((h >= VACUUM_THICKNESS).any(axis=0))[0]
    dx = float(x[1] - x[0]) if len(x) > 1 else scene.chute.length
    out["front_x"] = float(x[wet_cols[-1]] + 0.5 * dx) if wet_cols.size else scene.chute.x_min
    return out
