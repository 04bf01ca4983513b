"""Speed against accuracy of both granflow solvers on the paper scene (``paper-2022``).

Every case runs the paper's 1.3 s (run-up, steady state, inlet off at 1.0 s, run-out)
in its own process (clean peak memory, kernels compiled by a warm-up run first) and
caches its result as JSON under ``benchmarks/results/speed_accuracy/``, so an
interrupted study resumes where it stopped. The report, ``docs/speed-accuracy.md``,
and its figures under ``docs/figures/`` are written from whatever is cached.

    python benchmarks/speed_accuracy.py                      # run missing cases, write the report
    python benchmarks/speed_accuracy.py --cases 'continuum-*' # only the matching cases
    python benchmarks/speed_accuracy.py --report-only        # rewrite the report from the cache

Continuum: dx in {4, 2, 1, 0.5} mm x limiter {minmod, mc} x fidelity {auto, full},
all on one numba thread (see ``THREADS``). DEM: particle_scale, stiffness_scale and
dt_fraction varied one at a time from the DEM defaults, on the whole width (what the default
fidelity="auto" runs on this scene) and on the half domain, and the whole-width baseline with
two more inlet seeds. The 1D reduction: ``paper-2022-no-obstacle`` at dx = 2 mm with fidelity
auto (one row) and full.

The DEM reference row is the particle-resolved run's summary (``benchmarks/dem_reference.py
--publish`` writes ``docs/dem-reference-summary.json``; ``--dem-reference PATH``) when it exists, else
the finest DEM case here (``COARSE_DEM_REFERENCE``); the report says which.

The steady diagnostics (h1, u1, Fr1, h2, SSD/D, vacuum length) are the mean over the
frames in [0.9, 1.0] s (every 0.01 s; the DEM is noisy, the continuum steady); the
V_pa history is compared frame by frame over the whole 1.3 s.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import platform
import re
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import dem_reference  # same directory
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "speed_accuracy"
DOC = ROOT / "docs" / "speed-accuracy.md"
FIGURES = ROOT / "docs" / "figures"
PAPER = json.loads((ROOT / "tests" / "data" / "paper_2022.json").read_text())

FRAME = 0.01
"""Simulated seconds between recorded frames."""
STEADY = (0.9, 1.0)
"""Window (s) over which the steady diagnostics are averaged."""
T_END = 1.3
QUANTITIES = ("h1", "u1", "Fr1", "h2", "ssd_over_d", "vacuum_length")
TABLE_II_KEYS = {"h1": ("h1_mm", 1e-3), "u1": ("u1_m_per_s", 1.0), "Fr1": ("Fr1", 1.0),
                 "h2": ("h2_mm", 1e-3), "ssd_over_d": ("ssd_over_diameter", 1.0)}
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
DEM_REFERENCE_SUMMARY = dem_reference.PUBLISHED_SUMMARY
"""The particle-resolved run's summary as published in git by ``benchmarks/dem_reference.py
--publish`` (``--dem-reference PATH`` reads another)."""
PARTICLE_RESOLVED = "dem-reference-1mm"
"""Case id of the particle-resolved reference row (read from its summary, not run here)."""
DEM_ALL = (*QUANTITIES, "V_pa_history")
"""The diagnostics the DEM recommendation bounds: h1, u1, Fr1, h2, SSD/D, vacuum, V_pa history."""
DEM_TOLERANCE = 0.15
"""The DEM recommendation's bound on the largest relative error against the reference."""
COARSE_DEM_REFERENCE = f"dem-full-particle_scale-{DEM_FINE_SCALE:g}"
"""The finest DEM of the study (parcels of 2 mm on the whole width; the paper's particles are
1 mm): the DEM reference until the particle-resolved run's summary exists (if it has not run,
the finest whole-width case cached, see ``coarse_dem_reference``)."""


