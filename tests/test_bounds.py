"""solvers.bounds: reachable speed and thickness, by hand and against a continuum run."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from solvers import CoulombFriction, MuIbFriction, PouliquenFriction, make_solver, preset
from solvers.bounds import (
    BOUND_MARGIN,
    earth_pressure_coefficients,
    jump_ratio,
    least_friction,
    speed_bound,
    thickness_bound,
)
from solvers.diagnostics import normal_shock_ratio
from solvers.scene import SavageHutterPressure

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


def savage_hutter(scene, internal_deg: float = 26.0):
    """``scene`` with Savage-Hutter's earth pressure on its Coulomb law."""
    law = CoulombFriction(delta_deg=scene.friction.delta_deg,
                          earth_pressure=SavageHutterPressure(internal_deg=internal_deg))
    return scene.model_copy(update={"friction": law})


def by_hand_k(phi_deg: float, delta_deg: float) -> tuple[float, float]:
    """Savage-Hutter's K_x = 2 (1 -+ sqrt(1 - cos^2 phi / cos^2 delta)) / cos^2 phi - 1."""
    c2 = math.cos(math.radians(phi_deg)) ** 2
    root = math.sqrt(1 - c2 / math.cos(math.radians(delta_deg)) ** 2)
    return 2 * (1 - root) / c2 - 1, 2 * (1 + root) / c2 - 1


def test_hydrostatic_pressure_is_k_one_and_savage_hutter_gives_its_coefficients():
    assert earth_pressure_coefficients(preset("paper-2022")) == (1.0, 1.0)
    k_act, k_pass = earth_pressure_coefficients(savage_hutter(preset("paper-2022")))
    assert (k_act, k_pass) == pytest.approx(by_hand_k(26.0, 18.0), rel=1e-12)
    assert (k_act, k_pass) == pytest.approx((0.6664, 2.2852), abs=1e-4)  # docs/continuum.md's table


def test_jump_ratio_is_eq_19_for_one_k_and_conserves_mass_and_momentum_across_two():
    for fr in (1.5, 2.0, 5.11):
        assert jump_ratio(fr**2) == normal_shock_ratio(fr)
        k = 1.476  # delta = phi = 26 deg
        assert jump_ratio(fr**2, k, k) == pytest.approx((math.sqrt(1 + 8 * fr**2 / k) - 1) / 2, rel=1e-14)
    # h1 = 1, g_n = 1: u1 = Fr1; mass h1 u1 = h2 u2, momentum h u^2 + K h^2 / 2 on each side's K
    for fr, k1, k2 in ((5.10, 0.6664, 2.2852), (3.0, 0.8358, 2.1157), (3.0, 1.3, 1.0)):
        r = jump_ratio(fr**2, k1, k2)
        assert fr**2 + k1 / 2 == pytest.approx(fr**2 / r + k2 * r**2 / 2, rel=1e-12)
    # the paper's stream into the passive zone (docs/continuum.md): 4.2 against Eq. 19's 6.7
    assert jump_ratio(5.10**2, 0.666, 2.285) == pytest.approx(4.20, abs=0.005)
    assert normal_shock_ratio(5.10) == pytest.approx(6.73, abs=0.005)
    assert jump_ratio(2.0**2, 0.8358, 2.1157) == 1.0, "Fr1 = 2 cannot jump into a zone at K = 2.1"


def test_paper_bounds_by_hand_with_savage_hutter_pressure():
    """Active K in the dam-break start and flux, the jump from K_act into K_pass, the
    stagnation head on K_pass; lower than the hydrostatic bounds."""
    paper = preset("paper-2022")
    scene = savage_hutter(paper)
    k_act, k_pass = by_hand_k(26.0, 18.0)
    c0 = math.sqrt(k_act * G_N * 0.015)
    start = 1.1521 + 2 * c0
    u1 = math.sqrt(start**2 + 2 * (G_S - math.tan(math.radians(18)) * G_N) * 0.33)
    assert speed_bound(scene) == pytest.approx(BOUND_MARGIN * u1, rel=1e-12)
    q = 0.015 * (1.1521 + 8 / 27 * c0)
    h1 = q / u1
    fr_sq = u1**2 / (G_N * h1)
    r = jump_ratio(fr_sq, k_act, k_pass)
    assert k_pass * r**3 - (k_act + 2 * fr_sq) * r + 2 * fr_sq == pytest.approx(0.0, abs=1e-9 * fr_sq)
    h2 = r * h1
    assert thickness_bound(scene) == pytest.approx(BOUND_MARGIN * (h2 + (q / h2) ** 2 / (2 * k_pass * G_N)),
                                                   rel=1e-12)
    assert speed_bound(scene) == pytest.approx(2.915, abs=1e-3)
    assert thickness_bound(scene) == pytest.approx(0.0862, abs=1e-4)
    assert thickness_bound(scene) < 0.7 * thickness_bound(paper) and speed_bound(scene) < speed_bound(paper)


def test_one_constant_k_scales_the_wave_speed_and_the_head():
    """phi = delta: K_act = K_pass = 2 / cos^2 phi - 1 everywhere; the bounds are the
    hydrostatic ones with g cos(zeta) replaced by K g cos(zeta) in c0, Fr1 and the head."""
    scene = savage_hutter(preset("paper-2022"), internal_deg=18.0)
    k = 2 / math.cos(math.radians(18.0)) ** 2 - 1
    assert earth_pressure_coefficients(scene) == pytest.approx((k, k), rel=1e-12)
    c0 = math.sqrt(k * G_N * 0.015)
    u1 = math.sqrt((1.1521 + 2 * c0) ** 2 + 2 * (G_S - math.tan(math.radians(18)) * G_N) * 0.33)
    q = 0.015 * (1.1521 + 8 / 27 * c0)
    h1 = q / u1
    h2 = h1 * (math.sqrt(1 + 8 * u1**2 / (k * G_N * h1)) - 1) / 2
    assert speed_bound(scene) == pytest.approx(BOUND_MARGIN * u1, rel=1e-12)
    assert thickness_bound(scene) == pytest.approx(BOUND_MARGIN * (h2 + (q / h2) ** 2 / (2 * k * G_N)), rel=1e-12)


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


def test_a_continuum_run_with_savage_hutter_pressure_stays_inside_its_bounds():
    """The same tiny chute with Savage-Hutter's K: the lower bounds still hold and fill more of
    the thickness bound (measured: 52 % of it, 67 % of the speed bound)."""
    scene = tiny_scene()
    scene = scene.model_copy(update={"friction": CoulombFriction(
        delta_deg=18.0, earth_pressure=SavageHutterPressure())})
    solver = make_solver("continuum", scene, SOLVER_CONFIGS["continuum"])
    h_max = speed = 0.0
    while solver.t < scene.t_end - 1e-9:
        obs = solver.step(0.01)
        h_max = max(h_max, float(obs.h.max()))
        speed = max(speed, float(np.abs(obs.u).max()), float(np.abs(obs.v).max()), obs.V_pa)
    assert 0.4 * thickness_bound(scene) < h_max < thickness_bound(scene)
    assert 0.5 * speed_bound(scene) < speed < speed_bound(scene)
