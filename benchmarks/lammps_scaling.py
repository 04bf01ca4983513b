"""Strong scaling of the lammps kind, 1 -> 2 ranks, and the particle-resolved paper scene on a cluster.

Side by side in one process:

1. the reduced paper scene (``paper-2022``, the DEM kind's default knobs, seed 1) through the
   ``lammps`` kind on 1 and on 2 ranks, timed over the window ``--t-from`` .. ``--t-end``
   (the domain filled): particle-steps per second in total and per rank, the 2-rank
   parallel efficiency, the driver's share (inlet feed, dumps, coarse-graining, frames,
   Python) of the time spent in LAMMPS;
2. the shared 10 000-sphere bed (``../shared/data``: 1 mm, Table I material at full
   stiffness, dt = 0.2 t_R, LAMMPS's own input, through the kind's launcher) on 1 and 2
   ranks: the per-rank throughput of the paper's particles and its 2-rank efficiency;
3. the extrapolation to the particle-resolved paper scene on 16, 64 and 256 ranks (model in
   :func:`extrapolate`).

The ``uptime`` load is recorded before and after every run (the machine is shared).
Results go to ``benchmarks/results/lammps_scaling.json``; ``--report`` reprints them.

    python benchmarks/lammps_scaling.py                     # about 5 min on a quiet machine
    python benchmarks/lammps_scaling.py --t-end 0.06 --t-from 0.04 --bed-steps 200   # smoke run
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from solvers import load_scene, make_solver
from solvers.dem.contact import rayleigh_time
from solvers.dem.cost import expected_parcels
from solvers.lammps.config import LammpsConfig

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
RESULTS = Path(__file__).parent / "results"
PAPER_CONFIG = {"particle_scale": 1, "stiffness_scale": 1, "fidelity": "full"}
CUTOFF_M = 1.2e-3
"""Neighbour cutoff of the 1 mm spheres, d + skin (m): the ghost band around a rank."""
PAPER_AREA_M2 = 0.33 * 0.2
"""The paper scene's domain, x_min..x_max by the chute width (m^2), decomposed in x and y."""
BED_SPAN_M = (0.030, 0.024)
BED_PERIODIC = (False, True)
"""The bed's extent in x and y (m) and which of them is periodic (``in.side_by_side``)."""


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def scene_window(ranks: int, t_from: float, t_end: float, seed: int) -> dict:
    """The reduced paper scene through the lammps kind on ``ranks``, timed over t_from..t_end."""
    scene = load_scene("paper-2022").model_copy(update={"t_end": t_end})
    load_before = _load()
    solver = make_solver("lammps", scene, {"ranks": ranks})
    try:
        solver.reset(seed=seed)
        dt = solver.describe()["dt_s"]
        frame = scene.output_interval
        n_frames = int(round(t_end / frame))
        first = int(round(t_from / frame))
        particle_steps = 0.0
        n_now = solver.diagnostics()["n_simulated"]
        start = lammps0 = driver0 = None
        for k in range(n_frames):
            if k == first:
                start = time.perf_counter()
                lammps0, driver0 = solver.timings["lammps_s"], solver.timings["driver_s"]
            solver.step(frame)
            n_next = solver.diagnostics()["n_simulated"]
            if k >= first:
                particle_steps += 0.5 * (n_now + n_next) * frame / dt
            n_now = n_next
        wall = time.perf_counter() - start
        lammps_s = solver.timings["lammps_s"] - lammps0
        driver_s = solver.timings["driver_s"] - driver0
        n_domain = solver.diagnostics()["n_particles"]
    finally:
        solver.close()
    return {"ranks": ranks, "t_from": t_from, "t_end": t_end, "wall_s": wall,
            "lammps_s": lammps_s, "driver_s": driver_s, "particle_steps": particle_steps,
            "n_end": n_now, "n_domain_end": n_domain, "dt_s": dt, "load_before": load_before, "load_after": _load()}