# -- one case (in its own process) ------------------------------------------------------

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
            out = subprocess.run([sys.executable, __file__, "--case", case_id], check=True,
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


# -- analysis ----------------------------------------------------------------------------

def load_results() -> dict[str, dict]:
    out = {}
    for case_id in ORDER:
        path = RESULTS / f"{case_id}.json"
        if path.exists():
            out[case_id] = json.loads(path.read_text())
    return out


def steady(result: dict) -> dict[str, float]:
    """Steady diagnostics: for the DEM those of the field averaged over the steady window
    (single DEM frames rarely show a shock foot: parcels of 4 mm on a 2 mm grid), for the
    continuum the mean of the frames' diagnostics (NaN frames left out)."""
    rows = [f for f in result["frames"] if STEADY[0] - 1e-9 <= f["t"] <= STEADY[1] + 1e-9]
    if result["solver"] == "dem" and "mean_field" in result:
        out = {key: float(result["mean_field"].get(key, math.nan)) for key in (*QUANTITIES, "h2_theory")}
        out.update({key: float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan
                    for key in ("mass_balance", "mass_in", "h1_surface", "h2_surface")
                    for vals in [np.array([r.get(key, math.nan) for r in rows], dtype=float)]})
        return out
    out = {}
    for key in (*QUANTITIES, "h2_theory", "mass_balance", "mass_in"):
        vals = np.array([r.get(key, math.nan) for r in rows], dtype=float)
        out[key] = float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan
    return out


def frames_with_foot(result: dict) -> str:
    """How many frames of the steady window had a detectable shock foot (finite h1)."""
    rows = [f for f in result["frames"] if STEADY[0] - 1e-9 <= f["t"] <= STEADY[1] + 1e-9]
    if not all("h1" in r for r in rows):
        return "-"
    return f"{sum(math.isfinite(r['h1']) for r in rows)}/{len(rows)}"


def frame_times(result: dict) -> np.ndarray:
    return np.array([f["t"] for f in result["frames"]])


def v_pa(result: dict) -> np.ndarray:
    return np.array([f["V_pa"] for f in result["frames"]])


def rel_err(a: float, ref: float) -> float:
    """|a - ref| / |ref|; a quantity the reference has but ``a`` misses (no shock found) is 100 %."""
    if math.isfinite(ref) and ref != 0.0 and not math.isfinite(a):
        return 1.0
    if not (math.isfinite(a) and math.isfinite(ref)) or ref == 0.0:
        return math.nan
    return abs(a - ref) / abs(ref)


def errors_against(result: dict, ref: dict) -> dict[str, float]:
    """Relative errors of the steady quantities and of the V_pa history (RMS over the mean)."""
    a, b = steady(result), steady(ref)
    out = {q: rel_err(a[q], b[q]) for q in QUANTITIES}
    out["V_pa_history"] = v_pa_history_error(result, ref)
    return out


def v_pa_history_error(result: dict, ref: dict) -> float:
    """RMS(V_pa - V_pa_ref) / mean(V_pa_ref) at ``result``'s frame times within the reference's
    time span (the reference's V_pa interpolated linearly between its frames)."""
    ta, va, tb, vb = frame_times(result), v_pa(result), frame_times(ref), v_pa(ref)
    inside = (ta >= tb[0] - 1e-9) & (ta <= tb[-1] + 1e-9)
    if not inside.any():
        return math.nan
    at = np.interp(ta[inside], tb, vb)
    return float(np.sqrt(np.mean((va[inside] - at) ** 2)) / np.mean(at))


def paper_errors(result: dict) -> dict[str, float]:
    column = "continuum" if result["solver"] == "continuum" else "dem"
    col = PAPER["table_II"]["columns"].index(column)
    a = steady(result)
    return {q: rel_err(a[q], PAPER["table_II"][key][col] * scale)
            for q, (key, scale) in TABLE_II_KEYS.items()}


def headline(errors: dict[str, float], keys=("h1", "u1", "Fr1", "h2", "V_pa_history")) -> float:
    """The largest relative error over the given quantities (the Pareto ordinate)."""
    vals = [errors[k] for k in keys if k in errors and math.isfinite(errors[k])]
    return max(vals) if vals else math.nan


def observed_order(coarse: float, mid: float, fine: float) -> float:
    """p = log2(|q_coarse - q_mid| / |q_mid - q_fine|) for a grid ratio of 2."""
    d1, d2 = abs(coarse - mid), abs(mid - fine)
    if not (math.isfinite(d1) and math.isfinite(d2)) or d1 == 0.0 or d2 == 0.0:
        return math.nan
    return math.log2(d1 / d2)


def continuum_reference(results: dict[str, dict]) -> str | None:
    for dx in ("0.5", "1", "2", "4"):
        if f"continuum-dx{dx}-minmod-auto" in results:
            return f"continuum-dx{dx}-minmod-auto"
    return None


def _fmt(x: float, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def _count(x: float) -> str:
    """A whole number, or '-' when unknown."""
    return f"{x:.0f}" if math.isfinite(x) else "-"


def _seconds(x: float) -> str:
    """A duration in s: two significant digits below 10 s, whole seconds above."""
    return f"{x:.2g}" if x < 10.0 else f"{x:.0f}"


def _pct(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{100 * x:.0f} %" if x >= 0.1 else f"{100 * x:.2g} %"


# -- report --------------------------------------------------------------------------------

def _speed(result: dict) -> str:
    if result["solver"] == "continuum":
        return f"{result['cell_updates'] / result['wall_s'] / 1e6:.2f} M cell-updates/s"
    return f"{result['particle_steps'] / result['wall_s'] / 1e6:.2f} M particle-steps/s"


def continuum_section(results: dict[str, dict]) -> list[str]:
    cont = {k: v for k, v in results.items() if k.startswith("continuum")}
    if not cont:
        return ["No continuum case has finished yet."]
    ref_id = continuum_reference(results)
    ref = results[ref_id]
    lines = [
        f"Reference: `{ref_id}` (the finest run). Errors are relative: |q - q_ref| / |q_ref| for "
        "the steady quantities (mean over 0.9-1.0 s), RMS(V_pa - V_pa_ref) / mean(V_pa_ref) "
        "over the 131 frames of 0-1.3 s for the V_pa history. Cell updates count the cells "
        "actually computed (auto computes the half domain, skips dry cells and computes the "
        "uniform inflow on one row).", "",
        "| case | mode | wall s | CPU s | M cell-updates/s | peak RSS MB | h1 mm | u1 m/s | Fr1 | h2 mm "
        "| SSD/D | vacuum mm | err h1 | err u1 | err Fr1 | err h2 | err SSD | err vacuum | err V_pa(t) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for case_id, r in cont.items():
        s, e = steady(r), errors_against(r, ref)
        lines.append(
            f"| {case_id} | {r['describe']['mode']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
            f"{r['cell_updates'] / r['wall_s'] / 1e6:.2f} | {r['peak_rss_mb']:.0f} | "
            f"{s['h1'] * 1e3:.2f} | {s['u1']:.3f} | {s['Fr1']:.2f} | {s['h2'] * 1e3:.1f} | "
            f"{s['ssd_over_d']:.3f} | {s['vacuum_length'] * 1e3:.1f} | "
            + " | ".join("ref" if case_id == ref_id else _pct(e[q])
                         for q in (*QUANTITIES, "V_pa_history")) + " |")
    lines += ["", "### Observed order of convergence", "",
              "p = log2(|q(2 dx) - q(dx)| / |q(dx) - q(dx/2)|) from three grids (fidelity auto). "
              "A jump captured on a grid converges at first order at best; values far from "
              "1-2 or negative mean the differences are not yet in the asymptotic range "
              "(or are at the round-off of a diagnostic read on cell centres).", "",
              "| limiter | grids (mm) | " + " | ".join(QUANTITIES) + " |",
              "|---|---|" + "---:|" * len(QUANTITIES)]
    for limiter in ("minmod", "mc"):
        for grids in (("4", "2", "1"), ("2", "1", "0.5")):
            ids = [f"continuum-dx{g}-{limiter}-auto" for g in grids]
            if not all(i in results for i in ids):
                continue
            vals = [steady(results[i]) for i in ids]
            lines.append(f"| {limiter} | {', '.join(grids)} | " + " | ".join(
                _fmt(observed_order(*(v[q] for v in vals)), 2) for q in QUANTITIES) + " |")
    lines += ["", "h1, u1 and Fr1 are read at the foot of the jump, where the incoming flow is smooth and "
              "nearly grid-independent (their differences between grids are fractions of a percent, so "
              "their observed orders are noise); h2, the standoff distance and the vacuum length carry "
              "the grid error, each read to about one cell.", ""]
    lines += ["", "### Against the paper's Table II (continuum column)", "",
              "| case | h1 | u1 | Fr1 | h2 | SSD/D |", "|---|---:|---:|---:|---:|---:|"]
    for case_id, r in cont.items():
        e = paper_errors(r)
        lines.append(f"| {case_id} | " + " | ".join(_pct(e[q]) for q in TABLE_II_KEYS) + " |")
    return lines


def fidelity_section(results: dict[str, dict], all_results: dict[str, dict]) -> list[str]:
    lines = ["| dx mm | limiter | CPU s auto | CPU s full | speed-up (CPU) | speed-up (wall) "
             "| speed-up side by side (CPU) | cell updates auto / full | largest diagnostic difference | which |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    pairs = 0
    for dx in ("4", "2", "1", "0.5"):
        for limiter in ("minmod", "mc"):
            a, f = (results.get(f"continuum-dx{dx}-{limiter}-{fid}") for fid in ("auto", "full"))
            if not (a and f):
                continue
            pairs += 1
            diffs = errors_against(a, f)
            worst = max((k for k in diffs if math.isfinite(diffs[k])), key=lambda k: diffs[k])
            paired = side_by_side(all_results, dx, limiter)
            lines.append(f"| {dx} | {limiter} | {a['cpu_s']:.1f} | {f['cpu_s']:.1f} | "
                         f"{f['cpu_s'] / a['cpu_s']:.2f}x | {f['wall_s'] / a['wall_s']:.2f}x | "
                         f"{f'{paired:.2f}x' if paired else '-'} | "
                         f"{a['cell_updates'] / f['cell_updates']:.2f} | "
                         f"{_pct(diffs[worst])} | {worst if diffs[worst] > 0 else 'all identical'} |")
    return lines if pairs else ["No auto/full pair has finished yet."]


# -- the DEM reference -------------------------------------------------------------------

@dataclass(frozen=True)
class DemReference:
    """The DEM study's reference row and the sentence of the report that names it."""

    case_id: str | None
    """``PARTICLE_RESOLVED``, a whole-width case id (``coarse_dem_reference``) or None."""
    result: dict | None
    """The reference as a study result (a cached case, or the summary converted)."""
    source: str
    """Which reference the DEM errors are against and where it came from (for the report)."""

    @property
    def particle_resolved(self) -> bool:
        return self.case_id == PARTICLE_RESOLVED


def _shown(path: Path) -> str:
    """``path`` relative to the repository when it lies inside it, else absolute (a clone's
    parent directory is nothing the report can name)."""
    path = Path(path).resolve()
    if path.is_relative_to(ROOT):
        return str(path.relative_to(ROOT))
    return str(path)


def reference_from_summary(summary: dict, path: Path) -> dict:
    """The particle-resolved run's ``summary.json`` (``dem_reference.summarise``) as a study result.

    A summary without ``mean_field`` and ``frames`` (written before they were added) gives the
    mean of the frames' diagnostics and the V_pa history only; ``steady_from`` says which.
    Raises ValueError naming the file if it is not a reference summary or its run stopped before
    the end of the steady window."""
    try:
        frames = summary.get("frames") or [{"t": float(t), "V_pa": float(v)}
                                           for t, v in zip(summary["t"], summary["V_pa"], strict=True)]
        steady_from = "mean field" if summary.get("mean_field") else "frames"
        mean_field = summary.get("mean_field") or summary["steady"]
        cost = {key: float(summary[key]) for key in ("wall_s", "cpu_s")}
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"{path} is not a DEM reference summary (benchmarks/dem_reference.py): "
                         f"{err!r}") from err
    t_last = frames[-1]["t"] if frames else -math.inf
    if t_last < STEADY[1] - 1e-9:
        raise ValueError(f"{path}: the reference run reached only t = {t_last} s; the study needs its "
                         f"steady window {STEADY[0]}-{STEADY[1]} s")
    return {"case": PARTICLE_RESOLVED, "solver": "dem", "config": summary.get("config", {}),
            "describe": summary.get("describe", {}), "frames": frames, "mean_field": mean_field,
            "steady_from": steady_from, "simulated_s": float(summary.get("simulated_s", t_last)),
            "particle_steps": float(summary.get("particle_steps", math.nan)), "peak_rss_mb": math.nan,
            "finished_utc": summary.get("finished_utc", ""), "summary_path": str(path),
            "sessions": summary.get("sessions", []), **cost}


def _sessions_text(ref: dict) -> str:
    """``, run in N sessions on ... numba threads`` from the summary's sessions (or nothing)."""
    sessions = ref.get("sessions") or []
    if not sessions:
        return ""
    spans = ", ".join(f"to {s['t_reached']:.3g} s on {s['threads']} thread{'s' if s['threads'] != 1 else ''}"
                      for s in sessions if "t_reached" in s and s.get("threads"))
    return f", in {len(sessions)} session{'s' if len(sessions) > 1 else ''}" + (f" ({spans})" if spans else "")


def _reference_threads(ref: dict) -> str:
    """The numba thread counts of the reference's sessions, e.g. ``2`` or ``2 and 1``."""
    counts = list(dict.fromkeys(s["threads"] for s in ref.get("sessions") or [] if s.get("threads")))
    return " and ".join(str(c) for c in counts) or "?"


def coarse_dem_reference(dem_results: dict[str, dict]) -> str | None:
    """``COARSE_DEM_REFERENCE`` when cached, else the cached whole-width case with the smallest
    particle_scale (the baseline's other knobs and seed preferred), else None."""
    if COARSE_DEM_REFERENCE in dem_results:
        return COARSE_DEM_REFERENCE
    full = [(r["config"]["particle_scale"], case_id != "dem-full-baseline", case_id)
            for case_id, r in dem_results.items() if r["config"].get("fidelity") == "full"]
    return min(full)[2] if full else None


def select_dem_reference(dem_results: dict[str, dict], summary_path: Path = DEM_REFERENCE_SUMMARY
                         ) -> DemReference:
    """The particle-resolved run when its summary exists, else the study's coarse reference."""
    shown = _shown(summary_path)
    if summary_path.exists():
        ref = reference_from_summary(json.loads(summary_path.read_text()), summary_path)
        cfg = ref["config"]
        steady_how = ("the diagnostics of its 0.9-1.0 s mean field, as for every row" if ref["steady_from"] ==
                      "mean field" else "the mean of its frames' diagnostics over 0.9-1.0 s (the summary "
                      "predates the mean-field diagnostics; the other rows read their mean field)")
        return DemReference(PARTICLE_RESOLVED, ref, (
            f"**Reference: the particle-resolved run** (`{PARTICLE_RESOLVED}`, read from `{shown}`: "
            f"particle_scale {cfg.get('particle_scale', '?')}, stiffness_scale "
            f"{cfg.get('stiffness_scale', '?')}, dt_fraction {cfg.get('dt_fraction', '?')}, "
            f"fidelity {cfg.get('fidelity', '?')}, to "
            f"t = {ref['frames'][-1]['t']:.3g} s{_sessions_text(ref)}; steady values are {steady_how})."))
    coarse = coarse_dem_reference(dem_results)
    if coarse is not None:
        scale = dem_results[coarse]["config"]["particle_scale"]
        instead = "" if coarse == COARSE_DEM_REFERENCE else f" (`{COARSE_DEM_REFERENCE}` has not run)"
        return DemReference(coarse, dem_results[coarse], (
            f"**Reference: the coarse reference `{coarse}`** ({scale:g} mm parcels on the whole width, "
            f"the finest whole-width DEM of this study{instead}), **not the particle-resolved run**: its summary "
            f"`{shown}` does not exist yet. The particle-resolved run (`benchmarks/dem_reference.py`: "
            "`paper-2022`, particle_scale 1, whole width, stiffness_scale "
            f"{dem_reference.STIFFNESS_SCALE:g}, dt_fraction {dem_reference.DT_FRACTION:g}, to at least "
            "1.0 s, hours of CPU on this machine, resumable from its checkpoints) is pending; once it has "
            "published its summary (`--publish`), `python benchmarks/speed_accuracy.py --report-only` "
            "(`--dem-reference PATH` for a summary elsewhere) makes it the reference row of this section "
            "and of the DEM recommendation."))
    return DemReference(None, None, (
        f"**No DEM reference**: neither the particle-resolved run's summary `{shown}` nor a whole-width "
        "DEM case exists, so no DEM errors are given."))


# -- DEM report ----------------------------------------------------------------------------

def dem_errors(result: dict, ref: DemReference) -> dict[str, float]:
    """Errors of a DEM case against the reference (empty for the reference itself or none)."""
    if ref.result is None or result["case"] == ref.case_id:
        return {}
    return errors_against(result, ref.result)


def dem_section(dem: dict[str, dict], ref: DemReference) -> list[str]:
    if not dem:
        return ["## DEM", "", "No DEM case has finished yet."]
    rows = ({ref.case_id: ref.result} if ref.particle_resolved else {}) | dem
    lines = [
        "## DEM", "", ref.source, "",
        f"Baseline: {DEM_BASELINE} (the DEM defaults); particle_scale, stiffness_scale and dt_fraction "
        "are varied one at a time from it, on the whole width (`dem-full-*`, `fidelity=\"full\"`, what "
        "the default `\"auto\"` runs on this scene) and on the half domain (`dem-half-*`, "
        "`fidelity=\"half\"`, the lower half with a symmetry plane at y = 100 mm); the finer parcels "
        f"({', '.join(f'`dem-full-{name}`' for name in DEM_FINE)}) run on the whole width only, and "
        "a name with two knobs changes both. Steady quantities "
        "are the diagnostics of the field (h, h u, h v) averaged over the 11 frames of 0.9-1.0 s (the "
        "paper averaged 10 DEM solutions at 1.0 s); 'frames with a shock foot' says how often a single "
        "frame has one. h is the solid-equivalent depth (mass per area over rho_s), as in the continuum. "
        "Errors are |q - q_ref| / |q_ref| against the reference named above, RMS(V_pa - V_pa_ref) / "
        "mean(V_pa_ref) over the frames of 0-1.3 s that lie within the reference's run for the V_pa "
        "history; 'largest' is the largest of the "
        "seven. The paper columns compare h1, u1 and h2 with the paper's Table II DEM column on the "
        "mass-equivalent h, and h2 on the free-surface height (`surface_height`, the mean of the frames' "
        "diagnostics), the comparison `docs/validation.md` argues is like for like. Cost: CPU s of the "
        "process (one numba thread) for the 1.3 s run, construction and "
        "stepping, not the compile. The stiffness convergence study behind stiffness_scale = 0.1 and "
        "the coarse-graining measurement behind the default `cg_width` are in `docs/dem-reference.md`.", "",
        machine_line(dem), "",
        "| case | fidelity | frames with a shock foot | particles at 1 s | CPU s | CPU s per simulated s "
        "| wall s | M particle-steps per CPU s | peak RSS MB | h1 mm | u1 m/s | Fr1 | h2 mm | SSD/D "
        "| vacuum mm | err h1 | err u1 | err Fr1 | err h2 | err SSD | err vacuum | err V_pa(t) | largest "
        "| paper err h1 | paper err u1 | paper err h2 | h2 free surface mm | paper err h2 free surface |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:"
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    dem_col = PAPER["table_II"]["columns"].index("dem")
    for case_id, r in rows.items():
        s, e, p = steady(r), dem_errors(r, ref), paper_errors(r)
        n1 = next((f.get("n_particles", math.nan) for f in r["frames"] if abs(f["t"] - 1.0) < 1e-6), math.nan)
        errs = (["ref"] * (len(DEM_ALL) + 1) if case_id == ref.case_id
                else [_pct(e.get(q, math.nan)) for q in DEM_ALL] + [_pct(headline(e, keys=DEM_ALL))])
        lines.append(
            f"| {case_id} | {r['config'].get('fidelity', 'auto')} | {frames_with_foot(r)} | {_count(n1)} | "
            f"{r['cpu_s']:.0f} | {r['cpu_s'] / r['simulated_s']:.1f} | {r['wall_s']:.0f} | "
            f"{_fmt(r['particle_steps'] / r['cpu_s'] / 1e6)} | {_count(r['peak_rss_mb'])} | "
            f"{_fmt(s['h1'] * 1e3)} | {_fmt(s['u1'])} | {_fmt(s['Fr1'])} | {_fmt(s['h2'] * 1e3)} | "
            f"{_fmt(s['ssd_over_d'])} | {_fmt(s['vacuum_length'] * 1e3)} | " + " | ".join(errs)
            + f" | {_pct(p['h1'])} | {_pct(p['u1'])} | {_pct(p['h2'])} | {_fmt(s['h2_surface'] * 1e3)} | "
            f"{_pct(rel_err(s['h2_surface'], PAPER['table_II']['h2_mm'][dem_col] * 1e-3))} |")
    missing = [c for c in ORDER if c.startswith("dem-") and c not in dem]
    if missing:
        lines += ["", "Not in this report (not run): " + ", ".join(f"`{c}`" for c in missing) + "; "
                  "`python benchmarks/speed_accuracy.py --cases 'dem-*'` runs them and rewrites it."]
    reading = dem_reading(dem, ref)
    if reading:
        lines += ["", *reading]
    pareto, vpa = dem_pareto_plot(dem, ref), dem_v_pa_plot(dem, ref)
    if pareto:
        lines += ["", "### DEM cost against error", "", f"![DEM Pareto](figures/{pareto.name})", "",
                  "Left: the largest of the seven errors against the reference named above. Right: the "
                  "largest of h1, u1, Fr1 and h2 against the paper's Table II DEM column. A diagnostic "
                  "the case misses (no shock foot found) counts as a 100 % error."]
    if vpa:
        lines += ["", f"![DEM V_pa history](figures/{vpa.name})"]
    lines += ["", "### Recommendations (DEM)", "", *dem_recommendations(dem, ref), "",
              "### Headline figures (DEM)", "", *dem_headlines(dem, ref)]
    return lines


def dem_reading(dem: dict[str, dict], ref: DemReference) -> list[str]:
    """Computed remarks: the half domain against the whole width, the spread between seeds."""
    out = []
    full, half = dem.get("dem-full-baseline"), dem.get("dem-half-baseline")
    t2 = PAPER["table_II"]
    col = t2["columns"].index("dem")
    if full and half:
        d_half, d_full = steady(half), steady(full)
        out.append(
            f"Half domain against whole width at the baseline: {half['cpu_s'] / full['cpu_s']:.2f} of the CPU "
            f"time, V_pa(t) within {_pct(v_pa_history_error(half, full))}, h2 = {d_half['h2'] * 1e3:.1f} mm "
            f"and h1 = {d_half['h1'] * 1e3:.1f} mm against {d_full['h2'] * 1e3:.1f} and "
            f"{d_full['h1'] * 1e3:.1f} mm (paper DEM {t2['h2_mm'][col]:g} and {t2['h1_mm'][col]:g} mm). The "
            "half domain's symmetry plane is made of mirror-image parcels (`solvers/dem/mirror.py`): the "
            "exact mirror symmetry. A parcel cannot come closer to the plane than its radius without "
            "overlapping its own image, so the centre-line layer, on which the shock in front of the "
            "cylinder is read, still differs from the whole width's, where parcels cross the line "
            "(docs/dem-reference.md, `benchmarks/dem_symmetry.py`); its errors against the whole-width "
            "reference include that.")
    ladder = [dem[k] for k in dem if k == "dem-full-baseline" or re.fullmatch(r"dem-full-particle_scale-[\d.]+", k)]
    ladder.sort(key=lambda r: -r["config"]["particle_scale"])
    if ref.particle_resolved:
        ladder.append(ref.result)
    if len(ladder) >= 3:
        scales = " -> ".join(f"{r['config']['particle_scale']:g}" for r in ladder)
        moves = "; ".join(f"{q} " + " -> ".join(_fmt(steady(r)[q] * scale) for r in ladder) + unit
                          for q, scale, unit in (("h1", 1e3, " mm"), ("h2", 1e3, " mm"), ("u1", 1.0, " m/s"),
                                                 ("ssd_over_d", 1.0, "")))
        out += ["" if out else None, f"Under refinement on the whole width (particle_scale {scales}): {moves}."
                + ("" if ref.particle_resolved else " The steady values still move between the two finest "
                   "settings, so if the trend goes on to 1 mm the errors against the coarse reference "
                   "understate those against the particle-resolved run.")]
        out = [line for line in out if line is not None]
    for case_id, what in (("dem-full-baseline", "the whole-width baseline"),
                          (f"dem-full-{DEM_FINE_REPEATED}", f"`dem-full-{DEM_FINE_REPEATED}`")):
        seeds = [r for k, r in dem.items() if k == case_id or re.fullmatch(rf"{re.escape(case_id)}-seed\d+", k)]
        if len(seeds) < 2:
            continue
        spread = {q: max(rel_err(steady(a)[q], steady(b)[q]) for a in seeds for b in seeds if a is not b)
                  for q in QUANTITIES}
        spread["V_pa_history"] = max(v_pa_history_error(a, b) for a in seeds for b in seeds if a is not b)
        errs = [headline(dem_errors(r, ref), keys=DEM_ALL) for r in seeds] if ref.result is not None else []
        out.append("")
        out.append(
            f"Run-to-run spread: {what} with {len(seeds)} inlet seeds differs between "
            "seeds by up to " + ", ".join(f"{_pct(v)} in {q}" for q, v in spread.items()) + " (largest "
            "pairwise relative difference)"
            + (f"; its largest errors against the reference are {', '.join(_pct(e) for e in errs)}" if errs else "")
            + (": a reduced setting's error of that size against the reference is within the seed noise, not "
               "a measured effect of its knob." if case_id == "dem-full-baseline" else "."))
    return out


def scored_dem(dem: dict[str, dict], ref: DemReference, keys: tuple[str, ...],
               paper: bool = False) -> list[tuple[float, str, float]]:
    """(CPU s, case id, largest error over ``keys``) of every DEM case with a finite error
    against the reference (or the paper), the reference itself left out."""
    scored = []
    for case_id, r in dem.items():
        if case_id == ref.case_id and not paper:
            continue
        err = headline(paper_errors(r) if paper else dem_errors(r, ref), keys=keys)
        if math.isfinite(err):
            scored.append((r["cpu_s"], case_id, err))
    return scored


def cheapest_within(scored: list[tuple[float, str, float]], limit: float) -> tuple[float, str, float] | None:
    """The least-CPU entry of ``scored_dem`` whose error is within ``limit``, else None."""
    return min((entry for entry in scored if entry[2] <= limit), default=None)


def cheapest_dem(dem: dict[str, dict], ref: DemReference, limit: float, keys: tuple[str, ...],
                 paper: bool = False) -> str:
    """The cheapest DEM case (CPU s) whose largest error over ``keys`` is within ``limit``."""
    if not paper and ref.result is None:
        return "no reference"
    scored = scored_dem(dem, ref, keys, paper)
    if not scored:
        return "none measured"
    best = cheapest_within(scored, limit)
    if best:
        cpu, case_id, err = best
        return f"`{case_id}` ({_seconds(cpu)} s CPU, largest error {_pct(err)})"
    err, case_id, cpu = min((s[2], s[1], s[0]) for s in scored)
    return f"none measured within it (closest: `{case_id}`, {_pct(err)}, {_seconds(cpu)} s CPU)"


def _reference_label(ref: DemReference) -> str:
    if ref.case_id is None:
        return "no reference"
    if ref.particle_resolved:
        return f"the particle-resolved run `{PARTICLE_RESOLVED}`"
    return f"the coarse reference `{ref.case_id}` (particle-resolved run pending)"


def dem_recommendations(dem: dict[str, dict], ref: DemReference) -> list[str]:
    """The cheapest DEM setting within each tolerance, computed from the rows above."""
    label = _reference_label(ref)
    missing = [] if ref.result is None else [q for q in QUANTITIES if not math.isfinite(steady(ref.result)[q])]
    note = f" ({', '.join(missing)} not found in the reference, so not bounded)" if missing else ""
    tol = f"{100 * DEM_TOLERANCE:.0f} %"
    return [
        "| question | tolerance (largest relative error) | reference | use |", "|---|---|---|---|",
        f"| DEM within {tol} of the reference | {tol} (h1, u1, Fr1, h2, SSD/D, vacuum, V_pa history){note} "
        f"| {label} | {cheapest_dem(dem, ref, DEM_TOLERANCE, DEM_ALL)} |",
        f"| DEM shock only | {tol} (h1, u1, Fr1, h2) | {label} | "
        f"{cheapest_dem(dem, ref, DEM_TOLERANCE, ('h1', 'u1', 'Fr1', 'h2'))} |",
        f"| DEM next to the paper's DEM column | 25 % (h1, u1, Fr1, h2 on the mass-equivalent h) | paper Table II | "
        f"{cheapest_dem(dem, ref, 0.25, ('h1', 'u1', 'Fr1', 'h2'), paper=True)} |",
        "", "'Use' is the case with the least CPU time among those within the tolerance; cases and the "
        "reference are the rows of the table above.",
    ]


def dem_headlines(dem: dict[str, dict], ref: DemReference) -> list[str]:
    out = []
    for case_id, what in (("dem-full-baseline", "DEM defaults on this scene (whole width, 4 mm parcels, E / 10)"),
                          ("dem-half-baseline", "DEM half domain (4 mm parcels, E / 10)")):
        r = dem.get(case_id)
        if r is None:
            continue
        own = (f"largest error {_pct(headline(dem_errors(r, ref), keys=DEM_ALL))} against "
               f"{_reference_label(ref)}" if case_id != ref.case_id else "the study's coarse reference")
        paper = headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))
        out.append(f"- {what}: {r['cpu_s'] / r['simulated_s']:.0f} s CPU per simulated s; {own}, "
                   f"{_pct(paper)} against the paper's DEM column (h1, u1, Fr1, h2 on the mass-equivalent h).")
    if ref.particle_resolved:
        r = ref.result
        out.append(f"- The particle-resolved reference: {r['cpu_s'] / 3600:.1f} h CPU ({r['wall_s'] / 3600:.1f} h "
                   f"wall) for {r['simulated_s']:.2f} simulated s.")
        best = cheapest_within(scored_dem(dem, ref, DEM_ALL), DEM_TOLERANCE)
        if best:
            cpu, case_id, err = best
            per_s, ref_per_s = cpu / dem[case_id]["simulated_s"], r["cpu_s"] / r["simulated_s"]
            out.append(f"- The cheapest setting within {100 * DEM_TOLERANCE:.0f} % of it, `{case_id}`: "
                       f"{per_s:.0f} s CPU per simulated s on one thread against the reference's "
                       f"{ref_per_s:.0f} on {_reference_threads(r)} threads ({ref_per_s / per_s:.1f}x less "
                       f"CPU, {r['particle_steps'] / dem[case_id]['particle_steps']:.1f}x fewer particle-steps); "
                       f"largest error {_pct(err)}.")
    return out or ["No DEM case has finished yet."]


def dem_pareto_plot(dem: dict[str, dict], ref: DemReference) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = [(k, r["config"].get("fidelity", "auto"), r["cpu_s"], headline(dem_errors(r, ref), keys=DEM_ALL),
               headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))) for k, r in dem.items()]
    if not points:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, col, title in ((axes[0], 3, f"against {_reference_label(ref).replace('`', '')}"),
                           (axes[1], 4, "against the paper's Table II DEM column")):
        for fidelity, marker, colour in (("full", "s", "tab:red"), ("half", "^", "tab:orange")):
            pts = [p for p in points if p[1] == fidelity and math.isfinite(p[col])]
            if not pts:
                continue
            ax.scatter([p[2] for p in pts], [max(p[col], 1e-3) for p in pts], marker=marker, color=colour,
                       label=f"fidelity {fidelity}")
            for p in pts:
                ax.annotate(p[0].replace(f"dem-{fidelity}-", ""), (p[2], max(p[col], 1e-3)), fontsize=6,
                            xytext=(3, 2), textcoords="offset points")
        ax.axhline(DEM_TOLERANCE if col == 3 else 0.25, color="k", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU s for 1.3 simulated s (one thread, shared 2-core machine)")
        ax.set_ylabel("largest relative error" + (" (7 diagnostics)" if col == 3 else " of h1, u1, Fr1, h2"))
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / "speed_accuracy_dem_pareto.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def dem_v_pa_plot(dem: dict[str, dict], ref: DemReference) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = {k: r for k, r in dem.items() if k in ("dem-full-baseline", "dem-half-baseline",
                                                     "dem-full-particle_scale-6", "dem-full-particle_scale-3",
                                                     COARSE_DEM_REFERENCE)}
    if ref.particle_resolved:
        chosen[ref.case_id] = ref.result
    if not chosen:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for case_id, r in chosen.items():
        ax.plot(frame_times(r), v_pa(r), label=case_id + (" (reference)" if case_id == ref.case_id else ""),
                lw=1.8 if case_id == ref.case_id else 1.1, ls="-" if "half" not in case_id else "--")
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("t, s")
    ax.set_ylabel("V_pa, m/s")
    ax.set_title("DEM: mean particle speed in the domain", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / "speed_accuracy_dem_v_pa.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# -- continuum summary ----------------------------------------------------------------------

def pareto_points(results: dict[str, dict]) -> list[tuple[str, float, float, float]]:
    """Continuum cases: (case, wall s, error against the finest run, error against the paper)."""
    ref_c = continuum_reference(results)
    points = []
    for case_id, r in results.items():
        if r["solver"] != "continuum":
            continue
        # twins of the reference at its resolution have no discretisation error estimate
        known = ref_c is not None and r["config"]["dx"] != results[ref_c]["config"]["dx"]
        own = headline(errors_against(r, results[ref_c])) if known else math.nan
        points.append((case_id, r["wall_s"], own, headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))))
    return points


