"""Cut-cell slip walls inclined to the grid against exact solutions (see ``wedge_flow``): the
oblique hydraulic jump at a 15 degree wedge (F1 = 4) and a uniform stream along an inclined
wall. The staircase's errors on the same problems are in docs/speed-accuracy.md
(``benchmarks/obstacle_convergence.py``): it does not converge to the attached jump."""

from __future__ import annotations

import math

import pytest
from wedge_flow import (
    BETA,
    RATIO,
    parallel_errors,
    parallel_scene,
    settle_time,
    wedge_errors,
    wedge_scene,
)

from solvers import make_solver

CUT = {"scheme": "muscl-hancock", "obstacles": "cut-cell", "fidelity": "full"}


def run(scene, dx):
    solver = make_solver("continuum", scene, {**CUT, "dx": dx})
    solver.step(settle_time())
    return solver.observe()


def test_exact_oblique_jump_relations():
    # the weak jump of F1 = 4 at 15 degrees, and the normal jump (Eq. 19) in the normal Froude number
    assert math.degrees(BETA) == pytest.approx(28.60, abs=0.01)
    assert RATIO == pytest.approx(0.5 * (math.sqrt(1 + 8 * (4 * math.sin(BETA)) ** 2) - 1), abs=1e-12)
    assert math.tan(BETA) / math.tan(BETA - math.radians(15)) == pytest.approx(RATIO, abs=1e-9)


def test_cut_cell_wedge_converges_to_the_oblique_jump():
    errors = []
    for dx in (4e-3, 2e-3, 1e-3):
        o = run(wedge_scene(dx), dx)
        errors.append(wedge_errors(o.h, o.x, o.y, o.solid))
    fine = errors[-1]
    # the jump's depth behind it, at the wall and its angle (beta = 28.6 deg) at dx = 1 mm
    assert abs(fine["h2"]) < 3e-3, errors
    assert abs(fine["h_wall"]) < 5e-3, errors
    assert abs(fine["beta_deg"]) < 0.1, errors
    # L1 error (a captured discontinuity): first order, halving with dx
    ratios = [errors[k]["l1"] / errors[k + 1]["l1"] for k in range(2)]
    assert all(1.6 < q < 2.6 for q in ratios), errors
    assert fine["l1"] < 0.012, errors


def test_cut_cell_keeps_a_stream_along_an_inclined_wall_uniform():
    # free-stream preservation: the apertures' wall normal is the wall's, so the wall's pressure
    # balances the open faces' exactly; what is left is the wall cylinder's turn (1.6e-4 rad over
    # the domain: a jump of F1 * 1.6e-4 = 6e-4 in h / h1). It failed at 3.5 % while the draining
    # limiter throttled each small cell's fluxes by its own volume instead of its merged group's.
    for dx in (2e-3, 1e-3):
        o = run(parallel_scene(dx), dx)
        err = parallel_errors(o.h, o.u, o.v, o.solid)
        assert err["h"] < 1e-3 and err["velocity"] < 1e-3, (dx, err)
