"""The continuum's diagnostics, read in compiled code (solvers.continuum.batch_diagnostics),
against the reference reading of solvers.diagnostics (numpy and scipy) on the same state."""

from __future__ import annotations

import numpy as np
import pytest

from solvers import load_scene, make_solver
from solvers.diagnostics import flow_diagnostics, mean_speeds
from solvers.scene import Obstacle


def reference_diagnostics(solver) -> dict[str, float]:
    """flow_diagnostics and mean_speeds on the solver's whole-width fields, V_pa the
    observation's, then the masses: what ContinuumSolver.diagnostics read until it was
    compiled."""
    grid, h_dry = solver.grid, solver.config.h_dry
    h, m, n = solver._full_fields()
    wet = h > h_dry
    safe = np.where(wet, h, 1.0)
    u, v = np.where(wet, m / safe, 0.0), np.where(wet, n / safe, 0.0)
    out = flow_diagnostics(h, u, v, grid.x, grid.full_y, ~solver._layout.fluid_full, solver.scene)
    out["V_pa"] = solver.observe().V_pa
    out["V_pa_wet"] = mean_speeds(h, u, v, ~solver._layout.fluid_full)[1]
    out.update(solver.mass_diagnostics())
    return out


def _two_cylinders():
    scene = load_scene("paper-2022")
    return scene.model_copy(update={"obstacles": [Obstacle(center=(0.30, 0.08), diameter=0.02),
                                                  Obstacle(center=(0.36, 0.13), diameter=0.02)]})


CASES = {
    "cylinder, half grid, cut cells": ("paper-2022", {}),
    "wedge, half grid, kp-rk2 staircase": ("paper-2022-wedge", {"scheme": "kp-rk2"}),
    "deflecting wall, full grid": ("paper-2022-deflecting-wall", {}),
    "no obstacle, 1d row": ("paper-2022-no-obstacle", {}),
    "two cylinders off the line, full grid, mu(I_b)": ("two-cylinders", {}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_diagnostics_equal_the_reference_reading(case):
    """Run-up, steady state and run-out (inlet off at 1.0 s), 8 mm cells: the same keys in
    the same order and the same numbers bit for bit (NaN where the reference has NaN)."""
    name, config = CASES[case]
    scene = _two_cylinders() if name == "two-cylinders" else load_scene(name)
    if name == "two-cylinders":
        scene = scene.model_copy(update={"friction": load_scene("paper-2022-mu-ib").friction})
    solver = make_solver("continuum", scene.model_copy(update={"t_end": 1.3}),
                         {"dx": 0.008, **config})
    solver.reset(seed=0)
    defined = 0
    for t in (0.05, 0.3, 0.9, 1.2):
        solver.step(t - solver.observe().t)
        compiled, reference = solver.diagnostics(), reference_diagnostics(solver)
        assert list(compiled) == list(reference)
        np.testing.assert_array_equal(np.array(list(compiled.values())),
                                      np.array(list(reference.values())))
        defined += int(np.isfinite(compiled["h2"]))
    assert defined >= (0 if name == "paper-2022-no-obstacle" else 2)