def pareto_plot(results: dict[str, dict]) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = pareto_points(results)
    if not points:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, col, title in ((axes[0], 2, "against the finest continuum run"),
                           (axes[1], 3, "against the paper's Table II continuum column")):
        pts = [p for p in points if math.isfinite(p[col])]
        ax.scatter([p[1] for p in pts], [max(p[col], 1e-4) for p in pts], marker="o", color="tab:blue",
                   label="continuum")
        for p in pts:
            ax.annotate(p[0].replace("continuum-", ""), (p[1], max(p[col], 1e-4)), fontsize=6,
                        xytext=(3, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time for 1.3 simulated s (shared 2-core machine), s")
        ax.set_ylabel("largest relative error of h1, u1, Fr1, h2" + (", V_pa(t)" if col == 2 else ""))
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / "speed_accuracy_pareto.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def v_pa_plot(results: dict[str, dict]) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = [k for k in results if k.endswith("-minmod-auto")]
    if not chosen:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for case_id in chosen:
        r = results[case_id]
        ax.plot(frame_times(r), v_pa(r), label=case_id, lw=1.2)
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("t, s")
    ax.set_ylabel("V_pa, m/s")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = FIGURES / "speed_accuracy_v_pa.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def recommendations(results: dict[str, dict]) -> list[str]:
    """Pick, per question, the cheapest measured continuum case within the stated error."""
    ref_id = continuum_reference(results)
    shock = ("h1", "u1", "Fr1", "h2")
    everything = (*QUANTITIES, "V_pa_history")

    def cheapest(limit: float, keys: tuple[str, ...], paper: bool) -> str:
        ok = []
        for case_id, r in results.items():
            if r["solver"] != "continuum":
                continue
            if paper:
                err = headline(paper_errors(r), keys=keys)
            elif ref_id is None or r["config"]["dx"] == results[ref_id]["config"]["dx"]:
                continue  # a twin of the reference at its resolution says nothing about its error
            else:
                err = headline(errors_against(r, results[ref_id]), keys=keys)
            if math.isfinite(err) and err <= limit:
                ok.append((r["wall_s"], case_id, err))
        if not ok:
            return "none measured within it"
        wall, case_id, err = min(ok)
        return f"`{case_id}` ({_seconds(wall)} s wall, error {_pct(err)})"

    return [
        "| question | tolerance (largest relative error) | use |", "|---|---|---|",
        f"| shock height, speed and Froude number, quick look | 5 % of the finest continuum (h1, u1, Fr1, h2) "
        f"| {cheapest(0.05, shock, False)} |",
        f"| shock, standoff, vacuum and V_pa history | 15 % of the finest continuum (all) "
        f"| {cheapest(0.15, everything, False)} |",
        f"| the same, converged | 1 % of the finest continuum (all) "
        f"| {cheapest(0.01, everything, False)} |",
        f"| continuum next to the paper's continuum column | 10 % (h1, u1, Fr1, h2) "
        f"| {cheapest(0.10, shock, True)} |",
        "", "The DEM's recommendations are in the DEM section.",
    ]


def headlines(results: dict[str, dict], all_results: dict[str, dict]) -> list[str]:
    """The closing note of the continuum: cost and error per grid, the fidelity verdict."""
    out = []
    ref_c = continuum_reference(results)
    for dx in ("4", "2", "1", "0.5"):
        r = results.get(f"continuum-dx{dx}-minmod-auto")
        if r is None:
            continue
        own = headline(errors_against(r, results[ref_c])) if ref_c and ref_c != r["case"] else math.nan
        paper = headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))
        out.append(f"- Continuum dx = {dx} mm (minmod, auto): {_seconds(r['wall_s'])} s wall / "
                   f"{_seconds(r['cpu_s'])} s CPU "
                   "for the 1.3 s paper run; "
                   + (f"largest error {_pct(own)} against `{ref_c}`" if ref_c != r["case"] else "the study's reference")
                   + f", {_pct(paper)} against the paper's continuum column.")
    missing = [c for c in ORDER if c.startswith("continuum") and c not in results]
    if missing:
        out.append(f"- Not run yet: {', '.join(f'`{c}`' for c in missing)} (a 0.5 mm run costs about 8x "
                   "the 1 mm one); `python benchmarks/speed_accuracy.py` adds them to this report.")
    pairs = []
    for dx in ("4", "2", "1", "0.5"):
        for limiter in ("minmod", "mc"):
            a, f = (results.get(f"continuum-dx{dx}-{limiter}-{fid}") for fid in ("auto", "full"))
            if a and f:
                diffs = [v for v in errors_against(a, f).values() if math.isfinite(v)]
                speedup = side_by_side(all_results, dx, limiter) or f["cpu_s"] / a["cpu_s"]
                pairs.append((dx, limiter, speedup, max(diffs)))
    if pairs:
        speedups = [p[2] for p in pairs]
        worst = max(p[3] for p in pairs)
        failing = [name for name, bad in (("speed-up >= 2x", min(speedups) < 2.0),
                                          ("difference <= 1 %", worst > 0.01)) if bad]
        verdict = "met" if not failing else "not met on every pair: " + ", ".join(failing)
        out.append(f"- Fidelity auto against full: {min(speedups):.2f}x to {max(speedups):.2f}x faster in CPU "
                   f"time (side by side where timed, else the single runs) over {len(pairs)} pairs, "
                   f"largest diagnostic difference {_pct(worst)}; the issue's "
                   f"targets (>= 2x, <= 1 %): {verdict}.")
    return out or ["No continuum case has finished yet."]


