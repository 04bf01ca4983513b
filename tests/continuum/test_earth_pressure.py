"""Savage-Hutter earth pressure (``friction.earth_pressure``): the coefficients, the refusal of
delta > phi, the 1D steady state, Ritter's dam break and the normal shock in their K-forms,
the extremes, and the reductions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from test_analytic import ritter_thickness

from solvers import (
    Chute,
    CoulombFriction,
    Inlet,
    MaterialBlock,
    MuIbFriction,
    PouliquenFriction,
    Scene,
    make_solver,
    preset,
)
from solvers.continuum.earth import cross_slope_coefficients, switched
from solvers.scene import SavageHutterPressure

SH = {"model": "savage-hutter"}


def k_pair(phi: float, delta: float) -> tuple[float, float]:
    return SavageHutterPressure(internal_deg=phi).coefficients(delta)


def with_earth_pressure(scene: Scene, **earth) -> Scene:
    law = scene.friction.model_copy(update={"earth_pressure": SavageHutterPressure(**earth)})
    return scene.model_copy(update={"friction": type(law).model_validate(law.model_dump())})


# -- the coefficients ----------------------------------------------------------------------

@pytest.mark.parametrize("phi", [10.0, 26.0, 45.0])
def test_coefficients_reach_rankine_at_a_smooth_bed_and_merge_at_delta_phi(phi):
    s = math.sin(math.radians(phi))
    k_act, k_pass = k_pair(phi, 0.0)
    assert k_act == pytest.approx((1 - s) / (1 + s), rel=1e-12)
    assert k_pass == pytest.approx((1 + s) / (1 - s), rel=1e-12)
    merged = 1 + 2 * math.tan(math.radians(phi)) ** 2
    assert k_pair(phi, phi) == pytest.approx((merged, merged), rel=1e-12)
    # just below the merge the pair closes like sqrt(phi - delta)
    gap = [np.subtract(*k_pair(phi, phi - e))[()] for e in (1e-2, 1e-4)]
    assert gap[1] / gap[0] == pytest.approx(0.1, rel=0.02)


def test_paper_angles_give_the_coefficients_by_hand():
    """phi = 26 deg (the grains' static inter-particle angle), delta = 18 or 21.5 deg."""
    for delta, (k_act, k_pass) in ((18.0, (0.66636, 2.28517)), (21.5, (0.83578, 2.11575))):
        assert k_pair(26.0, delta) == pytest.approx((k_act, k_pass), abs=2e-5)


def test_cross_slope_coefficients_stay_between_zero_and_bracket_one():
    for phi in (5.0, 26.0, 45.0, 60.0):
        for delta in np.linspace(0.0, phi, 9):
            t2 = math.tan(math.radians(delta)) ** 2
            for k_x in k_pair(phi, delta):
                lo, hi = cross_slope_coefficients(k_x, t2)
                assert -1e-12 <= lo <= min(k_x, 1.0) + 1e-12 and hi >= max(k_x, 1.0) - 1e-12
    # smooth bed: K_y active = K_x active (< 1), K_y passive = 1
    lo, hi = cross_slope_coefficients(0.4, 0.0)
    assert (lo, hi) == pytest.approx((0.4, 1.0))


def test_the_switch_is_active_when_extending_and_passive_when_compressed():
    k_act, k_pass, ramp = 0.6, 2.3, 0.01
    assert switched(0.5, k_act, k_pass, ramp) == k_act
    assert switched(0.0, k_act, k_pass, ramp) == k_act
    assert switched(-0.005, k_act, k_pass, ramp) == pytest.approx(0.5 * (k_act + k_pass))
    assert switched(-0.01, k_act, k_pass, ramp) == k_pass
    assert switched(-3.0, k_act, k_pass, ramp) == k_pass


# -- refusing delta > phi ------------------------------------------------------------------

@pytest.mark.parametrize("law, source", [
    (CoulombFriction(delta_deg=27.0), "friction.delta_deg"),
    (MuIbFriction(mu1=0.5), "friction.mu1"),
    (PouliquenFriction(delta1_deg=30.0, delta2_deg=35.0), "friction.delta1_deg"),
])
def test_a_basal_angle_above_the_internal_one_is_refused_naming_both_fields(law, source):
    data = preset("paper-2022").model_dump()
    data["friction"] = law.model_dump() | {"earth_pressure": SH}
    with pytest.raises(ValidationError) as err:
        Scene.model_validate(data)
    text = str(err.value)
    assert "friction.earth_pressure.internal_deg (26 deg) must be at least the basal" in text, text
    assert source in text and "no real value for delta > phi" in text, text


def test_delta_equal_to_phi_is_accepted_and_the_rules_pick_the_static_angle():
    assert CoulombFriction(delta_deg=26.0, earth_pressure=SH).basal_angle_deg == 26.0
    assert MuIbFriction(mu1=0.3939).basal_angle_deg == pytest.approx(21.5, abs=1e-3)
    assert PouliquenFriction().basal_angle_deg == 21.0
    with pytest.raises(ValidationError, match="internal_deg"):
        SavageHutterPressure(internal_deg=61.0)
    with pytest.raises(ValidationError, match="ramp"):
        SavageHutterPressure(ramp=0.0)


def test_hydrostatic_is_the_default_and_describe_names_the_coefficients():
    assert preset("paper-2022").friction.earth_pressure is None
    text = make_solver("continuum", with_earth_pressure(preset("paper-2022")), {"dx": 4e-3}).describe()["model"]
    assert "Savage-Hutter" in text and "0.6664 active" in text and "2.2852 passive" in text
    assert "bulk viscosity" in text


# -- analytic solutions in their K-forms ---------------------------------------------------

def steady_1d_velocity_k(x, scene: Scene, delta_deg: float, k: float) -> np.ndarray:
    """Supercritical root of u^3 - (2 g S1 (x - x0) + u0^2 + 2 K g h0 cos) u + 2 K g h0 u0 cos = 0:
    Eq. (14) with the pressure K g cos(zeta) h^2 / 2 (Bernoulli: u^2/2 + K g cos h - g S1 x const)."""
    c, inlet = scene.chute, scene.inlet
    s1 = math.sin(c.zeta) - math.tan(math.radians(delta_deg)) * math.cos(c.zeta)
    gh = 2 * k * c.g * inlet.h0 * math.cos(c.zeta)
    return np.array([np.roots([1.0, 0.0, -(2 * c.g * s1 * (xi - c.x_min) + inlet.u0**2 + gh),
                               gh * inlet.u0]).real.max() for xi in x])


def test_steady_1d_flow_is_active_and_matches_the_k_cubic(scheme):
    """The accelerating 1D flow extends everywhere, so K = K_act (0.666) and the cubic holds
    with K g cos(zeta) in place of g cos(zeta)."""
    scene = with_earth_pressure(preset("paper-2022-no-obstacle"))
    k_act, _ = k_pair(26.0, 18.0)
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 1e-3})
    assert solver.describe()["mode"] == "1d"
    solver.step(0.8)
    h, m = (a[solver.grid.interior][0] for a in solver._ws.U[:2])
    x = solver.grid.x
    sel = (x >= 0.2) & (x <= 0.45)
    assert np.all(solver._ws.earth[0][solver.grid.interior][0][sel] == k_act)
    u = m[sel] / h[sel]
    error = np.max(np.abs(u - steady_1d_velocity_k(x[sel], scene, 18.0, k_act)) / u)
    hydrostatic = np.max(np.abs(u - steady_1d_velocity_k(x[sel], scene, 18.0, 1.0)) / u)
    assert error < 2e-4, error
    assert hydrostatic > 20 * error, (error, hydrostatic)


