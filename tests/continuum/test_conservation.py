"""Mass balance, mirror symmetry and half-domain equivalence of the continuum solver."""

from __future__ import annotations

import numpy as np
import pytest

from solvers import Chute, InletSwitch, Obstacle, Scene, make_solver, preset

NUMERICS = {"kp-rk2": {"scheme": "kp-rk2"},
            "muscl-hancock": {"scheme": "muscl-hancock", "obstacles": "staircase"},
            "cut-cell": {"scheme": "muscl-hancock", "obstacles": "cut-cell"}}
"""The continuum discretisations under test: both schemes, and cut-cell obstacles (which
override the conftest's fixture of the schemes here)."""


@pytest.fixture(params=list(NUMERICS))
def scheme(request) -> dict:
    """The continuum config entries of the discretisation under test."""
    return NUMERICS[request.param]


def small_scene(**update) -> Scene:
    """A 120 x 60 mm stretch of the paper's chute with one 12 mm cylinder."""
    base = Scene(
        name="small",
        chute=Chute(x_min=0.15, x_max=0.27, y_min=0.0, y_max=0.06),
        obstacles=[Obstacle(center=(0.21, 0.03), diameter=0.012)],
        inlet_schedule=[InletSwitch(t=0.12, on=False)],
        t_end=0.2, output_interval=0.05, obs_dx=0.004,
    )
    return base.model_copy(update=update)


@pytest.mark.parametrize(
    "scene",
    [
        small_scene(),
        small_scene(chute=Chute(x_min=0.15, x_max=0.27, y_min=0.0, y_max=0.06, lateral="open"),
                    obstacles=[Obstacle(center=(0.2, 0.012), diameter=0.012),
                               Obstacle(center=(0.23, 0.04), diameter=0.01)]),
        small_scene(chute=Chute(x_min=0.15, x_max=0.27, y_min=0.0, y_max=0.06, lateral="periodic"),
                    obstacles=[Obstacle(center=(0.2, 0.05), diameter=0.012)]),
    ],
    ids=["wall-symmetric", "open-two-obstacles", "periodic-offset"],
)
@pytest.mark.parametrize("fidelity", ["auto", "full"])
def test_mass_balance_closes_to_round_off(scene, fidelity, scheme):
    solver = make_solver("continuum", scene, {**scheme, "dx": 2e-3, "fidelity": fidelity})
    for _ in range(4):
        solver.step(0.05)
        d = solver.diagnostics()
        assert abs(d["mass_balance"]) <= 1e-10 * max(d["mass_in"], 1e-12)
        assert np.isfinite(solver.observe().h).all()
        assert (solver.observe().h >= 0).all()
    assert d["mass_in"] > 0 and d["mass_out"] > 0


def test_paper_scene_is_mirror_symmetric_and_half_domain_agrees(scheme):
    scene = preset("paper-2022").model_copy(update={"t_end": 0.3})
    full = make_solver("continuum", scene, {**scheme, "dx": 4e-3, "fidelity": "full"})
    half = make_solver("continuum", scene, {**scheme, "dx": 4e-3})
    assert half.describe()["mode"] == "half" and full.describe()["mode"] == "full"
    full.step(0.3)
    half.step(0.3)
    hf, mf, nf = full._full_fields()
    scale = hf.max()
    assert np.max(np.abs(hf - hf[::-1])) <= 1e-8 * scale
    assert np.max(np.abs(nf + nf[::-1])) <= 1e-8 * np.abs(mf).max()
    hh, mh, nh = half._full_fields()
    assert np.max(np.abs(hh - hf)) <= 1e-6 * scale
    assert np.max(np.abs(mh - mf)) <= 1e-6 * np.abs(mf).max()
    dh, df = half.diagnostics(), full.diagnostics()
    assert abs(dh["mass"] - df["mass"]) <= 1e-6 * df["mass"]


