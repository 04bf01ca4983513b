"""solvers.bounds: reachable speed and thickness, by hand and against a continuum run."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from solvers import CoulombFriction, MuIbFriction, PouliquenFriction, make_solver, preset
from solvers.bounds import BOUND_MARGIN, least_friction, speed_bound, thickness_bound

sys.path.insert(0, str(Path(__file__).parent / "envs"))
from env_cases import SOLVER_CONFIGS, tiny_scene  # noqa: E402

G_N = 9.8 * math.cos(math.radians(40.0))
G_S = 9.8 * math.sin(math.radians(40.0))


def test_least_friction_of_each_law():
    assert least_friction(CoulombFriction(delta_deg=18.0)) == pytest.approx(math.tan(math.radians(18)))
    assert least_friction(MuIbFriction(mu1=0.39, mu2=0.1)) == pytest.approx(0.1)
    assert least_friction(PouliquenFriction()) == pytest.approx(math.tan(math.radians(21.0)))


def test_paper_bounds_by_hand():
    """u0 + 2 c0, accelerated over 0.33 m at g (sin - tan 18 cos); a normal shock on it."""
    paper = preset("paper-2022")
    c0 = math.sqrt(G_N * 0.015)
    start = 1.1521 + 2 * c0
    u1 = math.sqrt(start**2 + 2 * (G_S - math.tan(math.radians(18)) * G_N) * 0.33)
    assert speed_bound(paper) == pytest.approx(BOUND_MARGIN * u1)
    q = 0.015 * (1.1521 + 8 / 27 * c0)
    h1 = q / u1
    fr = u1 / math.sqrt(G_N * h1)
    h2 = h1 * (math.sqrt(1 + 8 * fr**2) - 1) / 2
    assert thickness_bound(paper) == pytest.approx(BOUND_MARGIN * (h2 + (q / h2) ** 2 / (2 * G_N)))
    assert 0.08 < thickness_bound(paper) < 0.2, "a bow shock several inlet depths high"


def test_friction_above_the_slope_adds_no_speed():
    scene = preset("paper-2022").model_copy(update={"friction": CoulombFriction(delta_deg=45.0)})
    assert speed_bound(scene) == pytest.approx(BOUND_MARGIN * (1.1521 + 2 * math.sqrt(G_N * 0.015)))


def test_the_thickest_source_bounds_the_thickness():
    paper = preset("paper-2022")
    deep = paper.model_validate({**paper.model_dump(), "initial": [{"x_range": [0.15, 0.2], "h": 0.5}]})
    assert thickness_bound(deep) >= BOUND_MARGIN * 0.5
    assert speed_bound(deep) > speed_bound(paper), "a collapsing 0.5 m layer is the fastest source"


def test_a_continuum_run_stays_inside_and_fills_the_bounds():
    """Tiny chute, inlet always on: the flow stays inside both bounds and fills a fair share.

    Measured: 29 % of the thickness bound (the 4 mm observation cells smooth the bow shock
    of the 10 mm cylinder) and 68 % of the speed bound; paper-2022 on its 2 mm grid with
    the default continuum reaches 63 % and 76 %.
    """
    scene = tiny_scene()
    solver = make_solver("continuum", scene, SOLVER_CONFIGS["continuum"])
    h_max = speed = 0.0
    while solver.t < scene.t_end - 1e-9:
        obs = solver.step(0.01)
        h_max = max(h_max, float(obs.h.max()))
        speed = max(speed, float(np.abs(obs.u).max()), float(np.abs(obs.v).max()), obs.V_pa)
    assert 0.25 * thickness_bound(scene) < h_max < thickness_bound(scene)
    assert 0.5 * speed_bound(scene) < speed < speed_bound(scene)