def machine_description() -> str:
    """CPU model, core count, Python and numba versions of this machine."""
    import numba

    cpu = platform.processor() or "cpu"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{platform.machine()} {cpu}, {os.cpu_count()} logical cores, CPython {platform.python_version()}, "
            f"numba {numba.__version__}")


def machine_line(results: dict[str, dict]) -> str:
    loads = [r["load_average_before"][0] for r in results.values()] + [
        r["load_average_after"][0] for r in results.values()]
    dates = sorted(r["finished_utc"] for r in results.values())
    return (f"Measured on {machine_description()}, between {dates[0]} and "
            f"{dates[-1]} UTC. **The machine was shared** (cases ran one or two at a time, niced, "
            f"beside other work): the 1-minute load average ranged from {min(loads):.1f} to {max(loads):.1f} "
            "on 2 cores, so wall times are inflated and noisy (CPU time is the process's own, all "
            "threads, and still rises when the other hardware thread of the core is busy); compare "
            "cases with each other rather than with another machine. Solver commits (git HEAD when "
            "each case ran; the solvers keep getting faster, so rerun a case after deleting its JSON "
            "to time the current code): " + commits_line(results) + ".")


def commits_line(results: dict[str, dict]) -> str:
    by_commit: dict[str, list[str]] = {}
    for case_id, r in results.items():
        by_commit.setdefault(r.get("commit", "not recorded"), []).append(case_id)
    return "; ".join(f"`{c}`: {len(ids)} case{'s' if len(ids) > 1 else ''}" for c, ids in by_commit.items())