def bed(ranks: int, steps: int) -> dict:
    """The shared bed on ``ranks`` with LAMMPS's own input (200 warm-up steps, then
    ``steps`` timed by LAMMPS's loop time)."""
    launch = LammpsConfig(ranks=ranks).launch_command()
    load_before = _load()
    with tempfile.TemporaryDirectory(prefix="granflow-bed-") as tmp:
        data = Path(tmp) / "bed_10k.data"
        with gzip.open(SHARED / "bed_10k.data.gz", "rb") as src, data.open("wb") as dst:
            shutil.copyfileobj(src, dst)
        out = subprocess.run(
            [*launch, "-in", str(SHARED / "in.side_by_side"), "-var", "matfile",
             str(SHARED / "material.lmp"), "-var", "data", str(data), "-var", "nwarm", "200",
             "-var", "nbench", str(steps)],
            cwd=tmp, capture_output=True, text=True, check=True).stdout
    loops = re.findall(r"Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                       out)
    loop_s, procs, n_steps, atoms = loops[-1]
    if int(procs) != ranks:
        raise RuntimeError(f"LAMMPS ran on {procs} procs, asked for {ranks}")
    grid = [int(g) for g in re.search(r"(\d+) by (\d+) by (\d+) MPI processor grid", out).groups()]
    return {"ranks": ranks, "loop_s": float(loop_s), "steps": int(n_steps), "atoms": int(atoms),
            "particle_steps": int(n_steps) * int(atoms), "grid": grid,
            "ghost_share": bed_ghost_share(grid), "load_before": load_before,
            "load_after": _load()}


def bed_ghost_share(grid: list[int]) -> float:
    """Ghost band over owned area added by splitting the bed on ``grid`` (ranks in x, y, z):
    per split direction, the cut faces of a rank (2 if periodic, else 2 (n - 1) / n on
    average) times the cutoff over the rank's extent."""
    share = 0.0
    for n, span, periodic in zip(grid[:2], BED_SPAN_M, BED_PERIODIC, strict=True):
        if n > 1:
            faces = 2.0 if periodic else 2.0 * (n - 1) / n
            share += faces * CUTOFF_M / (span / n)
    return share


def paper_particle_steps(reduced_n: float) -> dict:
    """Particle-steps of the particle-resolved paper scene (``PAPER_CONFIG``), s = N dt_on / dt.

    N is the parcels in the domain at steady inflow: the solvers' cost estimate (the inlet's
    solid volume flux held for the transit time over the chute, an upper bound: the flow
    thins as it accelerates) and that estimate scaled by what the reduced scene actually
    holds (``reduced_n`` against its own estimate). The run-up and the run-out are taken as
    linear ramps over the same transit time, so the integral of N over the run is N x the
    inlet-on time (1.0 s); dt = 0.2 t_R of the 1 mm sphere."""
    scene = load_scene("paper-2022")
    reduced_estimate = expected_parcels(scene, LammpsConfig())
    n_hi = expected_parcels(scene, LammpsConfig(**PAPER_CONFIG))
    n_lo = n_hi * min(1.0, reduced_n / reduced_estimate)
    m = scene.material
    dt = 0.2 * rayleigh_time(0.5 * m.diameter, m.density, m.youngs_modulus, m.poisson_ratio)
    t_on = next((s.t for s in scene.inlet_schedule if not s.on), scene.t_end)
    return {"n_lo": n_lo, "n_hi": n_hi, "dt_s": dt, "t_on_s": t_on, "steps": scene.t_end / dt,
            "particle_steps_lo": n_lo * t_on / dt, "particle_steps_hi": n_hi * t_on / dt}


def ghost_share(ranks: int) -> float:
    """Ghost band over owned area of one rank's square of the paper domain: 4 c / s."""
    return 4.0 * CUTOFF_M / math.sqrt(PAPER_AREA_M2 / ranks)


def extrapolate(per_rank: float, bed_efficiency: float, bed_ghost: float, imbalance: float,
                particle_steps: float, ranks: int) -> dict:
    """Wall time of ``particle_steps`` on ``ranks``: particle_steps / (ranks x per_rank x e).

    e = imbalance / (1 + alpha g(P)) with g the ghost share of a rank's square
    (:func:`ghost_share`) and alpha calibrated on the measured bed: its 2-rank efficiency
    e_2 with ghost share g_2 gives alpha = (1 / e_2 - 1) / g_2 (communication and the
    duplicated ghost pairs grow with the ghost band). ``imbalance`` is the assumed load
    balance of the flow (vacuum behind the cylinder, the shock, the inlet zone)."""
    alpha = max(0.0, (1.0 / bed_efficiency - 1.0) / bed_ghost)
    e = imbalance / (1.0 + alpha * ghost_share(ranks))
    return {"ranks": ranks, "alpha": alpha, "efficiency": e,
            "wall_s": particle_steps / (ranks * per_rank * e)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-from", type=float, default=0.3, help="start of the timed window, s")
    parser.add_argument("--t-end", type=float, default=0.4, help="end of the timed window, s")
    parser.add_argument("--bed-steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--imbalance", type=float, default=0.85,
                        help="assumed load balance of the paper scene on many ranks")
    parser.add_argument("--report", action="store_true", help="only print the saved results")
    parser.add_argument("--name", default="lammps_scaling", help="results file name")
    args = parser.parse_args()
    out = RESULTS / f"{args.name}.json"
    if args.report:
        report(json.loads(out.read_text()))
        return
    if not 0.0 <= args.t_from < args.t_end:
        parser.error("need 0 <= --t-from < --t-end")
    results = {"args": vars(args), "scene": [], "bed": []}
    for ranks in (1, 2):
        print(f"reduced paper scene, {ranks} rank(s), to {args.t_end} s (load {_load()}) ...",
              flush=True)
        results["scene"].append(scene_window(ranks, args.t_from, args.t_end, args.seed))
    for ranks in (1, 2):
        print(f"bed, {ranks} rank(s), {args.bed_steps} steps (load {_load()}) ...", flush=True)
        results["bed"].append(bed(ranks, args.bed_steps))
    RESULTS.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    report(results)
    print(f"wrote {out}")


def report(results: dict) -> None:
    """The tables: scene and bed throughput per rank, efficiency, driver share, load; the
    paper scene's particle-steps and its extrapolated wall time."""
    print("\nload = 1/5/15-min averages on 2 cores (shared machine)")
    print(f"{'run':<24} {'ranks':>5} {'wall s':>7} {'M ps/s':>7} {'per rank':>8} {'eff':>5} "
          f"{'driver %':>8}  load before -> after")
    scene = results["scene"]
    base = scene[0]["particle_steps"] / scene[0]["wall_s"]
    for r in scene:
        rate = r["particle_steps"] / r["wall_s"]
        print(f"{'reduced scene ' + format(r['t_from'], 'g') + '-' + format(r['t_end'], 'g') + ' s':<24} "
              f"{r['ranks']:>5} {r['wall_s']:7.1f} {rate / 1e6:7.3f} {rate / r['ranks'] / 1e6:8.3f} "
              f"{rate / base / r['ranks']:5.2f} {100 * r['driver_s'] / r['lammps_s']:8.1f}  "
              f"{r['load_before']} -> {r['load_after']}")
    beds = results["bed"]
    bed_base = beds[0]["particle_steps"] / beds[0]["loop_s"]
    for r in beds:
        rate = r["particle_steps"] / r["loop_s"]
        print(f"{'bed ' + str(r['atoms']) + ' x ' + str(r['steps']) + ' steps':<24} {r['ranks']:>5} "
              f"{r['loop_s']:7.1f} {rate / 1e6:7.3f} {rate / r['ranks'] / 1e6:8.3f} "
              f"{rate / bed_base / r['ranks']:5.2f} {'-':>8}  {r['load_before']} -> {r['load_after']}")
    print(f"reduced scene at {scene[0]['t_end']:g} s: {scene[0]['n_end']:.0f} parcels simulated, "
          f"{scene[0]['n_domain_end']:.0f} in the domain, dt = {scene[0]['dt_s'] * 1e6:.1f} us")

    bed_eff = beds[1]["particle_steps"] / beds[1]["loop_s"] / bed_base / 2
    bed_ghost = beds[1]["ghost_share"]
    paper = paper_particle_steps(scene[0]["n_domain_end"])
    imbalance = results["args"]["imbalance"]
    print(f"\nparticle-resolved paper scene ({PAPER_CONFIG}): {paper['n_lo'] / 1e6:.2f}-"
          f"{paper['n_hi'] / 1e6:.2f} M particles in the domain, dt = {paper['dt_s'] * 1e6:.2f} us, "
          f"{paper['steps']:.0f} steps to 1.3 s, inlet on {paper['t_on_s']:g} s: "
          f"{paper['particle_steps_lo']:.2e}-{paper['particle_steps_hi']:.2e} particle-steps")
    print(f"model: per-rank throughput of the bed on 1 rank ({bed_base / 1e6:.2f} M ps/s), "
          f"e(P) = {imbalance:g} / (1 + alpha 4c/s), alpha from the bed's 2-rank efficiency "
          f"{bed_eff:.2f} at ghost share {bed_ghost:.3f} (grid {beds[1]['grid']})")
    print(f"{'ranks':>5} {'parts/rank':>10} {'s mm':>5} {'e(P)':>5} {'wall time':>22}")
    for ranks in (16, 64, 256):
        lo = extrapolate(bed_base, bed_eff, bed_ghost, imbalance, paper["particle_steps_lo"], ranks)
        hi = extrapolate(bed_base, bed_eff, bed_ghost, imbalance, paper["particle_steps_hi"], ranks)
        side = 1e3 * math.sqrt(PAPER_AREA_M2 / ranks)
        print(f"{ranks:>5} {paper['n_hi'] / ranks:10.0f} {side:5.0f} {lo['efficiency']:5.2f} "
              f"{lo['wall_s'] / 60:8.1f}-{hi['wall_s'] / 60:.1f} min")


if __name__ == "__main__":
    main()
