"""Throughput of the continuum solver on the paper scene (prints a Markdown table).

Each case runs in its own process (clean peak memory, its own numba thread count).
Throughput: the paper scene (``paper-2022``) with the chute filled at t = 0 by a layer in
the inlet state (h0, u0) so that every cell is wet and moving, ``fidelity="full"``
(every cell of the whole 2D grid), for ``--window`` simulated seconds after a warm-up
step that compiles the kernels, at dx = 4, 2, 1, 0.5 mm on 1 and 2 threads (an empty
chute would flatter the numbers: dry cells are cheap). Then the whole paper run (1.0 s
run-up and steady state, 0.3 s run-out, empty chute at t = 0) at dx = 1 mm with the
fidelity the scene needs (``auto``: half domain, dry cells skipped).

    python benchmarks/continuum_throughput.py            # the table
    python benchmarks/continuum_throughput.py --quick    # dx = 4, 2 mm only

A cell update is one cell advanced by one full time step (two SSP-RK2 stages).
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import time


def run_case(dx: float, threads: int, fidelity: str, window: float, t_end: float | None) -> dict:
    from solvers import MaterialBlock, make_solver, preset

    scene = preset("paper-2022")
    if t_end is None:
        c, inlet = scene.chute, scene.inlet
        layer = MaterialBlock(x_range=(c.x_min, c.x_max), h=inlet.h0, u=inlet.u0)
        scene = scene.model_copy(update={"initial": [layer]})
    solver = make_solver("continuum", scene, {"dx": dx, "fidelity": fidelity, "threads": threads})
    solver.step(1e-4)  # compile and warm up
    cells = solver.grid.nx * solver.grid.ny
    steps0, updates0 = solver.steps, solver.cell_updates
    duration = (t_end - solver.t) if t_end else window
    start = time.perf_counter()
    solver.step(duration)
    wall = time.perf_counter() - start
    steps = solver.steps - steps0
    return {
        "dx_mm": dx * 1e3, "threads": threads, "fidelity": fidelity, "mode": solver.grid.mode,
        "cells": cells, "steps": steps, "simulated_s": duration, "wall_s": wall,
        "cell_updates_per_s": cells * steps / wall,
        "active_cell_updates_per_s": (solver.cell_updates - updates0) / wall,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def spawn(dx: float, threads: int, fidelity: str, window: float, t_end: float | None) -> dict:
    args = [sys.executable, __file__, "--case", str(dx), str(threads), fidelity, str(window),
            str(t_end or 0)]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=0.05, help="simulated seconds per case")
    parser.add_argument("--quick", action="store_true", help="dx = 4 and 2 mm only")
    parser.add_argument("--case", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        dx, threads, fidelity, window, t_end = args.case
        print(json.dumps(run_case(float(dx), int(threads), fidelity, float(window),
                                  float(t_end) or None)))
        return
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}, "
          f"load average before the run {' '.join(load)}")
    print()
    print("| dx (mm) | threads | cells | steps | simulated (s) | wall (s) | cell-updates/s | peak RSS (MB) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for dx in (4e-3, 2e-3) if args.quick else (4e-3, 2e-3, 1e-3, 5e-4):
        for threads in (1, 2):
            r = spawn(dx, threads, "full", args.window, None)
            print(f"| {r['dx_mm']:g} | {threads} | {r['cells']} | {r['steps']} | {r['simulated_s']:.3g} | "
                  f"{r['wall_s']:.2f} | {r['cell_updates_per_s'] / 1e6:.2f} M | {r['peak_rss_mb']:.0f} |",
                  flush=True)
    print()
    r = spawn(1e-3, 2, "auto", 0.0, 1.3)
    print(f"paper scene, dx = 1 mm, fidelity auto ({r['mode']} domain, dry cells skipped), 2 threads: "
          f"{r['simulated_s']:.2f} s simulated in {r['wall_s']:.1f} s wall, {r['steps']} steps, "
          f"{r['active_cell_updates_per_s'] / 1e6:.2f} M active cell-updates/s")


if __name__ == "__main__":
    main()
