"""Neighbour-list skin study: listed pairs, list builds and CPU time per step against the
skin, on the shared settled bed and on the flowing reduced paper scene.

    .venv/bin/python benchmarks/dem_skin.py [--skins 0.05 0.1 0.15 0.2 0.3 0.4] [--rounds 2]

Skins are fractions of the largest particle diameter (``ParticleSystem``'s default is
``SKIN_FRACTION``). The bed is ``../shared/data/bed_10k.data.gz`` as in
``dem_throughput.py --lammps`` (10 000 spheres of 1 mm flowing on a 40 degree base), 200
warm-up then ``--steps`` timed steps; the scene is ``granflow run --preset paper-2022
--solver dem``'s defaults (4 mm parcels, inlet feeding the chute) run to ``--scene-t0``
untimed, then timed to ``--scene-t1``. One numba thread, CPU time of this process, the
skins interleaved in each round so that all see the same machine load (printed with each
figure). Prints a table (medians over rounds).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from dem_throughput import SHARED, WARM_STEPS, read_lammps_bed, shared_bed

import solvers.dem.particles as particles
from solvers import make_solver


def bed_run(bed, skin_fraction: float, steps: int) -> dict[str, float]:
    system = shared_bed(bed, 1, skin=skin_fraction * 2.0 * float(bed["radii"].max()))
    system.advance(WARM_STEPS * system.dt)
    builds = system.list_builds
    cpu = time.process_time()
    system.advance(steps * system.dt)
    cpu = time.process_time() - cpu
    return {"pairs": len(system.neighbour_pairs()) / system.n,
            "steps_per_build": steps / max(system.list_builds - builds, 1),
            "us_per_step": 1e6 * cpu / steps, "ns_per_particle_step": 1e9 * cpu / steps / system.n,
            "load": os.getloadavg()[0]}


def scene_run(skin_fraction: float, t0: float, t1: float) -> dict[str, float]:
    particles.SKIN_FRACTION = skin_fraction
    solver = make_solver("dem", "paper-2022", {"threads": 1})
    solver.step(t0)
    system = solver.system
    builds, steps = system.list_builds, round((t1 - t0) / system.dt)
    cpu = time.process_time()
    solver.step(t1 - t0)
    cpu = time.process_time() - cpu
    return {"pairs": len(system.neighbour_pairs()) / system.n,
            "steps_per_build": steps / max(system.list_builds - builds, 1),
            "us_per_step": 1e6 * cpu / steps, "ns_per_particle_step": 1e9 * cpu / steps / system.n,
            "load": os.getloadavg()[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skins", type=float, nargs="+", default=[0.05, 0.1, 0.15, 0.2, 0.3, 0.4])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--scene-t0", type=float, default=0.1)
    parser.add_argument("--scene-t1", type=float, default=0.15)
    args = parser.parse_args()
    bed = read_lammps_bed(SHARED / "bed_10k.data.gz")
    default = particles.SKIN_FRACTION
    bed_run(bed, default, 10)  # compile outside the timings
    scene_run(default, 0.002, 0.004)
    results: dict[tuple[str, float], list[dict]] = {}
    for r in range(args.rounds):
        for skin in args.skins:
            for case in ("bed", "scene"):
                res = (bed_run(bed, skin, args.steps) if case == "bed"
                       else scene_run(skin, args.scene_t0, args.scene_t1))
                results.setdefault((case, skin), []).append(res)
                print(f"round {r + 1} {case:5s} skin {skin:.2f} d: {res['pairs']:.2f} listed "
                      f"pairs/particle, {res['steps_per_build']:.1f} steps/build, "
                      f"{res['us_per_step']:.0f} CPU us/step, load {res['load']:.1f}", flush=True)
    particles.SKIN_FRACTION = default
    print("\n| case | skin (d) | listed pairs / particle | steps per list build | "
          "CPU ns per particle-step (median) | load average (1 min) |")
    print("|---|---:|---:|---:|---:|---|")
    for case in ("bed", "scene"):
        for skin in args.skins:
            rs = results[(case, skin)]
            med = {k: statistics.median(x[k] for x in rs) for k in rs[0]}
            loads = ", ".join(f"{x['load']:.1f}" for x in rs)
            print(f"| {case} | {skin:.2f} | {med['pairs']:.2f} | {med['steps_per_build']:.1f} | "
                  f"{med['ns_per_particle_step']:.0f} | {loads} |")


if __name__ == "__main__":
    main()
