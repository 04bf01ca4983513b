"""CPU time of the DEM's two force passes on the shared bed, optionally A/B against other
granflow checkouts, interleaved.

    .venv/bin/python benchmarks/dem_force_passes.py [--against ../other-checkout ...] [--rounds 3]

The settled bed ``../shared/data/bed_10k.data.gz`` (as in ``dem_throughput.py --lammps``:
10 000 spheres of 1 mm, skin 0.2 mm) is advanced 200 steps by the first checkout and its
state (checkpoint layout, format 2) handed to every checkout, so all time the same
contacts: each restores it, then times ``--reps`` calls of the pair pass
(``kernels.pair_forces``) and of the particle pass (``kernels.particle_forces`` without
the kick) on one numba thread, then ``--steps`` whole steps from the same state, CPU time
of the process. The checkouts run one after the
other in fresh processes, ``--rounds`` times, so that they see the same machine load
(printed with each figure). Prints one line per run and the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(state_file: Path, reps: int, steps: int) -> dict[str, float]:
    """Time the force passes of this process's granflow on the saved state."""
    import numba
    from dem_throughput import SHARED, read_lammps_bed, shared_bed

    from solvers.dem import kernels as K

    numba.set_num_threads(1)
    system = shared_bed(read_lammps_bed(SHARED / "bed_10k.data.gz"), 1)
    state = pickle.loads(state_file.read_bytes())
    system.restore(state)
    system.advance(system.dt)  # compiles; the list is rebuilt in this checkout's layout
    system.restore(state)
    system.advance(system.dt)
    p, lst, n = system.p, system.pairs, system.n
    pair = particle = 0.0
    for _ in range(reps):
        t0 = time.process_time()
        K.pair_forces(n, system.dt, p, lst, system.params)
        t1 = time.process_time()
        K.particle_forces(n, system.dt, 0.0, p, lst, system.wall_arrays, system.params)
        pair += t1 - t0
        particle += time.process_time() - t1
    touching = int((lst.touching[: lst.first[n]] != 0).sum())
    system.restore(state)
    t0 = time.process_time()
    system.advance(steps * system.dt)
    step = time.process_time() - t0
    return {"pair_ms": 1e3 * pair / reps, "particle_ms": 1e3 * particle / reps,
            "step_ms": 1e3 * step / steps, "listed": int(lst.first[n]), "touching": touching,
            "load": os.getloadavg()[0]}


def save_state(path: Path) -> None:
    from dem_throughput import SHARED, WARM_STEPS, read_lammps_bed, shared_bed

    system = shared_bed(read_lammps_bed(SHARED / "bed_10k.data.gz"), 1)
    system.advance(WARM_STEPS * system.dt)
    path.write_bytes(pickle.dumps(system.state()))


def run_in(tree: Path, *args: str) -> str:
    env = dict(os.environ, PYTHONPATH=str(tree))
    script = tree / "benchmarks" / Path(__file__).name
    if not script.exists():  # a checkout from before this script: run ours on its code
        script = Path(__file__).resolve()
    out = subprocess.run([sys.executable, str(script), *args], cwd=tree, env=env, check=True,
                         capture_output=True, text=True).stdout
    return out.strip().splitlines()[-1] if out.strip() else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, nargs="*", default=[],
                        help="other granflow checkouts to time beside this one")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--reps", type=int, default=300)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--measure", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--save-state", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.save_state:
        save_state(args.save_state)
        return
    if args.measure:
        print(json.dumps(measure(args.measure, args.reps, args.steps)))
        return
    trees = [ROOT, *(t.resolve() for t in args.against)]
    results: dict[Path, list[dict]] = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        state = Path(tmp) / "bed_state.pkl"
        run_in(ROOT, "--save-state", str(state))
        for tree in trees:  # compile outside the timings
            run_in(tree, "--measure", str(state), "--reps", "2", "--steps", "2")
        for r in range(args.rounds):
            for tree in trees:
                res = json.loads(run_in(tree, "--measure", str(state), "--reps", str(args.reps),
                                        "--steps", str(args.steps)))
                results[tree].append(res)
                print(f"round {r + 1} {tree}: pair pass {res['pair_ms']:.3f} ms, particle pass "
                      f"{res['particle_ms']:.3f} ms, whole step {res['step_ms']:.3f} ms "
                      f"({res['listed']} listed pairs, "
                      f"{res['touching']} touching), load {res['load']:.1f}", flush=True)
    print("\n| checkout | pair pass CPU ms (median) | particle pass CPU ms (median) | "
          "whole step CPU ms (median) | loads |")
    print("|---|---:|---:|---:|---|")
    for tree, rs in results.items():
        loads = ", ".join(f"{x['load']:.1f}" for x in rs)
        print(f"| {tree} | {statistics.median(x['pair_ms'] for x in rs):.3f} | "
              f"{statistics.median(x['particle_ms'] for x in rs):.3f} | "
              f"{statistics.median(x['step_ms'] for x in rs):.3f} | {loads} |")


if __name__ == "__main__":
    main()