def _dam_break(phi: float, delta: float) -> Scene:
    return Scene(
        name="ritter-k",
        chute=Chute(inclination_deg=0.0, x_min=0.0, x_max=1.0, y_min=0.0, y_max=0.02),
        inlet=Inlet(on_at_start=False),
        friction=CoulombFriction(delta_deg=delta, earth_pressure={"internal_deg": phi}),
        initial=[MaterialBlock(x_range=(0.0, 0.4), h=0.02)],
        t_end=0.1, output_interval=0.1, obs_dx=0.01,
    )


def test_ritter_dam_break_with_the_active_coefficient(scheme):
    """The rarefaction extends (du/dx = 2 / (3 t) > 0) and the reservoir is unstrained: Ritter's
    solution with g replaced by K_act g, here phi = 30 deg on a smooth bed (K_act = 1/3)."""
    x0, h_left, t = 0.4, 0.02, 0.1
    scene = _dam_break(30.0, 0.0)
    k_act, _ = k_pair(30.0, 0.0)
    assert k_act == pytest.approx(1 / 3)
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 1e-3})
    solver.step(t)
    h = solver._ws.U[0][solver.grid.interior][0]
    x = solver.grid.x
    exact = ritter_thickness(x, t, x0, h_left, k_act * scene.chute.g)
    error = np.abs(h - exact).sum() / exact.sum()
    hydrostatic = np.abs(h - ritter_thickness(x, t, x0, h_left, scene.chute.g)).sum() / exact.sum()
    assert error < 0.01, error
    assert hydrostatic > 5 * error, (error, hydrostatic)