def reduction_section(reductions: dict[str, dict]) -> list[str]:
    auto, full = reductions.get("reduction-1d-auto"), reductions.get("reduction-1d-full")
    if not (auto and full):
        return ["Not run yet."]
    worst = max((v for v in errors_against(auto, full).values() if math.isfinite(v)), default=0.0)
    return [
        "`paper-2022-no-obstacle` (the paper chute without the cylinder, full-width inlet), dx = 2 mm, "
        "minmod, 1.3 s: `auto` solves one row (the paper's 1D solution, Eq. 14), `full` the whole grid.", "",
        "| fidelity | mode | CPU s | wall s | cell updates |", "|---|---|---:|---:|---:|",
        *(f"| {r['config']['fidelity']} | {r['describe']['mode']} | {r['cpu_s']:.2f} | {r['wall_s']:.2f} | "
          f"{r['cell_updates']:.3g} |" for r in (auto, full)), "",
        f"Speed-up {full['cpu_s'] / auto['cpu_s']:.0f}x in CPU time; the largest difference in V_pa(t) "
        f"and the diagnostics is {_pct(worst)}.",
    ]


def paper_scene_cases(all_results: dict[str, dict]) -> dict[str, dict]:
    """The single runs on the paper scene (not the 1D-reduction pair, not the side-by-side timings)."""
    return {k: v for k, v in all_results.items() if not k.startswith(("reduction-", "pair-"))}


