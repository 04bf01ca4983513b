"""Slip walls inclined to the grid, with exact solutions: an oblique hydraulic jump at a wedge
and a uniform flow along an inclined wall (used by ``test_inclined_walls.py`` and
``benchmarks/obstacle_convergence.py``).

A horizontal bed without friction (inclination 0, delta 0: no source terms), so the
shallow-water equations hold exactly. The inclined wall is the edge of a cylinder of radius
``R_WALL`` (the geometry code knows circles): over the 0.16 m domain its direction turns by
0.16 / R_WALL = 1.6e-4 rad, its position departs from the tangent line by at most
0.16^2 / (2 R_WALL) = 0.013 mm.

Wedge: a supercritical stream (h1, Froude F1, along x) over the south edge meets a wall that
turns by ``THETA`` at x = ``X_CORNER``; the exact steady solution is the weak oblique jump
from the corner at angle beta, with h2 / h1 = (sqrt(1 + 8 F1^2 sin^2 beta) - 1) / 2 (the
normal jump of the normal Froude number) and tan beta / tan(beta - theta) = h2 / h1 (mass
and tangential momentum across the jump).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from solvers import Scene
from solvers.scene import TRUSTED

G = 9.8
H1 = 0.01
"""Upstream thickness, m."""
F1 = 4.0
"""Upstream Froude number."""
U1 = F1 * math.sqrt(G * H1)
THETA = math.radians(15.0)
"""Wedge (wall) angle to the grid's x axis, rad."""
X_CORNER, LENGTH, WIDTH = 0.02, 0.14, 0.10
"""Corner position, length past it and width of the domain, m."""
R_WALL = 1000.0
"""Radius of the cylinder whose edge is the straight wall, m."""
SAMPLE = (0.04, 0.12)
"""Distances from the corner (m) over which the jump region is sampled."""


def oblique_jump(f1: float, theta: float) -> tuple[float, float]:
    """(weak jump angle beta, rad; depth ratio h2 / h1) for Froude number f1 and wall angle theta."""
    def ratio(beta: float) -> float:
        fn = f1 * math.sin(beta)
        return 0.5 * (math.sqrt(1.0 + 8.0 * fn * fn) - 1.0)

    def mismatch(beta: float) -> float:
        return math.tan(beta) / math.tan(beta - theta) - ratio(beta)

    grid = np.linspace(theta + 1e-4, math.radians(89.0), 4000)
    k = next(k for k in range(len(grid) - 1) if mismatch(grid[k]) > 0.0 >= mismatch(grid[k + 1]))
    beta = brentq(mismatch, grid[k], grid[k + 1], xtol=1e-14)
    return beta, ratio(beta)


BETA, RATIO = oblique_jump(F1, THETA)
H2 = RATIO * H1


def _scene(wall_through: tuple[float, float], inlet: dict, dx: float) -> Scene:
    """A horizontal frictionless bed, open sides, filled with the inlet's state, and a wall
    through ``wall_through`` at angle THETA (fluid above it)."""
    x0, y0 = wall_through
    centre = (x0 + R_WALL * math.sin(THETA), y0 - R_WALL * math.cos(THETA))
    length = X_CORNER + LENGTH
    data = {
        "name": "inclined-wall",
        "chute": {"inclination_deg": 0.0, "g": G, "x_min": 0.0, "x_max": length, "y_min": 0.0,
                  "y_max": WIDTH, "lateral": "open"},
        "friction": {"law": "coulomb", "delta_deg": 0.0},
        "inlet": inlet,
        "obstacles": [{"center": centre, "diameter": 2.0 * R_WALL}],
        "initial": [{"x_range": (0.0, length), "y_range": (0.0, WIDTH), "h": inlet["h0"],
                     "u": inlet["u0"], "v": inlet["v0"]}],
        "t_end": 1.0, "output_interval": 0.1, "obs_dx": dx,
    }
    # the wall's cylinder lies mostly outside the chute: past the containment checks
    return Scene.model_validate(data, context=TRUSTED)


def wedge_scene(dx: float) -> Scene:
    """The stream h1, u1 along x, the wall turning by THETA at (X_CORNER, 0)."""
    return _scene((X_CORNER, 0.0), {"h0": H1, "u0": U1, "v0": 0.0}, dx)


def parallel_scene(dx: float) -> Scene:
    """The stream h1, speed u1 along a wall at THETA through the domain's corner (0, 0)."""
    return _scene((0.0, 0.0), {"h0": H1, "u0": U1 * math.cos(THETA), "v0": U1 * math.sin(THETA)}, dx)


def settle_time() -> float:
    """Three passes of the stream through the domain, s."""
    return 3.0 * (X_CORNER + LENGTH) / U1


def wedge_errors(h: np.ndarray, x: np.ndarray, y: np.ndarray, solid: np.ndarray) -> dict[str, float]:
    """Errors of a wedge solution (cell-centred h (ny, nx), m, on axes x, y) against the exact jump:
    ``h2`` and ``h_wall``: mean thickness over h2 minus 1, between the middle half of the
    wedge-jump sector and in the sector's tenth along the wall, at SAMPLE distances; ``beta_deg``:
    the jump angle (a line fitted through the crossings of (h1 + h2) / 2, scanning each column
    down from the far edge) minus beta, degrees; ``l1``: mean |h - exact| / h1 over the fluid
    cells."""
    X, Y = np.meshgrid(x, y)
    r = np.hypot(X - X_CORNER, Y)
    angle = np.arctan2(Y, X - X_CORNER)
    near = (r > SAMPLE[0]) & (r < SAMPLE[1]) & ~solid
    span = BETA - THETA
    middle = near & (angle > THETA + 0.25 * span) & (angle < THETA + 0.75 * span)
    wall = near & (angle > THETA) & (angle < THETA + 0.1 * span)
    mid = 0.5 * (H1 + H2)
    xs, ys = [], []
    for i in np.nonzero((x - X_CORNER >= SAMPLE[0]) & (x - X_CORNER <= SAMPLE[1]))[0]:
        col = h[:, i]
        k = len(col) - 1
        while k > 0 and col[k] < mid:
            k -= 1
        if 0 < k < len(col) - 1 and col[k] > col[k + 1]:
            xs.append(x[i] - X_CORNER)
            ys.append(y[k] + (col[k] - mid) / (col[k] - col[k + 1]) * (y[k + 1] - y[k]))
    beta = math.atan(np.polyfit(xs, ys, 1)[0]) if len(xs) >= 2 else math.nan
    exact = np.where(angle < BETA, H2, H1)
    return {"h2": float(h[middle].mean() / H2 - 1.0), "h_wall": float(h[wall].mean() / H2 - 1.0),
            "beta_deg": math.degrees(beta - BETA),
            "l1": float(np.abs(h - exact)[~solid].mean() / H1)}


def parallel_errors(h: np.ndarray, u: np.ndarray, v: np.ndarray, solid: np.ndarray) -> dict[str, float]:
    """Largest |h - h1| / h1 (``h``) and |velocity - exact| / u1 (``velocity``), and the mean
    |h - h1| / h1 (``l1``), over the fluid cells of a parallel-flow solution."""
    fluid = ~solid
    du = np.hypot(u - U1 * math.cos(THETA), v - U1 * math.sin(THETA))
    dh = np.abs(h[fluid] / H1 - 1.0)
    return {"h": float(dh.max()), "velocity": float(du[fluid].max() / U1), "l1": float(dh.mean())}
