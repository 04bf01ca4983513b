"""The shock-foot reading of solvers.diagnostics on synthetic captured shocks."""

import numpy as np
import pytest

from solvers import load_scene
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
