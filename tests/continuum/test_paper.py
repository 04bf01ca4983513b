"""The paper's benchmark (Cui et al. 2022, Sec. II C and Table II) with the continuum solver."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers import SolverDivergedError, make_solver, preset
from solvers.continuum.config import SCHEME_CFL

CONVERGED_SSD = 0.1445
"""The paper scene's SSD/D with cut cells at dx = 0.25 mm, equal to the Richardson limit of
2 / 1 / 0.5 mm (benchmarks/obstacle_convergence.py, docs/speed-accuracy.md)."""


@pytest.fixture(scope="module", params=list(SCHEME_CFL))
def paper_at_one_second(request):
    solver = make_solver("continuum", "paper-2022", {"scheme": request.param, "dx": 1e-3})
    solver.step(1.0)
    return solver


def test_table_ii_continuum_column(paper_at_one_second, paper):
    """h1, u1 and h2 against the paper's continuum column; SSD/D against the converged slip
    wall with cut cells (the default with muscl-hancock), while kp-rk2's staircase stands its
    jump further upstream by the drag of its steps (the paper's 0.21, from a body-fitted
    O-grid, lies above both: docs/validation.md)."""
    table = paper["table_II"]
    col = table["columns"].index("continuum")
    d = paper_at_one_second.diagnostics()
    print({k: round(d[k], 5) for k in ("h1", "u1", "Fr1", "h2", "h2_theory", "ssd_over_d")})
    assert d["h1"] == pytest.approx(table["h1_mm"][col] * 1e-3, rel=0.12)
    assert d["u1"] == pytest.approx(table["u1_m_per_s"][col], rel=0.05)
    assert d["h2"] == pytest.approx(table["h2_mm"][col] * 1e-3, rel=0.10)
    if paper_at_one_second.config.geometry == "cut-cell":
        assert d["ssd_over_d"] == pytest.approx(CONVERGED_SSD, abs=0.006)
    else:
        assert d["ssd_over_d"] > CONVERGED_SSD + 0.02
        assert abs(d["ssd_over_d"] - table["ssd_over_diameter"][col]) < 0.05
    # Eq. (19) from granflow's own h1, Fr1 under-predicts h2, as the paper's Theory-2 does
    assert d["h2_theory"] < d["h2"]
    assert d["h2_theory"] == pytest.approx(d["h1"] * 0.5 * (math.sqrt(1 + 8 * d["Fr1"] ** 2) - 1))


def test_paper_run_is_steady_and_conservative(paper_at_one_second, paper):
    d = paper_at_one_second.diagnostics()
    assert abs(d["mass_balance"]) < 1e-10 * d["mass_in"]
    # the inflow is the paper's Eq. (15) mass flow
    assert d["mass_in"] == pytest.approx(paper["inlet"]["mass_flow_kg_per_s"] * 1.0, rel=1e-3)
    obs = paper_at_one_second.observe()
    assert np.isfinite(obs.h).all() and (obs.h >= 0).all()
    assert not obs.h[obs.solid].any()


def test_mu_ib_widens_the_granular_vacuum(scheme):
    areas = {}
    for name in ("paper-2022-mu-ib", "paper-2022-tan-21.5"):
        solver = make_solver("continuum", name, {"scheme": scheme, "dx": 2e-3})
        solver.step(1.0)
        d = solver.diagnostics()
        areas[name] = (d["vacuum_area"], d["vacuum_length"])
    print("vacuum area (m^2), length (m):", areas)
    assert areas["paper-2022-mu-ib"][0] > areas["paper-2022-tan-21.5"][0]
    assert areas["paper-2022-mu-ib"][1] >= areas["paper-2022-tan-21.5"][1]


def test_blow_up_raises_naming_time_and_cell(scheme):
    solver = make_solver("continuum", preset("paper-2022"), {"scheme": scheme, "dx": 4e-3})
    solver.step(0.05)
    h = solver._ws.U[0]
    j, i = np.argwhere(h[solver.grid.interior] > 0)[0] + 2
    h[j, i] = np.nan
    with pytest.raises(SolverDivergedError, match=r"t=0\.05 s, cell \(i=\d+, j=\d+\) at x=") as err:
        solver.step(0.01)
    assert err.value.t == pytest.approx(0.05)