def normal_shock_ratio_k(fr1: float, k: float) -> float:
    """h2 / h1 of a jump between uniform states with the same K: mass h1 u1 = h2 u2 and momentum
    h u^2 + K g h^2 / 2 conserved give (r - 1)(K r^2 + K r - 2 Fr1^2) = 0 with Fr1^2 = u1^2 / (g h1)."""
    return 0.5 * (math.sqrt(1 + 8 * fr1**2 / k) - 1)


def _shock_scene(fr1: float, ratio: float, delta: float) -> tuple[Scene, float, float]:
    """A jump between uniform states on a chute inclined at the friction angle delta (the slope
    gravity balances the basal friction of moving material), Fr1 = u1 / sqrt(g cos(zeta) h1)."""
    chute = Chute(inclination_deg=delta, x_min=0.15, x_max=0.45, y_min=0.0, y_max=0.02)
    g_n, h1, x_s = chute.g * math.cos(chute.zeta), 0.0104, 0.3
    u1 = fr1 * math.sqrt(g_n * h1)
    h2 = h1 * ratio
    scene = Scene(
        name="normal-shock-k", chute=chute, inlet=Inlet(h0=h1, u0=u1),
        friction=CoulombFriction(delta_deg=delta, earth_pressure=SH),
        initial=[MaterialBlock(x_range=(0.15, x_s), h=h1, u=u1),
                 MaterialBlock(x_range=(x_s, 0.45), h=h2, u=h1 * u1 / h2)],
        t_end=0.5, output_interval=0.5, obs_dx=0.01,
    )
    return scene, h1, h2


@pytest.mark.parametrize("fr1", [2.0, 5.48])
def test_stationary_normal_shock_obeys_the_k_form_relation(fr1, scheme):
    """At delta = phi = 26 deg K_act = K_pass = 1 + 2 tan^2 phi = 1.476 everywhere: the jump
    between uniform states that stays in place has the K-form ratio, far from the hydrostatic
    one. (With delta < phi a jump between two unstrained, active states does not stay: its
    compression is passive and a passive plateau grows behind it, docs/continuum.md.)"""
    k, k_pass = k_pair(26.0, 26.0)
    assert k == k_pass == pytest.approx(1 + 2 * math.tan(math.radians(26.0)) ** 2)
    ratio = normal_shock_ratio_k(fr1, k)
    scene, h1, h2 = _shock_scene(fr1, ratio, 26.0)
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 1e-3})
    solver.step(0.5)
    h = solver._ws.U[0][solver.grid.interior][0]
    x = solver.grid.x
    up, down = h[x < 0.28], h[x > 0.32]
    assert np.allclose(up, h1, rtol=1e-3)
    assert abs(down.mean() / up.mean() / ratio - 1) < 0.01, (down.mean() / up.mean(), ratio)
    crossing = x[np.argmax(h > 0.5 * (h1 + h2))]
    assert abs(crossing - 0.3) < 3e-3
    assert solver._ws.earth[0][solver.grid.interior][0] == pytest.approx(k, rel=1e-12)
    assert abs(normal_shock_ratio_k(fr1, 1.0) / ratio - 1) > 0.1


# -- the extremes --------------------------------------------------------------------------

