"""DEM throughput: particle-steps per second of a dense 40 degree chute bed, and the wall
time per simulated second of the reduced paper scene.

    .venv/bin/python benchmarks/dem_throughput.py [--sizes 10000 40000] [--steps 300]

Beds: the paper's material (Table I, 1 mm spheres), a simple cubic stack (spacing
0.999 d, about six contacts per sphere) ten layers deep, periodic across the slope, closed
by walls up- and downslope, on a frictional base under 40 degree gravity; time step 0.2
Rayleigh times; timed after a warm-up that also compiles. Each size runs on 1 and 2 numba
threads. The paper scene runs ``granflow run --preset paper-2022 --solver dem``'s defaults
(DEMConfig()) from an empty chute to ``--scene-t``. Prints a table and writes it to the
``## DEM`` section of docs/performance.md.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import time
from pathlib import Path

import numba
import numpy as np

from solvers import make_solver
from solvers.dem import ParticleSystem, PlaneWall
from solvers.scene import Material

DOCS = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
LAYERS, ACROSS = 10, 25


def chute_bed(n_target: int, threads: int) -> ParticleSystem:
    """A dense bed of about ``n_target`` 1 mm spheres on a 40 degree chute."""
    material = Material()
    d = material.diameter
    a = 0.999 * d
    along = max(3, round(n_target / (LAYERS * ACROSS)))
    i, j, k = np.meshgrid(np.arange(along), np.arange(ACROSS), np.arange(LAYERS), indexing="ij")
    pos = (np.stack([i, j, k], axis=-1).reshape(-1, 3) + 0.5) * a
    length = along * a
    zeta = math.radians(40.0)
    walls = [PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((0, 0, 0), (1, 0, 0)),
             PlaneWall((length, 0, 0), (-1, 0, 0))]
    return ParticleSystem(pos, np.full(len(pos), 0.5 * d), material, walls=walls,
                          gravity=(9.8 * math.sin(zeta), 0.0, -9.8 * math.cos(zeta)),
                          periodic_y=(0.0, ACROSS * a), threads=threads)


def bed_throughput(n_target: int, threads: int, steps: int) -> tuple[int, float, float]:
    """(particles, mean contacts per particle, particle-steps per wall second)."""
    bed = chute_bed(n_target, threads)
    bed.advance(50 * bed.dt)
    start = time.perf_counter()
    bed.advance(steps * bed.dt)
    wall = time.perf_counter() - start
    contacts = 2.0 * len(bed.contacts()["i"]) / bed.n
    return bed.n, contacts, bed.n * steps / wall


def paper_scene(t_end: float) -> tuple[float, int, dict]:
    """(wall seconds per simulated second, particles in the domain at t_end, describe)."""
    solver = make_solver("dem", "paper-2022")
    solver.step(0.002)  # compile outside the timing
    start = time.perf_counter()
    solver.step(t_end - solver.t)
    wall = time.perf_counter() - start
    return wall / (t_end - 0.002), int(solver.diagnostics()["n_particles"]), solver.describe()


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return (f"{cpu}, {os.cpu_count()} logical cores, numba {numba.__version__} "
            f"({numba.threading_layer()} threads), load average {load:.1f} after the bed runs")


def write_section(text: str) -> None:
    DOCS.parent.mkdir(parents=True, exist_ok=True)
    doc = DOCS.read_text() if DOCS.exists() else "# granflow performance\n"
    section = "## DEM\n\n" + text.strip() + "\n"
    if re.search(r"^## DEM\s*$", doc, flags=re.M):
        doc = re.sub(r"^## DEM\s*$.*?(?=^## |\Z)", section + "\n", doc, flags=re.M | re.S)
    else:
        doc = doc.rstrip("\n") + "\n\n" + section
    DOCS.write_text(doc.rstrip("\n") + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 40_000])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--scene-t", type=float, default=0.3,
                        help="simulated time of the paper-scene run, s")
    parser.add_argument("--no-write", action="store_true", help="do not edit docs/performance.md")
    args = parser.parse_args()
    rows = []
    for n in args.sizes:
        for threads in args.threads:
            count, contacts, rate = bed_throughput(n, threads, args.steps)
            rows.append(f"| {count} | {contacts:.1f} | {threads} | {rate / 1e6:.2f} |")
            print(rows[-1], flush=True)
    where = machine()  # after the first parallel loop has started numba's threads
    per_s, n_dom, desc = paper_scene(args.scene_t)
    table = "\n".join(["| particles | contacts / particle | threads | M particle-steps / s |",
                       "|---:|---:|---:|---:|", *rows])
    text = f"""
`.venv/bin/python benchmarks/dem_throughput.py` on {where}.

Dense 40 degree chute bed, Table I material (1 mm spheres), dt = 0.2 Rayleigh times
({desc['dt_s']:.3g} s at the reduced scene's stiffness; 6.78e-6 s for the bed), {args.steps}
timed steps after a warm-up:

{table}

Reduced paper scene (`granflow run --preset paper-2022 --solver dem` defaults:
{'; '.join(desc['reductions'])}):
{per_s:.0f} wall s per simulated s over 0-{args.scene_t} s of run-up
({n_dom} parcels in the simulated domain at {args.scene_t} s; the count keeps rising to the
steady state, so later seconds cost more).

Two-thread numbers suffer most when other jobs share the machine (parallel loops wait for
the slowest thread): compare them at the load average given above.
"""
    print(text)
    if not args.no_write:
        write_section(text)
        print(f"wrote the DEM section of {DOCS}")


if __name__ == "__main__":
    main()
