"""A supercritical stream split by a polygon wedge, with the exact oblique-shock relations
(used by ``test_polygon_obstacles.py`` and ``benchmarks/oblique_shock.py``).

A horizontal frictionless bed (inclination 0, delta 0: no source terms, the shallow-water
equations hold exactly), filled with and fed by a uniform stream of thickness ``H1`` and
Froude number F along x. A symmetric triangular wedge (``Polygon.wedge``) of half-angle
theta and length ``LENGTH`` points upstream with its apex on the centre line at
``X_APEX``. Each face turns the stream by theta: below theta_max(F) the exact steady
solution is the weak oblique jump attached to the apex at angle beta (from x), with

    h2 / h1 = (sqrt(1 + 8 F^2 sin^2 beta) - 1) / 2        (the normal jump, Eq. 19, in F sin beta)
    tan beta / tan(beta - theta) = h2 / h1               (mass and tangential momentum),

and above it no attached jump exists: the jump stands detached ahead of the apex. The
largest deflection theta_max(F) is the maximum over beta in (asin(1/F), pi/2) of
theta(beta) = beta - atan(tan beta / R(beta)) (docs/obstacles.md derives it).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from solvers import Scene
from solvers.scene import Polygon

G = 9.8
H1 = 0.01
"""Upstream thickness, m."""
X_APEX, LENGTH, TAIL = 0.02, 0.08, 0.01
"""Apex position, wedge length and the stretch past its base, m."""
HALF_WIDTH = 0.08
"""Distance from the centre line to each side, m."""
SAMPLE = (0.3, 0.9)
"""Fractions of the wedge length (distance from the apex along x) where the jump is measured."""


def depth_ratio(f: float, beta: float) -> float:
    """h2 / h1 across a jump at angle beta (rad) to a stream of Froude number f."""
    fn = f * math.sin(beta)
    return 0.5 * (math.sqrt(1.0 + 8.0 * fn * fn) - 1.0)


def deflection(f: float, beta: float) -> float:
    """Wall angle theta (rad) that a jump at angle beta (rad) turns the stream by."""
    return beta - math.atan(math.tan(beta) / depth_ratio(f, beta))


def max_deflection(f: float) -> tuple[float, float]:
    """(theta_max, the jump angle beta there), rad: the largest turn an attached jump makes."""
    lo = math.asin(1.0 / f)
    best = minimize_scalar(lambda b: -deflection(f, b), bounds=(lo, 0.5 * math.pi - 1e-9),
                           method="bounded", options={"xatol": 1e-12})
    return -best.fun, best.x


def weak_jump(f: float, theta: float) -> tuple[float, float]:
    """(beta, rad; h2 / h1) of the weak attached jump turning a stream of Froude number f by theta."""
    theta_max, beta_max = max_deflection(f)
    if theta > theta_max:
        raise ValueError(f"theta {math.degrees(theta):.3f} deg exceeds theta_max "
                         f"{math.degrees(theta_max):.3f} deg at F = {f}: no attached jump")
    beta = brentq(lambda b: deflection(f, b) - theta, math.asin(1.0 / f) + 1e-12, beta_max, xtol=1e-14)
    return beta, depth_ratio(f, beta)


def wedge_scene(f: float, theta_deg: float, dx: float) -> Scene:
    """The stream of Froude number f, the wedge of half-angle theta_deg (degrees), observed at dx (m)."""
    u1 = f * math.sqrt(G * H1)
    length = X_APEX + LENGTH + TAIL
    wedge = Polygon.wedge((X_APEX, HALF_WIDTH), theta_deg, LENGTH)
    return Scene.model_validate({
        "name": f"wedge-F{f:g}-theta{theta_deg:g}",
        "chute": {"inclination_deg": 0.0, "g": G, "x_min": 0.0, "x_max": length, "y_min": 0.0,
                  "y_max": 2.0 * HALF_WIDTH, "lateral": "open"},
        "friction": {"law": "coulomb", "delta_deg": 0.0},
        "inlet": {"h0": H1, "u0": u1},
        "obstacles": [wedge.model_dump()],
        "initial": [{"x_range": (0.0, length), "h": H1, "u": u1}],
        "t_end": 1.0, "output_interval": 0.1, "obs_dx": dx,
    })


def settle_time(f: float, passes: float = 4.0) -> float:
    """``passes`` transits of the stream through the domain, s."""
    return passes * (X_APEX + LENGTH + TAIL) / (f * math.sqrt(G * H1))


def measure_jump(h: np.ndarray, x: np.ndarray, y: np.ndarray, solid: np.ndarray, theta: float) -> dict[str, float]:
    """The attached jump below the wedge in a solution h (ny, nx), m, on cell centres x, y:
    ``ratio``: the mean h / H1 over the middle half of the sector between the wall and the
    jump, at SAMPLE distances (using the measured jump angle); ``beta_deg``: the jump's angle,
    degrees (a line fitted through the crossings of (h1 + h2) / 2, scanning each column from
    the side y = 0 towards the wedge). NaN where no jump is found."""
    xs, ys = [], []
    cols = np.nonzero((x - X_APEX >= SAMPLE[0] * LENGTH) & (x - X_APEX <= SAMPLE[1] * LENGTH))[0]
    X, Y = np.meshgrid(x - X_APEX, HALF_WIDTH - y)
    angle = np.arctan2(Y, X)
    near = (X > SAMPLE[0] * LENGTH) & (X < SAMPLE[1] * LENGTH) & ~solid & (Y > 0)
    # a first estimate of h2: the thickness next to the wall
    wall = near & (angle > theta) & (angle < theta + math.radians(2.0))
    if not wall.any():
        return {"ratio": math.nan, "beta_deg": math.nan}
    h2 = float(h[wall].mean())
    mid = 0.5 * (H1 + h2)
    for i in cols:
        col = h[:, i]
        k = 0
        while k < len(col) - 1 and col[k] < mid and not solid[k, i]:
            k += 1
        if 0 < k < len(col) - 1 and not solid[k, i] and col[k - 1] < mid <= col[k]:
            xs.append(x[i] - X_APEX)
            yk = HALF_WIDTH - y[k]
            ys.append(yk + (col[k] - mid) / (col[k] - col[k - 1]) * (y[k] - y[k - 1]))
    if len(xs) < 2:
        return {"ratio": math.nan, "beta_deg": math.nan}
    beta = math.atan(np.polyfit(xs, ys, 1)[0])
    span = beta - theta
    middle = near & (angle > theta + 0.25 * span) & (angle < theta + 0.75 * span)
    return {"ratio": float(h[middle].mean() / H1), "beta_deg": math.degrees(beta)}


def standoff(h: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """Distance (m) from the apex upstream to the jump on the centre line: the most
    upstream cell centre of the row next to the centre line whose thickness exceeds
    1.5 H1 (0 when none does ahead of the apex)."""
    j = int(np.argmin(np.abs(y - HALF_WIDTH + 0.5 * (y[1] - y[0]))))
    ahead = np.nonzero((x < X_APEX) & (h[j] > 1.5 * H1))[0]
    return float(X_APEX - x[ahead[0]]) if len(ahead) else 0.0
