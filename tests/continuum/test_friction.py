"""Basal friction: the laws, stopping exactly, the static regime, never reversing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import (
    Chute,
    CoulombFriction,
    Inlet,
    InletSwitch,
    MaterialBlock,
    MuIbFriction,
    PouliquenFriction,
    Scene,
    make_solver,
)
from solvers.continuum import numerics as NUM


def test_mu_ib_law_matches_eq_21():
    params = np.array([0.3939, 0.0, 1.0, 1.1, 0.001])
    g_n, h = 9.8 * math.cos(math.radians(40)), 0.004
    for ib, expected in [(0.5, 0.3939), (1.0, 0.3939), (1.05, 0.19695), (1.1, 0.0), (2.0, 0.0)]:
        speed = ib / (math.sqrt(2) * 0.001 / h) * math.sqrt(g_n * h)
        assert NUM.basal_mu(NUM.MU_IB, params, h, speed, g_n) == pytest.approx(expected, abs=1e-9)
    step = np.array([0.4877, 0.0, 0.6, 0.6, 0.001])
    speed = 0.6 / (math.sqrt(2) * 0.001 / h) * math.sqrt(g_n * h)
    assert NUM.basal_mu(NUM.MU_IB, step, h, 0.99 * speed, g_n) == pytest.approx(0.4877)
    assert NUM.basal_mu(NUM.MU_IB, step, h, 1.01 * speed, g_n) == 0.0


def test_pouliquen_law_limits():
    law = PouliquenFriction()
    t1, t2 = math.tan(math.radians(law.delta1_deg)), math.tan(math.radians(law.delta2_deg))
    params = np.array([t1, t2, law.beta, law.L])
    assert NUM.basal_mu(NUM.POULIQUEN, params, 0.01, 0.0, 9.8) == pytest.approx(t1)
    fast = NUM.basal_mu(NUM.POULIQUEN, params, 1e-4, 50.0, 9.8)
    assert t1 < fast < t2 and fast == pytest.approx(t2, rel=0.05)


def sliding_block_scene(inclination: float, delta: float, u: float = 0.5) -> Scene:
    return Scene(
        name="sliding-block",
        chute=Chute(inclination_deg=inclination, x_min=0.0, x_max=0.4, y_min=0.0, y_max=0.02),
        inlet=Inlet(on_at_start=False),
        friction=CoulombFriction(delta_deg=delta),
        initial=[MaterialBlock(x_range=(0.05, 0.15), h=0.005, u=u)],
        t_end=1.0, output_interval=0.1, obs_dx=0.01,
    )


def test_flow_below_friction_angle_stops_exactly_and_stays(scheme):
    scene = sliding_block_scene(inclination=10.0, delta=18.0)
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3})
    g = scene.chute
    decel = g.g * (math.tan(math.radians(18)) * math.cos(g.zeta) - math.sin(g.zeta))
    solver.step(0.01)
    mean_u = solver.observe().u[solver.observe().h > 1e-3].mean()
    # the block interior slides at the uniform-layer rate, spreading at its edges
    assert mean_u == pytest.approx(0.5 - decel * 0.01, rel=0.05)
    speeds = []
    for _ in range(20):
        solver.step(0.05)
        obs = solver.observe()
        speeds.append(obs.speed.max())
        assert np.all(obs.u >= 0.0), "friction reversed the flow"
    assert speeds[-1] == 0.0
    _, m, n = solver._full_fields()
    assert not m.any() and not n.any()
    frozen = solver._full_fields()[0].copy()
    solver.step(0.5)
    np.testing.assert_array_equal(solver._full_fields()[0], frozen)


def test_layer_at_rest_below_threshold_stays_exactly_at_rest(scheme):
    """A layer over the whole chute on 15 deg (tan 15 < tan 18): no creep, not one bit."""
    scene = sliding_block_scene(inclination=15.0, delta=18.0, u=0.0).model_copy(
        update={"initial": [MaterialBlock(x_range=(0.0, 0.4), h=0.005)]})
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3})
    h0 = solver._full_fields()[0].copy()
    solver.step(0.3)
    np.testing.assert_array_equal(solver._full_fields()[0], h0)
    assert solver.observe().speed.max() == 0.0


def test_block_with_edges_held_by_friction_stays_at_rest(scheme):
    """On a flat bed the earth-pressure push on a block's edge cell, 0.25 g h^2 / dx per unit
    area, is below mu g h for h < 4 mu dx (2.6 mm at dx = 2 mm, delta = 18 deg): it holds."""
    scene = sliding_block_scene(inclination=0.0, delta=18.0, u=0.0).model_copy(
        update={"initial": [MaterialBlock(x_range=(0.1, 0.2), h=0.002)]})
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3})
    h0 = solver._full_fields()[0].copy()
    solver.step(0.3)
    np.testing.assert_array_equal(solver._full_fields()[0], h0)


def test_material_above_threshold_accelerates(scheme):
    scene = sliding_block_scene(inclination=25.0, delta=18.0, u=0.0)
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3})
    solver.step(0.05)
    g = scene.chute
    accel = g.g * (math.sin(g.zeta) - math.tan(math.radians(18)) * math.cos(g.zeta))
    obs = solver.observe()
    assert np.median(obs.u[obs.h > 1e-3]) == pytest.approx(accel * 0.05, rel=0.05)


def test_run_out_deposit_comes_to_rest(scheme):
    scene = Scene(
        name="deposit",
        chute=Chute(inclination_deg=15.0, x_min=0.0, x_max=0.3, y_min=0.0, y_max=0.02),
        inlet=Inlet(h0=0.01, u0=0.5),
        inlet_schedule=[InletSwitch(t=0.2, on=False)],
        friction=CoulombFriction(delta_deg=18.0),
        t_end=2.0, output_interval=0.1, obs_dx=0.01,
    )
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3})
    solver.step(1.5)
    assert solver.observe().speed.max() == 0.0
    d = solver.diagnostics()
    assert d["mass"] > 0.0 and abs(d["mass_balance"]) < 1e-10 * d["mass_in"]
    h = solver._full_fields()[0].copy()
    solver.step(0.5)
    np.testing.assert_array_equal(solver._full_fields()[0], h)


def test_mu_ib_runs_with_a_step_change(scheme):
    scene = sliding_block_scene(40.0, 0.0).model_copy(
        update={"friction": MuIbFriction(mu1=0.4877, mu2=0.0, I_b1=0.6, I_b2=0.6)})
    solver = make_solver("continuum", scene, {"scheme": scheme, "dx": 2e-3})
    solver.step(0.2)
    obs = solver.observe()
    assert np.isfinite(obs.u).all() and (obs.h >= 0).all()
