"""The speed-accuracy study's cases (``benchmarks/speed_accuracy.py``): what each case runs and
running it, one case per process, cached as JSON under ``benchmarks/results/speed_accuracy/``.

The lowest module of the study: it imports none of the others (``speed_accuracy_analysis``
reads the results, ``speed_accuracy_report`` writes the report)."""

from __future__ import annotations

import fnmatch
import json
import os
import resource
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "speed_accuracy"
ENTRY = Path(__file__).with_name("speed_accuracy.py")
"""The study's command line, which runs one case with ``--case ID``."""
FRAME = 0.01
"""Simulated seconds between recorded frames."""
STEADY = (0.9, 1.0)
"""Window (s) over which the steady diagnostics are averaged."""
T_END = 1.3
THREADS = 1
"""numba threads of every case: on a shared two-core machine parallel loops wait for their
slowest thread, so one thread gives the steadiest and most comparable timings."""
CHEAP_DX = 2e-3
CHEAP_REPEATS = 3
"""Continuum cases with dx >= CHEAP_DX (seconds each) are timed CHEAP_REPEATS times and keep the
fastest (CPU time): single runs of a second or two vary by about 10 % on the shared machine."""
PAIR_REPEATS = 5
"""Runs of each fidelity in a side-by-side ``pair-*`` case (alternating; the fastest of each kept)."""
DEM_BASELINE = {"particle_scale": 4.0, "stiffness_scale": 0.1, "dt_fraction": 0.2, "threads": THREADS}
"""The DEM defaults (4 mm parcels, E / 10, dt 0.2 Rayleigh times); each knob is varied one at a
time from it on the whole width (``fidelity="full"``, what the default ``"auto"`` runs on this
scene) and on the half domain (``fidelity="half"``, the cheapest model)."""
DEM_FIDELITIES = ("full", "half")
DEM_KNOBS = (("particle_scale", (6.0, 3.0)), ("stiffness_scale", (0.03, 0.3)), ("dt_fraction", (0.4, 0.5)))
DEM_FINE_SCALE = 2.0
"""particle_scale of the coarse reference (8 times the baseline's parcels, whole width): the
DEM reference while the particle-resolved run's summary is absent."""
DEM_FINE = {
    "particle_scale-2": {"particle_scale": DEM_FINE_SCALE, "max_particles": 600_000},
    "particle_scale-2-stiffness_scale-0.03": {"particle_scale": DEM_FINE_SCALE, "stiffness_scale": 0.03,
                                              "max_particles": 600_000},
    "particle_scale-1.5": {"particle_scale": 1.5, "max_particles": 1_200_000},
    "particle_scale-1.5-dt_fraction-0.4": {"particle_scale": 1.5, "dt_fraction": 0.4, "max_particles": 1_200_000},
}
"""Fine parcel models run on the whole width only, nearest to the particle-resolved run: the
baseline with these changes. Their capacities: the solver expects about 240 000 parcels of
2 mm and 570 000 of 1.5 mm in the domain (the default capacity, 200 000, is refused by name)."""
DEM_SEEDS = (1, 2)
"""Inlet seeds of the repeated whole-width baseline (the baseline itself is seed 0)."""
DEM_FINE_REPEATED = "particle_scale-1.5-dt_fraction-0.4"
DEM_FINE_SEEDS = (1,)
"""The fine case run again with these inlet seeds (about 50 CPU min each): its spread beside
its error."""


def _continuum_cases() -> dict[str, dict]:
    cases = {}
    for dx_mm in (4.0, 2.0, 1.0, 0.5):
        for limiter in ("minmod", "mc"):
            for fidelity in ("auto", "full"):
                cases[f"continuum-dx{dx_mm:g}-{limiter}-{fidelity}"] = {
                    "solver": "continuum",
                    "config": {"dx": dx_mm * 1e-3, "limiter": limiter, "fidelity": fidelity,
                               "threads": THREADS}}
    return cases


def _dem_cases() -> dict[str, dict]:
    """``dem-<fidelity>-baseline`` and ``dem-<fidelity>-<knob>-<value>``, the whole width first,
    the finer parcels on the whole width, then the whole-width baseline and ``DEM_FINE_REPEATED``
    again with other inlet seeds (the run-to-run spread)."""
    cases = {}
    for fidelity in DEM_FIDELITIES:
        base = {**DEM_BASELINE, "fidelity": fidelity}
        cases[f"dem-{fidelity}-baseline"] = {"solver": "dem", "config": base}
        for knob, values in DEM_KNOBS:
            for value in values:
                cases[f"dem-{fidelity}-{knob}-{value:g}"] = {"solver": "dem", "config": {**base, knob: value}}
    for name, changes in DEM_FINE.items():
        cases[f"dem-full-{name}"] = {"solver": "dem", "config": {**DEM_BASELINE, "fidelity": "full", **changes}}
    for seed in DEM_SEEDS:
        cases[f"dem-full-baseline-seed{seed}"] = {"solver": "dem", "seed": seed,
                                                  "config": {**DEM_BASELINE, "fidelity": "full"}}
    for seed in DEM_FINE_SEEDS:
        cases[f"dem-full-{DEM_FINE_REPEATED}-seed{seed}"] = {
            "solver": "dem", "seed": seed,
            "config": {**DEM_BASELINE, "fidelity": "full", **DEM_FINE[DEM_FINE_REPEATED]}}
    return cases