@pytest.mark.parametrize("phi, delta", [(18.0, 18.0), (60.0, 0.0)], ids=["merged", "rankine-60"])
def test_paper_scene_stays_finite_and_conservative_at_the_extremes(phi, delta, scheme):
    """delta = phi (K_x constant, K_y still switching) and a smooth bed under phi = 60 deg
    (K_x from 0.072 to 13.9): the paper's run-up stays finite, h >= 0, mass to round-off."""
    scene = preset("paper-2022").model_copy(update={"friction": CoulombFriction(
        delta_deg=delta, earth_pressure={"internal_deg": phi})})
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 4e-3})
    k_act, k_pass = k_pair(phi, delta)
    for _ in range(3):
        solver.step(0.1)
        d = solver.diagnostics()
        h = solver.observe().h
        assert np.isfinite(h).all() and h.min() >= 0.0
        assert abs(d["mass_balance"]) <= 1e-10 * d["mass_in"]
    kx = solver._ws.earth[0][solver.grid.interior][~solver._layout.geom.solid[solver.grid.interior]]
    assert kx.min() >= k_act - 1e-12 and kx.max() <= k_pass + 1e-12
    # a bow wave stands in front of the cylinder (at phi = 60 deg, K_pass = 13.9, only 2 h1 high)
    hc = solver._full_fields()[0][solver.grid.full_y.size // 2]
    upstream = hc[np.searchsorted(solver.grid.x, 0.22)]
    assert np.isfinite(d["h2"]) and d["h2"] > 1.5 * upstream


def test_half_domain_and_uniform_rows_agree_with_the_full_grid():
    """The fidelity reductions (half domain, uniform-row block, skipped cells) with K switching."""
    scene = with_earth_pressure(preset("paper-2022").model_copy(update={"t_end": 0.3}))
    full = make_solver("continuum", scene, {"dx": 4e-3, "fidelity": "full"})
    auto = make_solver("continuum", scene, {"dx": 4e-3})
    assert auto.describe()["mode"] == "half" and "computed on one row" in " ".join(
        auto.describe()["reductions"])
    full.step(0.2)
    auto.step(0.2)
    hf, ha = full._full_fields()[0], auto._full_fields()[0]
    assert np.max(np.abs(ha - hf)) <= 1e-6 * hf.max()
    one_d = make_solver("continuum", with_earth_pressure(preset("paper-2022-no-obstacle")), {"dx": 4e-3})
    row = make_solver("continuum", with_earth_pressure(preset("paper-2022-no-obstacle")),
                      {"dx": 4e-3, "fidelity": "full"})
    assert one_d.describe()["mode"] == "1d"
    one_d.step(0.3)
    row.step(0.3)
    h1, hr = one_d._full_fields()[0], row._full_fields()[0]
    assert np.max(np.abs(h1 - hr)) <= 1e-9 * hr.max()


def test_a_layer_at_rest_stays_at_rest_around_an_off_grid_cut_cell_cylinder():
    """Lake at rest with K = K_act = 0.39 (unstrained; on a smooth bed K_y's active value equals
    K_x's): the wall force K g h^2 / 2 balances the open faces' pressures in every cut cell."""
    from solvers import Obstacle
    scene = Scene(
        name="rest-k", chute=Chute(inclination_deg=0.0, x_min=0.15, x_max=0.27, y_min=0.0, y_max=0.06),
        obstacles=[Obstacle(center=(0.2103, 0.0291), diameter=0.012)],
        inlet=Inlet(on_at_start=False), friction=CoulombFriction(delta_deg=0.0, earth_pressure=SH),
        initial=[MaterialBlock(x_range=(0.15, 0.27), h=0.01)], t_end=0.05, output_interval=0.05,
        obs_dx=0.004)
    solver = make_solver("continuum", scene, {"obstacles": "cut-cell", "dx": 2e-3, "fidelity": "full"})
    solver.step(0.05)
    h, m, n = (a[solver.grid.interior] for a in solver._ws.U)
    fluid = ~solver._layout.cut.solid[solver.grid.interior]
    kx, ky = (k[solver.grid.interior][fluid] for k in solver._ws.earth)
    assert kx == pytest.approx(k_pair(26.0, 0.0)[0], rel=1e-12)
    assert np.abs(ky - kx).max() < 1e-12
    assert np.abs(h[fluid] - 0.01).max() < 1e-12
    assert np.abs(m).max() < 1e-12 and np.abs(n).max() < 1e-12
