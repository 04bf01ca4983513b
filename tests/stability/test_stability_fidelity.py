"""Fidelity chosen by the scene (issue 6): ``fidelity="auto"`` solves a 1D row for
uniform obstacle-free scenes, the half domain for mirror-symmetric ones and the whole
grid otherwise, says why in ``describe()``, and changes no diagnostic against
``fidelity="full"`` beyond round-off (the issue allows 1 %)."""

from __future__ import annotations

import math

import pytest

from solvers import Chute, Obstacle, Scene, make_solver
from solvers.continuum.config import SCHEME_CFL

CHUTE = Chute(x_min=0.150, x_max=0.270, y_min=0.0, y_max=0.060)
COMPARED = ("h1", "u1", "Fr1", "h2", "ssd_over_d", "vacuum_area", "vacuum_length", "front_x",
            "V_pa", "mass", "mass_in", "mass_out")


@pytest.fixture(params=list(SCHEME_CFL))
def scheme(request) -> str:
    """The continuum scheme under test."""
    return request.param


def scene_with(obstacles: list[Obstacle]) -> Scene:
    return Scene(chute=CHUTE, obstacles=obstacles, t_end=0.2, obs_dx=0.004)


CASES = {
    "1d": scene_with([]),
    "half": scene_with([Obstacle(center=(0.210, 0.030), diameter=0.014)]),
    "full": scene_with([Obstacle(center=(0.210, 0.020), diameter=0.014)]),
}


@pytest.mark.parametrize("mode", list(CASES))
def test_auto_fidelity_picks_the_reduction_and_keeps_the_diagnostics(mode, scheme):
    scene = CASES[mode]
    auto = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3})
    full = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3, "fidelity": "full"})
    described = auto.describe()
    assert described["mode"] == mode and described["reductions"]
    assert full.describe()["mode"] == "full"
    auto.step(0.15)
    full.step(0.15)
    a, f = auto.diagnostics(), full.diagnostics()
    for key in COMPARED:
        if math.isnan(f[key]):
            assert math.isnan(a[key]), key
        else:
            assert a[key] == pytest.approx(f[key], rel=1e-6, abs=1e-9), key
    assert auto.cell_updates < full.cell_updates