def side_by_side(all_results: dict[str, dict], dx: str, limiter: str) -> float | None:
    """Speed-up of auto over full from the interleaved timings of one process (ratio of the
    fastest runs), or None when that pair was not timed."""
    r = all_results.get(f"pair-dx{dx}-{limiter}")
    return min(r["cpu_full"]) / min(r["cpu_auto"]) if r else None


def _marked(name: str, lines: list[str]) -> list[str]:
    return [f"<!-- speed-accuracy:{name}:start -->", *lines, f"<!-- speed-accuracy:{name}:end -->"]


def kept_block(text: str, start: str, end: str) -> list[str] | None:
    """The lines of ``text`` from the marker ``start`` to ``end`` (both kept), or None."""
    if start not in text or end not in text.split(start, 1)[1]:
        return None
    return (start + text.split(start, 1)[1].split(end, 1)[0] + end).split("\n")


def write_study_block(start: str, end: str, lines: list[str], extra: str) -> None:
    """Write another study's block (``lines``, then the hand-written ``extra`` Markdown if
    any) between the markers ``start`` and ``end`` of the report, replacing the block there
    or, the first time, putting it before the continuum summary."""
    text = DOC.read_text()
    block = "\n".join([start, *lines, *(["", extra.strip()] if extra.strip() else []), end])
    if start in text:
        head, rest = text.split(start, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.replace("\n## Pareto front", f"\n{block}\n\n## Pareto front", 1)
    DOC.write_text(text)


def other_studies(text: str) -> list[str]:
    """Names of the marked blocks other scripts write into the report (``<!-- NAME:start -->``,
    e.g. ``scheme-axis`` from ``scheme_study.py``), in document order."""
    return [name for name in re.findall(r"<!-- ([\w-]+):start -->", text)
            if f"<!-- {name}:end -->" in text]


def write_report(all_results: dict[str, dict], dem_summary: Path = DEM_REFERENCE_SUMMARY) -> None:
    """Write docs/speed-accuracy.md from the cached cases.

    Each solver's sections are marked in the document; a solver with no case in the cache (a
    fresh checkout runs ``--cases 'dem-*'`` only) keeps its sections from the existing document,
    and the blocks of other studies (``scheme_study.py``, ``obstacle_convergence.py``) are kept as
    they are, in their order, before the continuum summary."""
    previous = DOC.read_text() if DOC.exists() else ""
    results = paper_scene_cases(all_results)
    reductions = {k: v for k, v in all_results.items() if k not in results}
    continuum = {k: v for k, v in all_results.items() if v["solver"] == "continuum"}
    dem = {k: v for k, v in results.items() if v["solver"] == "dem"}
    ref = select_dem_reference(dem, dem_summary)

    def section(name: str, has_cases: bool, make) -> list[str]:
        if has_cases:
            return _marked(name, make())
        kept = kept_block(previous, f"<!-- speed-accuracy:{name}:start -->", f"<!-- speed-accuracy:{name}:end -->")
        if kept is not None:
            print(f"no {name} case cached: kept the {name} sections of {DOC.relative_to(ROOT)}")
            return kept
        return _marked(name, [f"No {name} case has run yet."])

    def continuum_lines() -> list[str]:
        return [
            machine_line(continuum), "",
            "## Continuum", "", *continuum_section(results), "",
            "## Fidelity auto against full (continuum, paper scene)", "",
            "`fidelity=\"auto\"` (the default) computes the half domain of this mirror-symmetric "
            "scene, skips the cells further than four cells from material at least h_dry thick and "
            "computes the columns where every row holds the same inflow on one row (copied to the "
            "others); `full` computes every cell of the whole width. The issue asks for at most 1 % difference "
            "in the diagnostics and at least 2x speed-up; the speed-up is judged on CPU (process) time, "
            "which other processes on the shared machine disturb far less than wall time. With cut cells "
            "(the default obstacles) the whole width's wake breaks the mirror symmetry from round-off, "
            "which the half domain cannot, so the vacuum length read in the wake differs "
            "(docs/continuum.md, reductions).", "",
            *fidelity_section(results, all_results), "",
            f"'Side by side': auto and full alternately in one process, {PAIR_REPEATS} times each, stepping frame "
            "by frame as the study does (ratio of the fastest runs); the single runs of the other columns "
            "ran in separate processes, minutes apart, where the host's own load varies by 10-20 %.", "",
            "### The 1D reduction", "", *reduction_section(reductions)]

    def continuum_summary_lines() -> list[str]:
        lines = ["## Pareto front", ""]
        pareto, vpa = pareto_plot(results), v_pa_plot(results)
        if pareto:
            lines += [f"![Pareto](figures/{pareto.name})", "",
                      "Left: error against the finest continuum run. Right: against the paper's Table II "
                      "continuum column. A diagnostic the case misses (no shock foot found) counts as a "
                      "100 % error. The DEM's cost against its error is in the DEM section.", ""]
        if vpa:
            lines += [f"![V_pa history](figures/{vpa.name})", ""]
        return [*lines, "## Recommendations", "", *recommendations(results), "",
                "## Headline figures", "", *headlines(results, all_results)]

    lines = [
        "# granflow: speed against accuracy", "",
        "Generated by `python benchmarks/speed_accuracy.py` (resumable; raw results in the "
        "git-ignored `benchmarks/results/speed_accuracy/`). Every case but the 1D-reduction pair is "
        "the `paper-2022` preset run for 1.3 simulated s (inlet off at 1.0 s); wall and CPU time cover the "
        "solver's construction and stepping, not the diagnostics or the numba compile; continuum cases "
        f"with dx >= {CHEAP_DX * 1e3:g} mm are timed {CHEAP_REPEATS} times and report the fastest run. "
        "The continuum and the DEM sections are written from the cases in the cache; a solver without "
        "cached cases keeps its sections from the previous report (their measurement line says when).", "",
        *section("continuum", bool(continuum), continuum_lines), "",
        *section("dem", bool(dem), lambda: dem_section(dem, ref)), "",
    ]
    for name in other_studies(previous):
        lines += [*kept_block(previous, f"<!-- {name}:start -->", f"<!-- {name}:end -->"), ""]
    lines += section("continuum-summary", bool(continuum), continuum_summary_lines)
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC.relative_to(ROOT)}; DEM reference: {ref.case_id or 'none'}")


