"""DEM throughput: particle-steps per second of a dense 40 degree chute bed, and the wall
time per simulated second of the reduced paper scene; with ``--lammps``, granflow and
LAMMPS side by side on the same settled bed.

    .venv/bin/python benchmarks/dem_throughput.py [--sizes 10000 40000] [--steps 300]
    .venv/bin/python benchmarks/dem_throughput.py --lammps [--rounds 3] [--lammps-bin lmp]

Beds: the paper's material (Table I, 1 mm spheres), a simple cubic stack (spacing
0.999 d, about six contacts per sphere) ten layers deep, periodic across the slope, closed
by walls up- and downslope, on a frictional base under 40 degree gravity; time step 0.2
Rayleigh times; timed after a warm-up that also compiles. Each size runs on 1 and 2 numba
threads. The paper scene runs ``granflow run --preset paper-2022 --solver dem``'s defaults
(DEMConfig()) from an empty chute to ``--scene-t``. Prints a table and writes it to the
``## DEM`` section of docs/performance.md.

``--lammps``: the shared settled bed ``../shared/data/bed_10k.data.gz`` (10 000 spheres of
1 mm, Table I material, written by LAMMPS) run by LAMMPS with ``../shared/data/
in.side_by_side`` and ``material.lmp`` (Hertz-Mindlin, walls at x = -0.5 and 30.5 mm, base
z = 0, periodic y, 40 degree gravity, dt = 0.2 Rayleigh times, skin 0.2 mm) and by
granflow's ``ParticleSystem`` on the same particles, walls, dt and skin; 200 warm-up then
``--lammps-steps`` timed steps each, on one core (1 MPI rank / 1 numba thread) and on two
(2 ranks / 2 threads), the codes interleaved in ``--rounds`` rounds so that both see the
same machine load (reported with every figure). LAMMPS is found as ``--lammps-bin``
(default ``lmp`` on PATH, else /work/bench-lammps/bin/lmp) and ``--mpirun`` next to it;
without it the comparison is skipped with a message. Writes the ``### Side by side with
LAMMPS`` part of the DEM section.
"""

from __future__ import annotations

import argparse
import gzip
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from solvers import make_solver
from solvers.dem import ParticleSystem, PlaneWall
from solvers.scene import Material

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "performance.md"
LAYERS, ACROSS = 10, 25
SHARED = ROOT.parent / "shared" / "data"
LAMMPS_VENV_BIN = Path("/work/bench-lammps/bin")
BED_WALLS_X = (-0.0005, 0.0305)   # m, in.side_by_side's xplane walls
BED_PERIOD_Y = (0.0, 0.024)       # m
BED_SKIN = 2.0e-4                 # m, in.side_by_side's neighbor skin
BED_TILT = 40.0                   # degrees
BED_G = 9.80                      # m/s^2
WARM_STEPS = 200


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


def read_lammps_bed(path: Path) -> dict[str, np.ndarray]:
    """Positions, velocities, angular velocities (n, 3), radii and densities (n,) of a
    LAMMPS ``atom_style sphere`` data file (gzip allowed), SI units, ordered by atom id."""
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        lines = f.read().splitlines()
    section, atoms, velocities = None, {}, {}
    for line in lines:
        words = line.split("#")[0].split()
        if not words:
            continue
        if words[0] in ("Atoms", "Velocities"):
            section = words[0]
            continue
        if section == "Atoms" and len(words) >= 7:
            atoms[int(words[0])] = [float(w) for w in words[2:7]]
        elif section == "Velocities" and len(words) >= 7:
            velocities[int(words[0])] = [float(w) for w in words[1:7]]
    ids = sorted(atoms)
    a = np.array([atoms[i] for i in ids])
    v = np.array([velocities.get(i, [0.0] * 6) for i in ids])
    return {"positions": a[:, 2:5], "radii": 0.5 * a[:, 0], "density": a[:, 1],
            "velocities": v[:, :3], "angular_velocities": v[:, 3:6]}


def shared_bed(bed: dict[str, np.ndarray], threads: int, skin: float = BED_SKIN) -> ParticleSystem:
    """granflow's ParticleSystem on in.side_by_side's particles, walls, gravity, dt and
    (by default) skin, m."""
    density = float(bed["density"][0])
    if not np.allclose(bed["density"], density):
        raise ValueError("the bed's spheres must share one density")
    material = Material().model_copy(update={"density": density})
    zeta = math.radians(BED_TILT)
    walls = [PlaneWall((0, 0, 0), (0, 0, 1)), PlaneWall((BED_WALLS_X[0], 0, 0), (1, 0, 0)),
             PlaneWall((BED_WALLS_X[1], 0, 0), (-1, 0, 0))]
    return ParticleSystem(bed["positions"], bed["radii"], material,
                          velocities=bed["velocities"],
                          angular_velocities=bed["angular_velocities"], walls=walls,
                          gravity=(BED_G * math.sin(zeta), 0.0, -BED_G * math.cos(zeta)),
                          periodic_y=BED_PERIOD_Y, threads=threads, skin=skin)