def _reduction_cases() -> dict[str, dict]:
    """The 1D reduction: the obstacle-free paper chute, one row against the whole 2D grid."""
    return {f"reduction-1d-{fidelity}": {
        "solver": "continuum", "scene": "paper-2022-no-obstacle",
        "config": {"dx": 2e-3, "limiter": "minmod", "fidelity": fidelity, "threads": THREADS}}
        for fidelity in ("auto", "full")}


def _pair_cases() -> dict[str, dict]:
    """auto and full timed side by side in one process (the cheap grids), for the speed-up."""
    return {f"pair-dx{dx_mm:g}-{limiter}": {
        "solver": "continuum", "pair": True,
        "config": {"dx": dx_mm * 1e-3, "limiter": limiter, "threads": THREADS}}
        for dx_mm in (4.0, 2.0) for limiter in ("minmod", "mc")}


CASES = {**_continuum_cases(), **_dem_cases(), **_reduction_cases(), **_pair_cases()}
"""Case id -> solver kind and config, in the order they run (cheap and coarse first; the
0.5 mm continuum runs go last)."""
ORDER = sorted(CASES, key=lambda c: (c.startswith("continuum-dx0.5"), not c.startswith("continuum")))
COARSE_DEM_REFERENCE = f"dem-full-particle_scale-{DEM_FINE_SCALE:g}"
"""The finest DEM of the study (parcels of 2 mm on the whole width; the paper's particles are
1 mm): the DEM reference until the particle-resolved run's summary exists (if it has not run,
the finest whole-width case cached, see ``coarse_dem_reference``)."""


def run_case(case_id: str) -> dict:
    """Run one case from t = 0 to T_END, recording diagnostics every FRAME seconds."""
    from solvers import make_solver
    from solvers.diagnostics import flow_diagnostics

    case = CASES[case_id]
    kind, config, scene = case["solver"], case["config"], case.get("scene", "paper-2022")
    if case.get("pair"):
        return run_pair(case_id, scene, config)
    warm = dict(config, dx=8e-3) if kind == "continuum" else dict(config, particle_scale=10.0)
    make_solver(kind, scene, warm).step(0.02)  # compile (or load) the kernels
    load_before = os.getloadavg()
    wall = cpu = 0.0
    start, cpu_start = time.perf_counter(), time.process_time()
    solver = make_solver(kind, scene, config)
    if "seed" in case:
        solver.reset(seed=case["seed"])
    wall += time.perf_counter() - start
    cpu += time.process_time() - cpu_start
    frames: list[dict] = []
    sums = 0.0  # running sum of (h, h u, h v) over the steady window
    n_steady = 0
    n_frames = round(T_END / FRAME)
    for k in range(1, n_frames + 1):
        start, cpu_start = time.perf_counter(), time.process_time()
        obs = solver.step(k * FRAME - solver.t)
        wall += time.perf_counter() - start
        cpu += time.process_time() - cpu_start
        diag = solver.diagnostics()
        frames.append({"t": round(solver.t, 6), **{key: float(val) for key, val in diag.items()}})
        if STEADY[0] - 1e-9 <= obs.t <= STEADY[1] + 1e-9:
            sums = sums + np.stack([obs.h, obs.h * obs.u, obs.h * obs.v])
            n_steady += 1
    h, m, n = sums / n_steady
    safe = np.where(h > 0.0, h, 1.0)
    mean_field = flow_diagnostics(h, np.where(h > 0.0, m / safe, 0.0), np.where(h > 0.0, n / safe, 0.0),
                                  obs.x, obs.y, obs.solid, solver.scene)
    runs = [(cpu, wall)]
    if kind == "continuum" and config["dx"] >= CHEAP_DX:
        runs += [_timed_rerun(kind, scene, config) for _ in range(CHEAP_REPEATS - 1)]
    cpu, wall = min(runs)
    work = {"steps": solver.steps, "cell_updates": solver.cell_updates} if kind == "continuum" else {
        "steps": round(T_END / solver.system.dt),
        "particle_steps": float(sum(f["n_simulated"] for f in frames) / len(frames)
                                * T_END / solver.system.dt)}
    return {
        "case": case_id, "solver": kind, "config": config, "seed": case.get("seed", 0), "wall_s": wall, "cpu_s": cpu,
        "cpu_s_runs": [r[0] for r in runs],
        "simulated_s": T_END, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "load_average_before": load_before, "load_average_after": os.getloadavg(),
        "describe": json.loads(json.dumps(solver.describe(), default=str)), "frames": frames,
        "mean_field": {key: float(val) for key, val in mean_field.items()},
        "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"), "commit": source_commit(),
        **work,
    }


