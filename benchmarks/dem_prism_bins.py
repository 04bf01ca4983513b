"""Cost of prism walls against their number: CPU time per particle step of spheres resting
among 0 to K^2 wedges (each an 11-vertex polygon, so the features grow with the obstacles),
and the bin sizes.

    .venv/bin/python benchmarks/dem_prism_bins.py [--particles 20000] [--grids 0 1 4 8 16] [--steps 40]

The spheres (1 mm, Table I material, no gravity) sit on a jittered 2 mm lattice over a
0.33 m x 0.2 m chute, those inside an obstacle or closer than 0.95 R to it removed (the
spheres within R of one touch it at the start, ``touching``); the wedges are spread on a K x K grid
over the same area. A sphere tests only the features binned in its own bin, so the time per
particle step should not grow with K (the brute-force alternative tests all 22 K^2
features per sphere). One numba thread, CPU time of this process, the cases interleaved per
round, medians printed with the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from solvers.dem import ParticleSystem
from solvers.dem.prism_walls import polygon_gaps, prism_walls_from_polygons
from solvers.scene import Material

R = 0.5e-3


def wedges(k: int) -> list[np.ndarray]:
    """K x K wedges (apex upstream, half-angle 20 degrees, 20 mm long, the back a 10-vertex
    arc about the apex) over [0.15, 0.48] x [0, 0.2] m."""
    arc = np.linspace(-np.radians(20), np.radians(20), 10)
    back = 0.02 * np.column_stack([np.cos(arc), np.sin(arc)])
    out = []
    for i in range(k):
        for j in range(k):
            apex = np.array([0.15 + 0.33 * (i + 0.25) / k, 0.2 * (j + 0.5) / k])
            out.append(np.vstack([apex, apex + back]))
    return out


def case(particles: int, k: int, steps: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    side = int(np.sqrt(particles * 0.33 / 0.2))
    x, y = np.meshgrid(np.linspace(0.151, 0.479, side), np.linspace(0.001, 0.199,
                                                                     max(1, particles // side)))
    pos = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    pos[:, :2] += rng.uniform(-1e-4, 1e-4, (len(pos), 2))
    polygons = wedges(k)
    for poly in polygons:
        pos = pos[polygon_gaps(pos[:, :2], poly) > 0.95 * R]  # some touch, by <= 5 % of R
    system = ParticleSystem(pos, np.full(len(pos), R), Material(),
                            walls=prism_walls_from_polygons(polygons), threads=1)
    touching = int((system.wall_forces()["normal_force"] > 0).any(axis=1).sum())
    cpu = time.process_time()
    system.advance(steps * system.dt)
    cpu = time.process_time() - cpu
    prisms = system.wall_arrays.prisms
    return {"obstacles": len(polygons), "features": 2 * len(prisms.vert),
            "bins": len(prisms.start) - 1, "entries": int(prisms.items.size),
            "touching": touching,
            "ns_per_particle_step": 1e9 * cpu / steps / system.n, "load": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--grids", type=int, nargs="+", default=[0, 1, 4, 8, 16])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    case(1000, 1, 2)  # compile
    runs: dict[int, list[dict]] = {k: [] for k in args.grids}
    for _ in range(args.rounds):
        for k in args.grids:
            runs[k].append(case(args.particles, k, args.steps))
    print("obstacles features bins entries touching ns/particle-step (median) load")
    for rows in runs.values():
        r = rows[0]
        ns = statistics.median(row["ns_per_particle_step"] for row in rows)
        print(f"{r['obstacles']:9d} {r['features']:8d} {r['bins']:7d} {r['entries']:7d} "
              f"{r['touching']:8d} {ns:10.1f} {rows[-1]['load']:.1f}")


if __name__ == "__main__":
    main()
