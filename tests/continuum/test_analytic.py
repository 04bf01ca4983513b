"""The continuum solver against analytic solutions: Eq. (14), Ritter's dam break, Eq. (19)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import Chute, CoulombFriction, Inlet, MaterialBlock, Scene, make_solver, preset


def steady_1d_velocity(x, scene: Scene, delta_deg: float) -> np.ndarray:
    """Supercritical root of the paper's cubic, Eq. (14)."""
    c, inlet = scene.chute, scene.inlet
    s1 = math.sin(c.zeta) - math.tan(math.radians(delta_deg)) * math.cos(c.zeta)
    gh = 2 * c.g * inlet.h0 * math.cos(c.zeta)
    roots = [np.roots([1.0, 0.0, -(2 * c.g * s1 * (xi - c.x_min) + inlet.u0**2 + gh),
                       gh * inlet.u0]) for xi in x]
    return np.array([r.real.max() for r in roots])


def test_steady_1d_flow_matches_cubic_and_converges(scheme):
    scene = preset("paper-2022-no-obstacle")
    errors = []
    for dx in (4e-3, 2e-3, 1e-3):
        solver = make_solver("continuum", scene, {"scheme": scheme, "dx": dx})
        assert solver.describe()["mode"] == "1d"
        solver.step(0.8)
        h, m = (a[solver.grid.interior][0] for a in solver._ws.U[:2])
        x = solver.grid.x
        sel = (x >= 0.2) & (x <= 0.45)
        exact = steady_1d_velocity(x[sel], scene, 18.0)
        errors.append(np.max(np.abs(m[sel] / h[sel] - exact) / exact))
    assert errors[-1] < 2e-3
    assert errors[0] > errors[1] > errors[2]
    order = math.log2(errors[1] / errors[2])
    assert order > 1.5, f"observed order {order:.2f} (errors {errors})"


def _dam_break_scene(x0: float, h_left: float) -> Scene:
    return Scene(
        name="ritter",
        chute=Chute(inclination_deg=0.0, x_min=0.0, x_max=1.0, y_min=0.0, y_max=0.02),
        inlet=Inlet(on_at_start=False),
        friction=CoulombFriction(delta_deg=0.0),
        initial=[MaterialBlock(x_range=(0.0, x0), h=h_left)],
        t_end=0.1, output_interval=0.1, obs_dx=0.01,
    )


def ritter_thickness(x, t, x0, h_left, g):
    c0 = math.sqrt(g * h_left)
    xi = (np.asarray(x) - x0) / t
    h = (2 * c0 - xi) ** 2 / (9 * g)
    return np.where(xi < -c0, h_left, np.where(xi > 2 * c0, 0.0, h))


def test_ritter_dry_bed_dam_break_converges(scheme):
    x0, h_left, t = 0.4, 0.02, 0.1
    scene = _dam_break_scene(x0, h_left)
    errors, fronts = [], []
    for dx in (4e-3, 2e-3, 1e-3):
        solver = make_solver("continuum", scene, {"scheme": scheme, "dx": dx})
        solver.step(t)
        h = solver._ws.U[0][solver.grid.interior][0]
        x = solver.grid.x
        exact = ritter_thickness(x, t, x0, h_left, scene.chute.g)
        errors.append(np.abs(h - exact).sum() / exact.sum())
        print(f"Ritter dx={dx * 1e3:g} mm: L1 error of h {errors[-1]:.4%}")
        fronts.append(x[h > 1e-4].max())
    assert errors[-1] < 0.02, errors
    assert errors[0] > errors[1] > errors[2]
    # where the exact profile thins to 0.1 mm: 2 c0 - xi = sqrt(9 g h)
    g, c0 = scene.chute.g, math.sqrt(scene.chute.g * h_left)
    exact_front = x0 + (2 * c0 - math.sqrt(9 * g * 1e-4)) * t
    # a wet/dry front converges at first order: the 0.1 mm contour lags by a few cells
    gaps = [abs(exact_front - f) for f in fronts]
    assert gaps[0] > gaps[1] > gaps[2], gaps
    assert gaps[-1] < 0.1 * (exact_front - x0), gaps


@pytest.mark.parametrize("fr1", [2.0, 5.48])
def test_stationary_normal_shock_stays_and_keeps_jump(fr1, scheme):
    g, h1 = 9.8, 0.0104
    u1 = fr1 * math.sqrt(g * h1)
    ratio = 0.5 * (math.sqrt(1 + 8 * fr1**2) - 1)
    h2, x_s = h1 * ratio, 0.3
    u2 = h1 * u1 / h2
    scene = Scene(
        name="normal-shock",
        chute=Chute(inclination_deg=0.0, x_min=0.15, x_max=0.45, y_min=0.0, y_max=0.02),
        inlet=Inlet(h0=h1, u0=u1),
        friction=CoulombFriction(delta_deg=0.0),
        initial=[MaterialBlock(x_range=(0.15, x_s), h=h1, u=u1),
                 MaterialBlock(x_range=(x_s, 0.45), h=h2, u=u2)],
        t_end=0.5, output_interval=0.5, obs_dx=0.01,
    )
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 1e-3})
    solver.step(0.5)
    h = solver._ws.U[0][solver.grid.interior][0]
    x = solver.grid.x
    up, down = h[x < x_s - 0.02], h[x > x_s + 0.02]
    assert np.allclose(up, h1, rtol=1e-3)
    assert abs(down.mean() / up.mean() - ratio) / ratio < 0.01
    crossing = x[np.argmax(h > 0.5 * (h1 + h2))]
    assert abs(crossing - x_s) < 3e-3