def granflow_on_bed(bed, threads: int, steps: int) -> dict[str, float]:
    system = shared_bed(bed, threads)
    system.advance(WARM_STEPS * system.dt)
    builds = system.list_builds
    start, cpu = time.perf_counter(), time.process_time()
    system.advance(steps * system.dt)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"rate": system.n * steps / wall, "cpu_rate": system.n * steps / cpu,
            "contacts": 2.0 * len(system.contacts()["i"]) / system.n, "dt": system.dt,
            "builds": system.list_builds - builds, "load": os.getloadavg()[0]}


def find_lammps(lmp: str | None, mpirun: str | None) -> tuple[str, str] | None:
    """(lmp, mpirun) executables, or None when LAMMPS is not installed."""
    lmp = lmp or shutil.which("lmp") or (str(LAMMPS_VENV_BIN / "lmp")
                                         if (LAMMPS_VENV_BIN / "lmp").exists() else None)
    if lmp is None or shutil.which(lmp) is None:
        return None
    here = Path(shutil.which(lmp)).parent / "mpirun"
    mpirun = mpirun or (str(here) if here.exists() else shutil.which("mpirun"))
    return (lmp, mpirun) if mpirun else None


def lammps_on_bed(lmp: str, mpirun: str, ranks: int, steps: int, work: Path) -> dict[str, float]:
    log = work / f"lmp_{ranks}.log"
    cmd = [lmp, "-in", "in.side_by_side", "-var", "matfile", "material.lmp", "-var", "data",
           "bed_10k.data", "-var", "nwarm", str(WARM_STEPS), "-var", "nbench", str(steps),
           "-log", str(log), "-screen", "none"]
    if ranks > 1:
        cmd = [mpirun, "-np", str(ranks), *cmd]
    subprocess.run(cmd, cwd=work, check=True)
    text = log.read_text()
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms",
                       text)
    seconds, procs, done, atoms = loops[-1]
    if int(procs) != ranks or int(done) != steps:
        raise RuntimeError(f"unexpected LAMMPS run in {log}: {loops[-1]}")
    thermo = re.findall(r"^\s*(\d+)\s+(\S+)\s+(\d+)\s+(\S+)\s+(\S+)\s*$", text, flags=re.M)
    dt = float(re.findall(r"^\s*timestep\s+([0-9.eE+-]+)\s*$", text, flags=re.M)[-1])
    builds = re.findall(r"Neighbor list builds = (\d+)", text)[-1]
    cpu_use = float(re.findall(r"^([0-9.]+)% CPU use with", text, flags=re.M)[-1]) / 100.0
    rate = int(atoms) * steps / float(seconds)
    return {"rate": rate, "cpu_rate": rate / (ranks * cpu_use), "contacts": float(thermo[-1][4]),
            "dt": dt, "builds": int(builds), "load": os.getloadavg()[0]}


