"""The readings of solvers.diagnostics (shock foot, mid-height, upstream average) on synthetic
profiles with known answers, and the upstream average on a short continuum run."""

import numpy as np
import pytest

from solvers import load_scene, make_solver
from solvers.diagnostics import flow_diagnostics, obstacle_mask

H_IN, SLOPE, X_JUMP, H2 = 0.0112, -0.019, 0.278, 0.084
"""Incoming thickness at the jump (m), its slope dh/dx (the paper scene's, -0.17 % per mm),
the jump's position and the shock height (m): the paper scene's steady shock, 8 mm ahead of
the cylinder's face."""


def captured_shock(dx: float, foot_rise: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre line (x, h) of a jump captured in two cells, the first raised by ``foot_rise``."""
    x = np.arange(0.5 * dx, 0.4, dx)
    h = H_IN + SLOPE * (x - X_JUMP)
    first = int(np.searchsorted(x, X_JUMP))
    h[first] *= 1.0 + foot_rise
    h[first + 1:] = H2
    return x, h


@pytest.mark.parametrize("dx_mm", [4.0, 2.0, 1.0, 0.5, 0.25])
@pytest.mark.parametrize("foot_rise", [0.0, 0.05, 0.3])
def test_shock_foot_is_read_at_the_incoming_flow_on_every_grid(dx_mm, foot_rise):
    scene = load_scene("paper-2022")
    x, h = captured_shock(dx_mm * 1e-3, foot_rise)
    y = np.array([scene.obstacles[0].center[1]])
    fields = h[None, :], np.full((1, x.size), 1.5), np.zeros((1, x.size))
    d = flow_diagnostics(*fields, x, y, obstacle_mask(x, y, scene), scene)
    # read on the incoming flow within a cell of the jump, whatever the grid
    assert abs(d["h1"] - H_IN) <= -SLOPE * dx_mm * 1e-3 + 1e-12
    assert d["h2"] == pytest.approx(H2)
    assert d["u1"] == pytest.approx(1.5)
    assert x[0] < d["x_shock"] < scene.obstacles[0].center[0] - scene.obstacles[0].radius


def centre_line_diagnostics(scene, x, h, speed, surface=None):
    """flow_diagnostics of one centre-line profile (a single row at the cylinder's y)."""
    y = np.array([scene.obstacles[0].center[1]])
    row = (h[None, :], speed[None, :], np.zeros((1, x.size)))
    extra = {} if surface is None else {"surface": surface[None, :]}
    return flow_diagnostics(*row, x, y, obstacle_mask(x, y, scene), scene, **extra)


@pytest.mark.parametrize("dx_mm", [2.0, 1.0, 0.5])
def test_upstream_average_of_a_jump_behind_a_uniform_plateau(dx_mm):
    """A uniform incoming stream (the experiment's h1 and u1) ahead of a two-cell jump: the
    upstream window is the whole plateau and its averages are the plateau's state."""
    scene = load_scene("paper-2022")
    dx = dx_mm * 1e-3
    x = np.arange(scene.chute.x_min + 0.5 * dx, 0.4, dx)
    h1, u1, q = 0.0119, 1.53, 0.0119 * 1.53
    jump = x >= X_JUMP
    h = np.where(jump, H2, h1)
    d = centre_line_diagnostics(scene, x, h, q / h)
    assert d["h1_upstream"] == pytest.approx(h1, rel=1e-12)
    assert d["u1_upstream"] == pytest.approx(u1, rel=1e-12)
    assert d["Fr1_upstream"] == pytest.approx(5.11, abs=0.01)  # Table II's experiment column
    assert d["x_upstream_start"] == pytest.approx(scene.chute.x_min, abs=1e-12)
    assert d["x_upstream_end"] == pytest.approx(X_JUMP, abs=dx)
    assert (d["h1"], d["u1"]) == pytest.approx((h1, u1), rel=1e-12)  # the foot reads the same state


def test_upstream_window_on_an_accelerating_stream_is_the_two_percent_band():
    """The stream thins downslope at the paper scene's rate with h u = q: the window is the
    band ahead of the jump where u is within 2 % of its value at the foot, i.e. where h is
    within 2 % (1 / 0.98 - 1) of the foot's thickness."""
    scene = load_scene("paper-2022")
    dx = 0.5e-3
    x, h = captured_shock(dx, 0.0)
    q = H_IN * 1.55
    d = centre_line_diagnostics(scene, x, h, q / h)
    h_foot = d["h1"]
    band = h_foot * (1.0 / 0.98 - 1.0) / -SLOPE
    assert d["x_upstream_end"] == pytest.approx(d["x_foot"], abs=1e-12)
    assert d["x_upstream_end"] - d["x_upstream_start"] == pytest.approx(band, abs=dx)
    # the mean of a linear profile over the band: its value at the band's middle
    assert d["h1_upstream"] == pytest.approx(h_foot - SLOPE * 0.5 * band, abs=-SLOPE * dx)
    assert d["h1_upstream"] * d["u1_upstream"] == pytest.approx(q, rel=2e-4)


@pytest.mark.parametrize("dx_mm", [2.0, 1.0, 0.5])
def test_foot_and_mid_height_standoff_of_a_ramp(dx_mm):
    """A jump rising linearly from h1 at x_a to h2 at x_b: the foot reading is x_a, the
    mid-height reading (x_a + x_b) / 2, and ssd_over_d is the mid-height one."""
    scene = load_scene("paper-2022")
    ob = scene.obstacles[0]
    x_face = ob.center[0] - ob.radius
    dx = dx_mm * 1e-3
    x = np.arange(scene.chute.x_min + 0.5 * dx, 0.4, dx)
    x_a, x_b, h1 = 0.2701, 0.2803, 0.0119
    h = np.interp(x, [x_a, x_b], [h1, H2])
    d = centre_line_diagnostics(scene, x, h, np.full(x.size, 1.5))
    assert d["x_foot"] == pytest.approx(x_a, abs=dx)
    assert d["ssd_foot_over_d"] == pytest.approx((x_face - x_a) / ob.diameter, abs=dx / ob.diameter)
    assert d["x_shock"] == pytest.approx(0.5 * (x_a + x_b), abs=1e-9)
    assert d["ssd_mid_over_d"] == d["ssd_over_d"]
    assert d["ssd_mid_over_d"] == pytest.approx((x_face - 0.5 * (x_a + x_b)) / ob.diameter, abs=1e-7)
    assert d["ssd_foot_over_d"] - d["ssd_mid_over_d"] == pytest.approx(
        0.5 * (x_b - x_a) / ob.diameter, abs=dx / ob.diameter)


U_PEAK, X_INFLUENCE, Q_IN, PHI = 1.40, 0.200, 0.015 * 1.1521, 0.45
"""The DEM-like diffuse jump: the incoming stream's peak speed (m/s) where the upstream
influence begins (m), its flux h u (m^2/s, the inlet's) and a dense solid fraction."""


def diffuse_jump(dx: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, h, u) of a stream accelerating at 5 m/s per m to U_PEAK at X_INFLUENCE and slowed
    from there to a fifth of it at the cylinder's face (u = U_PEAK (1 - 0.8 s^2), s running
    from 0 to 1), at constant flux: h rises from 12 to 62 mm over 86 mm."""
    x = np.arange(0.15 + 0.5 * dx, 0.4, dx)
    s = np.clip((x - X_INFLUENCE) / (0.286 - X_INFLUENCE), 0.0, 1.0)
    u = np.where(x < X_INFLUENCE, U_PEAK - 5.0 * (X_INFLUENCE - x), U_PEAK * (1.0 - 0.8 * s**2))
    return x, Q_IN / u, u


@pytest.mark.parametrize("dx_mm", [2.0, 1.0])
def test_diffuse_jump_foot_lies_in_the_upstream_influence_but_the_upstream_average_does_not(dx_mm):
    scene = load_scene("paper-2022")
    dx = dx_mm * 1e-3
    x, h, u = diffuse_jump(dx)
    d = centre_line_diagnostics(scene, x, h, u, surface=h / PHI)
    h_peak = Q_IN / U_PEAK
    # the foot rule reads well inside the influence zone: slowed by a sixth and thickened
    assert d["x_foot"] > X_INFLUENCE + 0.03
    assert d["u1"] < 0.85 * U_PEAK and d["h1"] > 1.15 * h_peak
    # the upstream window brackets the start of the influence within the 2 % band
    # (analytically 194.4 to 213.6 mm) and its averages are the undisturbed stream's
    assert 0.193 <= d["x_upstream_start"] <= 0.196 and 0.212 <= d["x_upstream_end"] <= 0.215
    assert d["x_upstream_end"] < d["x_foot"]
    assert d["u1_upstream"] == pytest.approx(U_PEAK, rel=0.01)
    assert d["h1_upstream"] == pytest.approx(h_peak, rel=0.01)
    assert d["h1_upstream"] * d["u1_upstream"] == pytest.approx(Q_IN, rel=0.005)
    assert d["h1"] * d["u1"] == pytest.approx(Q_IN, rel=1e-12)
    # on the free surface (h / phi) the jump and the window are the same cells
    assert d["h1_surface"] == pytest.approx(d["h1"] / PHI, rel=1e-12)
    assert d["h2_surface"] == pytest.approx(d["h2"] / PHI, rel=1e-12)
    assert d["h1_upstream_surface"] == pytest.approx(d["h1_upstream"] / PHI, rel=1e-12)
    assert d["Fr1_upstream_surface"] == pytest.approx(d["Fr1_upstream"] * PHI**0.5, rel=1e-12)


def test_no_obstacle_gives_nan_for_every_shock_reading():
    scene = load_scene("paper-2022-no-obstacle")
    x = np.arange(0.1505, 0.48, 1e-3)
    y = np.array([0.1])
    h = np.full((1, x.size), 0.012)
    d = flow_diagnostics(h, np.full_like(h, 1.5), np.zeros_like(h), x, y, np.zeros(h.shape, bool),
                         scene, surface=h / PHI)
    for name in ("h1", "h1_upstream", "u1_upstream", "ssd_foot_over_d", "x_upstream_end",
                 "h1_surface", "h1_upstream_surface"):
        assert np.isnan(d[name]), name


def test_continuum_run_upstream_average_is_the_obstacle_free_stream():
    """A short continuum paper run (dx = 2 mm, 0.5 s): the centre line ahead of the captured
    jump is the steady 1D stream of Eq. (14), so the upstream window's averages are the
    cubic's, and the continuum's sharp jump puts the foot reading beside them."""
    from continuum.test_analytic import steady_1d_velocity  # tests/continuum, on the test path

    scene = load_scene("paper-2022")
    solver = make_solver("continuum", scene, {"dx": 2e-3})
    solver.step(0.5)
    d = solver.diagnostics()
    x0, x1 = d["x_upstream_start"], d["x_upstream_end"]
    assert scene.chute.x_min < x0 < x1 <= d["x_foot"] + 1e-12 < d["x_shock"]
    xs = solver.grid.x[(solver.grid.x > x0) & (solver.grid.x < x1)]
    exact = steady_1d_velocity(xs, scene, 18.0)
    q0 = scene.inlet.h0 * scene.inlet.u0
    assert d["u1_upstream"] == pytest.approx(exact.mean(), rel=1e-3)
    assert d["h1_upstream"] == pytest.approx(np.mean(q0 / exact), rel=1e-3)
    assert d["u1_upstream"] == pytest.approx(d["u1"], rel=0.02)
    assert d["ssd_foot_over_d"] > d["ssd_mid_over_d"] == d["ssd_over_d"] > 0.0