def print_table(results: dict[str, dict], ref: DemReference) -> None:
    for case_id, wall, own, paper in pareto_points(results):
        print(f"{case_id:36s} {wall:9.1f} s wall  err(own ref) {_pct(own):>8s}  err(paper) {_pct(paper):>8s}")
    for case_id, r in results.items():
        if r["solver"] == "dem":
            own = headline(dem_errors(r, ref), keys=DEM_ALL)
            paper = headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))
            print(f"{case_id:36s} {r['cpu_s']:9.1f} s CPU   err({ref.case_id}) {_pct(own):>8s}  "
                  f"err(paper) {_pct(paper):>8s}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="*", help="glob of case ids to run (default all)")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the report")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds allowed per case")
    parser.add_argument("--list", action="store_true", help="list the case ids and exit")
    parser.add_argument("--dem-reference", type=Path, default=DEM_REFERENCE_SUMMARY, metavar="PATH",
                        help="the particle-resolved run's summary.json (benchmarks/dem_reference.py); "
                             f"default {_shown(DEM_REFERENCE_SUMMARY)}; absent: the coarse reference "
                             f"{COARSE_DEM_REFERENCE}, said so in the report")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(args.case)))
        return
    if args.list:
        print("\n".join(ORDER))
        return
    if not args.report_only:
        run_missing(args.cases, args.timeout)
    results = load_results()
    scene_cases = paper_scene_cases(results)
    print_table(scene_cases, select_dem_reference(
        {k: v for k, v in scene_cases.items() if v["solver"] == "dem"}, args.dem_reference))
    write_report(results, args.dem_reference)


if __name__ == "__main__":
    main()