def side_by_side(args) -> str | None:
    found = find_lammps(args.lammps_bin, args.mpirun)
    if found is None:
        print("LAMMPS not found (pass --lammps-bin, or install it: python3 -m venv "
              "/work/bench-lammps && /work/bench-lammps/bin/pip install 'lammps[mpi]'); "
              "the side-by-side comparison is skipped")
        return None
    lmp, mpirun = found
    bed = read_lammps_bed(SHARED / "bed_10k.data.gz")
    shared_bed(bed, 1).advance(2 * WARM_STEPS * 6.8e-6)  # compile outside the timings
    results: dict[tuple[str, int], list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "bed_10k.data").write_bytes(gzip.decompress((SHARED / "bed_10k.data.gz").read_bytes()))
        for name in ("in.side_by_side", "material.lmp"):
            shutil.copy(SHARED / name, work / name)
        for r in range(args.rounds):
            for cores in (1, 2):
                for code in ("LAMMPS", "granflow"):
                    if code == "LAMMPS":
                        res = lammps_on_bed(lmp, mpirun, cores, args.lammps_steps, work)
                    else:
                        res = granflow_on_bed(bed, cores, args.lammps_steps)
                    results.setdefault((code, cores), []).append(res)
                    print(f"round {r + 1} {code:8s} {cores} core(s): {res['rate'] / 1e6:.2f} M "
                          f"particle-steps/s, {res['contacts']:.2f} contacts/particle, "
                          f"({res['cpu_rate'] / 1e6:.2f} M per CPU second), "
                          f"{res['builds']} list builds, load {res['load']:.1f}", flush=True)
    rows = []
    for cores in (1, 2):
        med = {code: statistics.median(r["rate"] for r in results[(code, cores)])
               for code in ("LAMMPS", "granflow")}
        ratios = [g["rate"] / lm["rate"] for g, lm in zip(results[("granflow", cores)],
                                                           results[("LAMMPS", cores)], strict=True)]
        for code, how in (("LAMMPS", f"{cores} MPI rank{'s' if cores > 1 else ''}"),
                          ("granflow", f"{cores} numba thread{'s' if cores > 1 else ''}")):
            rs = results[(code, cores)]
            rates = ", ".join(f"{r['rate'] / 1e6:.2f}" for r in rs)
            loads = ", ".join(f"{r['load']:.1f}" for r in rs)
            ratio = (f"{med['granflow'] / med['LAMMPS']:.2f}x (rounds: "
                     + ", ".join(f"{x:.2f}" for x in ratios) + ")") if code == "granflow" else ""
            cpu = statistics.median(r["cpu_rate"] for r in rs)
            rows.append(f"| {cores} | {code} ({how}) | {med[code] / 1e6:.2f} | {rates} | "
                        f"{cpu / 1e6:.2f} | "
                        f"{statistics.median(r['contacts'] for r in rs):.2f} | {rs[0]['dt']:.3g} | "
                        f"{statistics.median(r['builds'] for r in rs):.0f} | {loads} | {ratio} |")
    table = "\n".join([
        "| cores | code | M particle-steps/s (median) | per round | per CPU second | "
        "contacts / particle | dt (s) | list builds | load average (1 min) | granflow / LAMMPS |",
        "|---:|---|---:|---|---:|---:|---:|---:|---|---|", *rows])
    return f"""
`.venv/bin/python benchmarks/dem_throughput.py --lammps --rounds {args.rounds}` on {machine()}.
LAMMPS {lammps_version(lmp)} from PyPI (`pip install "lammps[mpi]"`, its own venv).

The shared bed `../shared/data/bed_10k.data.gz` (10 000 settled 1 mm spheres, Table I
material, flowing on a flat base at 40 degrees), LAMMPS with `in.side_by_side` +
`material.lmp` and granflow's `ParticleSystem` with the same particles, walls (x = -0.5 and
30.5 mm, base z = 0), periodic y (24 mm), gravity, dt and neighbour skin (0.2 mm);
{WARM_STEPS} warm-up then {args.lammps_steps} timed steps each; the two codes run
alternately, {args.rounds} rounds, each figure with the load average it was measured at
(the machine is shared with other jobs, so the per-round ratios matter more than the
absolute rates). "Per CPU second" divides by the CPU time the run got (LAMMPS: loop time x
ranks x its reported CPU use; granflow: the process's CPU time), a rough load-independent
figure; the targets are on the wall-clock rates:

{table}
"""


def lammps_version(lmp: str) -> str:
    out = subprocess.run([lmp, "-h"], capture_output=True, text=True).stdout
    match = re.search(r"Simulator - (.+)", out)
    return match.group(1).strip() if match else "(version unknown)"


def write_section(text: str) -> None:
    """Replace the DEM section, keeping its side-by-side part (``--lammps`` writes that)."""
    DOCS.parent.mkdir(parents=True, exist_ok=True)
    doc = DOCS.read_text() if DOCS.exists() else "# granflow performance\n"
    kept = re.search(re.escape(SIDE_BY_SIDE) + r".*?(?=^## |\Z)", doc, flags=re.M | re.S)
    section = "## DEM\n\n" + text.strip() + "\n" + ("\n" + kept.group(0) if kept else "")
    if re.search(r"^## DEM\s*$", doc, flags=re.M):
        doc = re.sub(r"^## DEM\s*$.*?(?=^## |\Z)", section + "\n", doc, flags=re.M | re.S)
    else:
        doc = doc.rstrip("\n") + "\n\n" + section
    DOCS.write_text(doc.rstrip("\n") + "\n")


SIDE_BY_SIDE = "### Side by side with LAMMPS"


def write_side_by_side(text: str) -> None:
    """Replace (or append) the side-by-side part at the end of the DEM section."""
    doc = DOCS.read_text()
    part = SIDE_BY_SIDE + "\n\n" + text.strip() + "\n"
    if SIDE_BY_SIDE in doc:
        doc = re.sub(re.escape(SIDE_BY_SIDE) + r".*?(?=^## |^### |\Z)", part + "\n", doc,
                     flags=re.M | re.S)
    else:
        doc = re.sub(r"(^## DEM\s*$.*?)(?=^## |\Z)", lambda m: m.group(1).rstrip("\n") + "\n\n"
                     + part + "\n", doc, flags=re.M | re.S)
    DOCS.write_text(doc.rstrip("\n") + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 40_000])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--scene-t", type=float, default=0.3,
                        help="simulated time of the paper-scene run, s")
    parser.add_argument("--no-write", action="store_true", help="do not edit docs/performance.md")
    parser.add_argument("--lammps", action="store_true",
                        help="only the side-by-side run with LAMMPS on the shared bed")
    parser.add_argument("--lammps-bin", help="LAMMPS executable (default: lmp on PATH)")
    parser.add_argument("--mpirun", help="MPI launcher (default: mpirun next to lmp)")
    parser.add_argument("--lammps-steps", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.lammps:
        text = side_by_side(args)
        if text is not None:
            print(text)
            if not args.no_write:
                write_side_by_side(text)
                print(f"wrote the side-by-side part of the DEM section of {DOCS}")
        return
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
