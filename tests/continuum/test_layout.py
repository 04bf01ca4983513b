"""Continuum solvers of one geometry share its layout (grid, cut cells, remap, masks)."""

from __future__ import annotations

import numpy as np

from solvers import load_scene, make_solver
from solvers.continuum import solver as continuum
from solvers.scene import CoulombFriction, SavageHutterPressure


def test_scenes_differing_in_inlet_and_friction_share_a_layout_and_geometry_changes_do_not():
    base = load_scene("paper-2022").model_copy(update={"t_end": 0.1})
    config = {"dx": 0.008}
    a = make_solver("continuum", base, config)
    other_inflow = base.model_copy(update={
        "inlet": base.inlet.model_copy(update={"h0": 0.012, "u0": 1.2}),
        "friction": CoulombFriction(delta_deg=20.0)})
    b = make_solver("continuum", other_inflow, config)
    assert b._layout is a._layout and b._layout.geom is a._layout.geom
    assert b._ws.U is not a._ws.U  # the state stays each solver's own
    moved = base.model_copy(update={"obstacles": [
        base.obstacles[0].model_copy(update={"center": (0.30, 0.09)})]})
    assert make_solver("continuum", moved, config)._layout is not a._layout
    sideways = base.model_copy(update={"inlet": base.inlet.model_copy(update={"v0": 0.1})})
    c = make_solver("continuum", sideways, config)
    assert c._layout is not a._layout and c.grid.mode == "full" and a.grid.mode == "half"
    assert make_solver("continuum", base, {"dx": 0.004})._layout is not a._layout


def test_a_shared_layout_steps_as_a_layout_of_its_own():
    """A solver on a reused layout gives bit for bit the state of one whose layout was built
    for it."""
    scene = load_scene("paper-2022").model_copy(update={"t_end": 0.2})
    config = {"dx": 0.008}
    make_solver("continuum", scene, config)
    shared = make_solver("continuum", scene, config)
    continuum._layouts.clear()
    fresh = make_solver("continuum", scene, config)
    assert fresh._layout is not shared._layout
    for solver in (shared, fresh):
        solver.reset(seed=0)
        solver.step(0.2)
    np.testing.assert_array_equal(shared._ws.U, fresh._ws.U)
    assert shared.diagnostics() == fresh.diagnostics()


def test_a_solver_takes_a_scene_of_its_layout_and_runs_it_as_a_new_solver_would():
    """rescene: a scene differing in inlet, friction (earth pressure on) and material keeps
    the solver, which after a reset steps bit for bit as one built for that scene (its work
    arrays holding nothing of the earlier run); a moved obstacle or another config is refused."""
    base = load_scene("paper-2022").model_copy(update={"t_end": 0.1})
    config = {"dx": 0.008, "scheme": "kp-rk2"}
    other = base.model_copy(update={
        "inlet": base.inlet.model_copy(update={"h0": 0.012, "u0": 1.2}),
        "friction": CoulombFriction(delta_deg=20.0,
                                    earth_pressure=SavageHutterPressure(internal_deg=30.0)),
        "material": base.material.model_copy(update={"density": 1500.0})})
    reused = make_solver("continuum", base, config)
    reused.step(0.05)
    workspace = reused._ws
    assert reused.rescene(other) and reused.scene is other and reused._ws is workspace
    fresh = make_solver("continuum", other, config)
    for solver in (reused, fresh):
        solver.reset(seed=0)
        solver.step(0.05)
    np.testing.assert_array_equal(reused._ws.U, fresh._ws.U)
    np.testing.assert_equal(reused.diagnostics(), fresh.diagnostics())  # NaN where undefined
    assert (reused.steps, reused.cell_updates) == (fresh.steps, fresh.cell_updates)
    moved = base.model_copy(update={"obstacles": [
        base.obstacles[0].model_copy(update={"center": (0.30, 0.09)})]})
    assert not reused.rescene(moved) and reused.scene is other
    assert not make_solver("continuum", base, {"dx": 0.004}).rescene(base.model_copy(
        update={"obs_dx": 0.004}))