def test_skipping_dry_cells_and_copying_uniform_rows_do_not_change_the_solution(scheme):
    scene = small_scene(chute=Chute(x_min=0.15, x_max=0.27, y_min=0.0, y_max=0.06),
                        obstacles=[Obstacle(center=(0.21, 0.02), diameter=0.012)])
    auto = make_solver("continuum", scene, {**scheme, "dx": 2e-3})
    full = make_solver("continuum", scene, {**scheme, "dx": 2e-3, "fidelity": "full"})
    assert auto.describe()["mode"] == full.describe()["mode"] == "full"
    auto.step(0.06)
    full.step(0.06)
    assert auto.cell_updates < full.cell_updates
    h = full._full_fields()[0]
    np.testing.assert_allclose(auto._full_fields()[0], h, rtol=0, atol=1e-12 * h.max())


def _copied_rows(solver) -> str:
    return " ".join(solver.describe()["reductions"])


def test_uniform_inflow_columns_are_computed_on_one_row(scheme):
    """Upstream of the paper's cylinder every row holds the same inflow: auto computes those
    columns once (a third fewer cell updates than the half domain alone), with the fields,
    the inflow and the mass balance of the full computation to round-off."""
    runs = {}
    for fidelity in ("auto", "full"):
        solver = make_solver("continuum", "paper-2022", {**scheme, "dx": 4e-3, "fidelity": fidelity})
        solver.step(0.6)
        runs[fidelity] = solver
    auto, full = runs["auto"], runs["full"]
    assert "computed on one row" in _copied_rows(auto)
    # the half domain alone computes 0.47 of the full grid's cell updates here
    assert auto.cell_updates < 0.42 * full.cell_updates
    h = full._full_fields()[0]
    np.testing.assert_allclose(auto._full_fields()[0], h, rtol=0, atol=1e-12 * h.max())
    da, df = auto.diagnostics(), full.diagnostics()
    assert da["mass_in"] == pytest.approx(df["mass_in"], rel=1e-12)
    assert abs(da["mass_balance"]) <= 1e-12 * da["mass_in"]


def test_an_inlet_across_part_of_the_width_leaves_no_uniform_rows(scheme):
    scene = small_scene(inlet=preset("paper-2022").inlet.model_copy(update={"y_range": (0.0, 0.03)}))
    assert "computed on one row" not in _copied_rows(make_solver("continuum", scene, {**scheme, "dx": 4e-3}))


def test_a_drained_film_thinner_than_h_dry_is_held_and_not_computed(scheme):
    """During run-out the chute drains to a film below h_dry (1e-6 m); ``auto`` stops
    computing it (its faces to the computed cells are walls) without losing mass and
    without changing the thickness beyond 1e-3 h_dry."""
    scene = small_scene(obstacles=[Obstacle(center=(0.21, 0.02), diameter=0.012)], t_end=0.6)
    runs = {}
    for fidelity in ("auto", "full"):
        solver = make_solver("continuum", scene, {**scheme, "dx": 2e-3, "fidelity": fidelity})
        solver.step(0.5)
        updates, steps = solver.cell_updates, solver.steps
        solver.step(0.1)
        active = (solver.cell_updates - updates) / (solver.steps - steps) / (solver.grid.nx * solver.grid.ny)
        runs[fidelity] = (solver, solver.diagnostics(), active)
    (auto, d_auto, active), (full, d_full, _) = runs["auto"], runs["full"]
    assert active < 0.7
    assert abs(d_auto["mass_balance"]) <= 1e-12 * d_auto["mass_in"]
    np.testing.assert_allclose(auto._full_fields()[0], full._full_fields()[0], rtol=0, atol=1e-9)
    assert d_auto["mass"] == pytest.approx(d_full["mass"], rel=1e-6)


def test_no_mass_enters_through_the_closed_gate(scheme):
    """Once the inlet is off, x_min is a slip wall: the inflow stops exactly (a run-out on a
    gentle chute keeps material against the gate)."""
    chute = Chute(inclination_deg=5.0, x_min=0.15, x_max=0.27, y_min=0.0, y_max=0.04)
    scene = small_scene(chute=chute, obstacles=[], inlet_schedule=[InletSwitch(t=0.05, on=False)])
    solver = make_solver("continuum", scene, {**scheme, "dx": 2e-3})
    solver.step(0.05)
    closed = solver.diagnostics()["mass_in"]
    assert closed > 0
    solver.step(0.1)
    d = solver.diagnostics()
    assert d["mass_in"] == closed and abs(d["mass_balance"]) <= 1e-12 * closed
