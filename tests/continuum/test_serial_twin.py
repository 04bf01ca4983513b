"""Serial twins of the continuum's parallel kernels (solvers.serial): the same step on one thread."""

from __future__ import annotations

import numpy as np

from solvers import load_scene
from solvers.continuum import kernels, numerics, step
from solvers.continuum.config import ContinuumConfig
from solvers.continuum.solver import ContinuumSolver
from solvers.continuum.step import advance_serial
from solvers.serial import SUFFIX, serial_twin


def test_a_twin_is_serial_all_the_way_down_and_cached_under_its_own_name():
    twin = serial_twin(step.advance)
    assert twin is advance_serial and twin is serial_twin(step.advance)
    assert not twin.targetoptions.get("parallel")
    assert twin.py_func.__qualname__ == "advance" + SUFFIX
    assert twin._cache._cache_path == step.advance._cache._cache_path
    assert twin._cache._impl._filename_base != step.advance._cache._impl._filename_base
    callees = twin.py_func.__globals__
    assert callees["x_fluxes"] is serial_twin(kernels.x_fluxes)
    assert not callees["x_fluxes"].targetoptions.get("parallel")
    assert step.advance.py_func.__globals__["x_fluxes"] is kernels.x_fluxes  # untouched
    assert serial_twin(numerics.admissible) is numerics.admissible  # nothing parallel in it


def test_the_serial_step_equals_the_parallel_one_bit_for_bit():
    """Forty steps of the paper's chute at 4 mm (cut cells, Coulomb friction) either way."""
    scene = load_scene("paper-2022").model_copy(update={"t_end": 0.05})
    states = []
    for kernel in (step.advance, advance_serial):
        solver = ContinuumSolver(scene, ContinuumConfig(dx=0.004))
        solver.reset(seed=0)
        ws, geom = solver._ws, solver._layout.geom
        for _ in range(40):
            dt = kernel(ws, geom, solver._layout.inlet_rows, *solver.kernel_params(), solver._law_params,
                        1.0)
            assert dt > 0.0
            ws.U[:] = ws.U2
        states.append(ws.U.copy())
    assert np.abs(states[0]).max() > 0.0
    np.testing.assert_array_equal(states[0], states[1])
