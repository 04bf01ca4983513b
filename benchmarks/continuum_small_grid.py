"""Cost of one continuum time step on small grids: a solver alone and a batch of scenes
(prints a Markdown table of microseconds per time step).

Scenes: ``tiny``, the RL task's chute (granflow_env.tasks.TASK_SCENE, dx = 2 mm, the
muscl-hancock default with cut cells) and ``paper``, the paper-2022 scene at dx = 4 mm.
``serial``: one solver stepped alone (its grid is below SERIAL_CELLS: the serial twin of the
step kernel, one numba call per time step from the solver's Python loop), from t0 for
``--window`` simulated seconds. ``batch``: a :class:`~solvers.continuum.batch.SolverBatch`
of ``--n`` scenes with the inlet drawn as the RL task draws it (h0 in [2, 12] mm, u0 in
[0.5, 1.5] m/s, seeded) advanced in control steps of 0.01 s from t0, each scene's inlet on or
off at random per control step, on 1 and 2 numba threads. Every case is run from the same
state (each solver advanced to t0 untimed) ``--repeats`` times; the table gives the fastest
run's wall time and the process's CPU time (all threads) per time step per scene (us; the
fastest of the repeats for each: the machine may be shared).

    NUMBA_NUM_THREADS=2 python benchmarks/continuum_small_grid.py
    NUMBA_NUM_THREADS=2 python benchmarks/continuum_small_grid.py --scenes tiny --n 64
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from granflow_env.tasks import TASK_SCENE
from solvers import Inlet, make_solver, preset
from solvers.continuum.batch import SolverBatch

SCENES = {"tiny": (TASK_SCENE, 0.002, 0.1),
          "paper": (preset("paper-2022").model_copy(update={"inlet_schedule": []}), 0.004, 0.3)}
"""Per scene: (scene, dx in m, t0 in s: the flow's phase the steps are timed in)."""
CONTROL_DT = 0.01
"""Control step of the batch, s (the RL task's)."""


def solvers_at_t0(name: str, n: int, seed: int) -> list:
    """``n`` solvers of scene ``name``, inlets drawn from ``seed``, advanced to t0."""
    scene, dx, t0 = SCENES[name]
    rng = np.random.default_rng(seed)
    solvers = []
    for _ in range(n):
        inlet = Inlet(h0=float(rng.uniform(0.002, 0.012)), u0=float(rng.uniform(0.5, 1.5)))
        solver = make_solver("continuum", scene.model_copy(update={"inlet": inlet}), {"dx": dx})
        solver.step(t0)
        solvers.append(solver)
    return solvers


def snapshot(solvers: list) -> list:
    return [(s._ws.U.copy(), s._t, s.steps) for s in solvers]


def restore(solvers: list, states: list) -> None:
    for s, (u, t, steps) in zip(solvers, states, strict=True):
        s._ws.U[:] = u
        s._t = t
        s.steps = steps


def timed(run, steps) -> np.ndarray:
    """(wall, CPU time of the process) of ``run()`` per time step it takes (``steps()``: the
    time steps taken so far), us."""
    steps0 = steps()
    wall, cpu = time.perf_counter(), time.process_time()
    run()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return np.array([wall, cpu]) * 1e6 / (steps() - steps0)


def serial_us(name: str, window: float, repeats: int) -> np.ndarray:
    """Fastest (wall, CPU) time per time step (us) of one solver stepped alone for ``window`` s."""
    solvers = solvers_at_t0(name, 1, 0)
    states = snapshot(solvers)
    best = np.full(2, np.inf)
    for _ in range(repeats):
        restore(solvers, states)
        best = np.minimum(best, timed(lambda: solvers[0].step(window), lambda: solvers[0].steps))
    return best


def batch_us(name: str, n: int, threads: int, calls: int, repeats: int) -> np.ndarray:
    """Fastest (wall, CPU) time per time step per scene (us) of ``calls`` control steps of a
    batch of ``n`` scenes on ``threads`` threads."""
    solvers = solvers_at_t0(name, n, 1)
    states = snapshot(solvers)
    batch = SolverBatch(solvers)
    inlets = np.random.default_rng(2).integers(0, 2, size=(calls, n)).astype(bool)
    durations = np.full(n, CONTROL_DT)
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    best = np.full(2, np.inf)

    def run():
        for inlet in inlets:
            batch.advance(durations, inlet)

    try:
        for _ in range(repeats):
            restore(solvers, states)
            best = np.minimum(best, timed(run, lambda: sum(s.steps for s in solvers)))
    finally:
        numba.set_num_threads(previous)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--n", type=int, default=64, help="scenes in the batch")
    parser.add_argument("--window", type=float, default=0.05, help="serial: simulated s")
    parser.add_argument("--calls", type=int, default=10, help="batch: control steps")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average at the start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"{os.cpu_count()} cores, NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS}\n")
    print("| scene | run | threads | wall us per time step (per scene) | CPU us |")
    print("| --- | --- | ---: | ---: | ---: |")
    for name in args.scenes:
        batch_us(name, 2, 1, 1, 1)  # untimed: loads the compiled kernels
        wall, cpu = serial_us(name, args.window, args.repeats)
        print(f"| {name} | serial | 1 | {wall:.1f} | {cpu:.1f} |", flush=True)
        for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            wall, cpu = batch_us(name, args.n, threads, args.calls, args.repeats)
            print(f"| {name} | batch N = {args.n} | {threads} | {wall:.1f} | {cpu:.1f} |",
                  flush=True)
    print(f"\nload average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