def run_pair(case_id: str, scene: str, config: dict) -> dict:
    """CPU s of fidelity auto and full, alternating, PAIR_REPEATS times each, frame by frame."""
    from solvers import make_solver

    make_solver("continuum", scene, dict(config, dx=8e-3)).step(0.02)  # compile (or load)
    load_before = os.getloadavg()
    cpu: dict[str, list[float]] = {"auto": [], "full": []}
    for rep in range(PAIR_REPEATS):
        for fidelity in ("auto", "full") if rep % 2 == 0 else ("full", "auto"):
            cpu[fidelity].append(_timed_rerun("continuum", scene, dict(config, fidelity=fidelity))[0])
    return {"case": case_id, "solver": "continuum", "config": config, "cpu_auto": cpu["auto"],
            "cpu_full": cpu["full"], "load_average_before": load_before,
            "load_average_after": os.getloadavg(),
            "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"), "commit": source_commit()}


def _timed_rerun(kind: str, scene: str, config: dict) -> tuple[float, float]:
    """(CPU s, wall s) of the same run again, stepping frame by frame without diagnostics."""
    from solvers import make_solver

    start, cpu_start = time.perf_counter(), time.process_time()
    solver = make_solver(kind, scene, config)
    for k in range(1, round(T_END / FRAME) + 1):
        solver.step(k * FRAME - solver.t)
    return time.process_time() - cpu_start, time.perf_counter() - start


def source_commit() -> str:
    """The git commit the solvers ran at, with "+modified" when solvers/ had local changes."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    return head + ("+modified" if git("status", "--porcelain", "solvers") else "")


def run_cases_in_processes(script: str, cases, results: Path, pattern: str = "*",
                           timeout_s: float = 3600.0) -> None:
    """Run every case id of ``cases`` matching ``pattern`` and not yet cached in ``results``
    as ``python script --case ID`` in its own process (its last stdout line is the result's
    JSON, with ``cpu_s``), caching it as ``results/ID.json``. For the studies beside this one."""
    results.mkdir(parents=True, exist_ok=True)
    for case_id in cases:
        path = results / f"{case_id}.json"
        if path.exists() or not fnmatch.fnmatch(case_id, pattern):
            continue
        print(f"running {case_id} ...", flush=True)
        out = subprocess.run([sys.executable, script, "--case", case_id], check=True,
                             capture_output=True, text=True, timeout=timeout_s).stdout
        result = json.loads(out.strip().splitlines()[-1])
        path.write_text(json.dumps(result))
        print(f"  {result['cpu_s']:.1f} s CPU", flush=True)


def load_cached(cases, results: Path) -> dict[str, dict]:
    """The cached results of ``cases`` in ``results`` (cases not run are left out)."""
    return {c: json.loads((results / f"{c}.json").read_text()) for c in cases
            if (results / f"{c}.json").exists()}


def run_missing(pattern: str, timeout_s: float) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    for case_id in ORDER:
        path = RESULTS / f"{case_id}.json"
        if path.exists() or not fnmatch.fnmatch(case_id, pattern):
            continue
        print(f"running {case_id} ...", flush=True)
        try:
            out = subprocess.run([sys.executable, str(ENTRY), "--case", case_id], check=True,
                                 capture_output=True, text=True, timeout=timeout_s).stdout
        except subprocess.CalledProcessError as err:
            print(f"  {case_id} failed:\n{err.stderr[-2000:]}", flush=True)
            continue
        except subprocess.TimeoutExpired:
            print(f"  {case_id} took longer than {timeout_s:.0f} s; skipped", flush=True)
            continue
        result = json.loads(out.strip().splitlines()[-1])
        path.write_text(json.dumps(result))
        cpu = result.get("cpu_s", sum(result.get("cpu_auto", [])) + sum(result.get("cpu_full", [])))
        print(f"  {cpu:.1f} s CPU", flush=True)


def load_results() -> dict[str, dict]:
    out = {}
    for case_id in ORDER:
        path = RESULTS / f"{case_id}.json"
        if path.exists():
            out[case_id] = json.loads(path.read_text())
    return out
