"""granflow's obstacle-free chute (``paper-2022-no-obstacle``) solved by Clawpack's PyClaw.

Run with a Python that has clawpack (``/work/bench-clawpack/bin/python``), not granflow's:
it imports nothing from granflow, and takes the scene as JSON arguments so that
``benchmarks/continuum_vs_pyclaw.py`` passes granflow's own preset values.

Model: the depth-averaged equations with gravity g cos(zeta) in the pressure, the slope
source g sin(zeta) h and Coulomb basal friction mu g cos(zeta) h opposing the velocity
(applied after each step as a projection that stops a cell rather than reversing it,
Godunov splitting); cells thinner than the dry threshold lose their momentum and
undershoots below h = 0 at the front are clipped, as GeoClaw does. PyClaw's classic
solver: the augmented Riemann solver ``sw_aug_2D`` (flat bathymetry), unsplit with
transverse waves (corner transport), minmod, CFL 0.9. Inlet: ghost cells in the inlet
state at x_min; x_max: extrapolation; sides: walls.
Prints one JSON line: steps, cells, wall and CPU seconds (the run and the whole process),
and the thickness profile along the centre line at the end.

    python pyclaw_chute.py '{"x_min": 0.15, ...}'
"""

from __future__ import annotations

import json
import sys
import time

T_PROCESS = time.process_time()
W_PROCESS = time.perf_counter()

import numpy as np  # noqa: E402
from clawpack import pyclaw, riemann  # noqa: E402


def run(p: dict) -> dict:
    g_n = p["g"] * np.cos(np.radians(p["zeta_deg"]))
    g_x = p["g"] * np.sin(np.radians(p["zeta_deg"]))
    mu = np.tan(np.radians(p["delta_deg"]))
    h0, u0 = p["h0"], p["u0"]

    solver = pyclaw.ClawSolver2D(riemann.sw_aug_2D)
    solver.dimensional_split = False
    solver.transverse_waves = 2
    solver.order = 2
    solver.limiters = pyclaw.limiters.tvd.minmod
    solver.cfl_desired = 0.9
    solver.cfl_max = 1.0
    solver.dt_initial = 1e-5
    solver.max_steps = 10**7
    solver.fwave = True
    solver.num_eqn = 3
    solver.num_waves = 3

    def inlet(state, dim, t, qbc, auxbc, num_ghost):
        qbc[0, :num_ghost, :] = h0
        qbc[1, :num_ghost, :] = h0 * u0
        qbc[2, :num_ghost, :] = 0.0

    solver.bc_lower[0] = pyclaw.BC.custom
    solver.user_bc_lower = inlet
    solver.bc_upper[0] = pyclaw.BC.extrap
    solver.bc_lower[1] = pyclaw.BC.wall
    solver.bc_upper[1] = pyclaw.BC.wall
    solver.aux_bc_lower[0] = solver.aux_bc_upper[0] = pyclaw.BC.extrap
    solver.aux_bc_lower[1] = solver.aux_bc_upper[1] = pyclaw.BC.extrap

    def slope_and_friction(solver, state, dt):
        q = state.q
        h = q[0]
        np.maximum(h, 0.0, out=h)  # round-off undershoots at the wet/dry front, as GeoClaw does
        dry = h < p["h_dry"]
        q[1][dry] = 0.0
        q[2][dry] = 0.0
        q[1] += dt * g_x * h
        speed = np.hypot(q[1], q[2])
        loss = dt * mu * g_n * h
        scale = np.where(speed > loss, 1.0 - loss / np.maximum(speed, 1e-300), 0.0)
        q[1] *= scale
        q[2] *= scale

    solver.step_source = slope_and_friction
    solver.source_split = 1

    x = pyclaw.Dimension(p["x_min"], p["x_max"], p["nx"], name="x")
    y = pyclaw.Dimension(p["y_min"], p["y_max"], p["ny"], name="y")
    domain = pyclaw.Domain([x, y])
    state = pyclaw.State(domain, 3, num_aux=1)
    state.aux[0, :, :] = 0.0
    state.q[:] = 0.0
    state.problem_data["grav"] = g_n
    state.problem_data["dry_tolerance"] = p["h_dry"]
    state.problem_data["sea_level"] = 0.0

    claw = pyclaw.Controller()
    claw.solution = pyclaw.Solution(state, domain)
    claw.solver = solver
    claw.tfinal = p["t_end"]
    claw.num_output_times = 1
    claw.output_format = None
    claw.keep_copy = False
    claw.verbosity = 0

    t_cpu, t_wall = time.process_time(), time.perf_counter()
    claw.run()
    run_cpu, run_wall = time.process_time() - t_cpu, time.perf_counter() - t_wall
    h = state.q[0]
    return {
        "steps": int(solver.status["numsteps"]), "cells": p["nx"] * p["ny"],
        "run_cpu_s": run_cpu, "run_wall_s": run_wall,
        "process_cpu_s": time.process_time() - T_PROCESS,
        "process_wall_s": time.perf_counter() - W_PROCESS,
        "x": x.centers.tolist(), "h_centre": h[:, p["ny"] // 2].tolist(),
        "mass_m3": float(h.sum() * x.delta * y.delta),
    }


if __name__ == "__main__":
    print("\n" + json.dumps(run(json.loads(sys.argv[1]))))
