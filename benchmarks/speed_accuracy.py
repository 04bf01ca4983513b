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
dt_fraction varied one at a time from a half-domain baseline (the cheapest reduced model),
and the whole width (what the default fidelity="auto" runs on this scene) against it. The 1D
reduction: ``paper-2022-no-obstacle`` at dx = 2 mm with fidelity auto (one row) and full.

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
import resource
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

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
DEM_BASELINE = {"particle_scale": 4.0, "stiffness_scale": 0.1, "dt_fraction": 0.2, "fidelity": "half",
                "threads": THREADS}
"""The DEM defaults except the half domain (``fidelity="half"``): the knobs are compared on the
cheapest model; ``dem-fidelity-full`` is the whole width the default ``"auto"`` runs here."""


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
    cases = {"dem-baseline": {"solver": "dem", "config": dict(DEM_BASELINE)}}
    for knob, values in (("particle_scale", (6.0, 3.0)), ("stiffness_scale", (0.03, 0.3)),
                         ("dt_fraction", (0.4, 0.5)), ("fidelity", ("full",))):
        for value in values:
            cases[f"dem-{knob}-{value:g}" if knob != "fidelity" else "dem-fidelity-full"] = {
                "solver": "dem", "config": {**DEM_BASELINE, knob: value}}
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
DEM_REFERENCE = "dem-particle_scale-3"
"""The finest DEM affordable here (parcels of 3 mm; the paper's particles are 1 mm)."""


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
        "case": case_id, "solver": kind, "config": config, "wall_s": wall, "cpu_s": cpu,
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
        out = {key: result["mean_field"][key] for key in (*QUANTITIES, "h2_theory")}
        out.update({key: float(np.mean([r[key] for r in rows])) for key in ("mass_balance", "mass_in")})
        return out
    out = {}
    for key in (*QUANTITIES, "h2_theory", "mass_balance", "mass_in"):
        vals = np.array([r.get(key, math.nan) for r in rows], dtype=float)
        out[key] = float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan
    return out


def frames_with_foot(result: dict) -> str:
    """How many frames of the steady window had a detectable shock foot (finite h1)."""
    rows = [f for f in result["frames"] if STEADY[0] - 1e-9 <= f["t"] <= STEADY[1] + 1e-9]
    return f"{sum(math.isfinite(r['h1']) for r in rows)}/{len(rows)}"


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
    va, vb = v_pa(result), v_pa(ref)
    out["V_pa_history"] = float(np.sqrt(np.mean((va - vb) ** 2)) / np.mean(vb))
    return out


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


def dem_section(results: dict[str, dict]) -> list[str]:
    dem = {k: v for k, v in results.items() if k.startswith("dem")}
    if not dem:
        return ["No DEM case has finished yet."]
    ref_id = DEM_REFERENCE if DEM_REFERENCE in results else "dem-baseline"
    ref = results.get(ref_id)
    lines = [
        f"Baseline: {DEM_BASELINE} (the DEM's defaults but for the half domain). Reference: `{ref_id}` (the finest DEM "
        "affordable here). Steady quantities are the diagnostics of the field (h, h u, h v) "
        "averaged over the 11 frames of 0.9-1.0 s (the paper averaged 10 DEM solutions at "
        "1.0 s); the column 'frames with a shock foot' says how rarely a single DEM frame has one. "
        "Cases without a cached mean field fall back to the mean of the frames' diagnostics. "
        "The particle-resolved reference (1 mm spheres, `benchmarks/dem_reference.py`), the "
        "stiffness convergence study that sets its stiffness_scale and the coarse-graining "
        "measurement behind the default `cg_width` are in `docs/dem-reference.md`; until the "
        "reference run exists, the finest DEM here is the reference row.", "",
        "| case | frames with a shock foot | parcels at 1 s | wall s per simulated s | CPU s "
        "| M particle-steps/s | peak RSS MB "
        "| h1 mm | u1 m/s | Fr1 | h2 mm | SSD/D | err h1 | err u1 | err Fr1 | err h2 | err SSD | "
        "err V_pa(t) | paper err h1 | paper err u1 | paper err h2 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for case_id, r in dem.items():
        s = steady(r)
        e = errors_against(r, ref) if ref else {}
        p = paper_errors(r)
        n1 = next((f["n_particles"] for f in r["frames"] if abs(f["t"] - 1.0) < 1e-6), math.nan)
        lines.append(
            f"| {case_id} | {frames_with_foot(r)} | {n1:.0f} | {r['wall_s'] / r['simulated_s']:.1f} | "
            f"{r['cpu_s']:.0f} | "
            f"{r['particle_steps'] / r['wall_s'] / 1e6:.2f} | {r['peak_rss_mb']:.0f} | "
            f"{s['h1'] * 1e3:.2f} | {s['u1']:.3f} | {s['Fr1']:.2f} | {s['h2'] * 1e3:.1f} | "
            f"{_fmt(s['ssd_over_d'])} | "
            + " | ".join("ref" if case_id == ref_id else _pct(e.get(q, math.nan))
                         for q in ("h1", "u1", "Fr1", "h2", "ssd_over_d", "V_pa_history"))
            + f" | {_pct(p['h1'])} | {_pct(p['u1'])} | {_pct(p['h2'])} |")
    u1 = [steady(r)["u1"] for r in dem.values() if math.isfinite(steady(r)["u1"])]
    base = dem.get("dem-baseline")
    v_err = [errors_against(r, base)["V_pa_history"] for k, r in dem.items()
             if base and k != "dem-baseline" and "particle_scale" not in k]
    if u1 and v_err:
        lines += ["", "Reading the DEM rows: at the baseline's parcel size the V_pa histories of the other "
                  f"knobs agree with the baseline's within {_pct(max(v_err))}, while u1 ranges from "
                  f"{min(u1):.2f} to {max(u1):.2f} m/s across the cases: the shock diagnostics of a "
                  "reduced DEM read on the centre line "
                  "(the mirror wall of the half domain) over 0.1 s are dominated by parcel noise, so their "
                  "'errors' bound the noise rather than measure each knob. Use the DEM for V_pa, mass flow "
                  "and deposit timing; use the continuum for shock numbers."]
    full, half = results.get("dem-fidelity-full"), results.get("dem-baseline")
    if full and half:
        d_half, d_full = steady(half), steady(full)
        lines += ["", f"The half domain costs {half['cpu_s'] / full['cpu_s']:.2f} of the whole width's CPU time "
                  f"and keeps V_pa(t) within {_pct(errors_against(half, full)['V_pa_history'])}, but not the "
                  f"centre-line shock: h2 = {d_half['h2'] * 1e3:.1f} mm and h1 = {d_half['h1'] * 1e3:.1f} mm on the "
                  f"half domain against {d_full['h2'] * 1e3:.1f} mm and {d_full['h1'] * 1e3:.1f} mm on the whole "
                  f"width (paper DEM: {PAPER['table_II']['h2_mm'][1]:g} and {PAPER['table_II']['h1_mm'][1]:g} mm). "
                  "Parcels cannot come closer to the frictionless mirror wall than their radius, so the "
                  "columns along the mirror line read a thinner layer, and the shock in front of the "
                  "cylinder is read on that line. The default `fidelity=\"auto\"` therefore simulates the "
                  "whole width when an obstacle sits on the mirror line, as here; `fidelity=\"half\"` "
                  "keeps the cheap model for V_pa, mass flow and timing."]
    if any(r["config"].get("fidelity") == "auto" for k, r in dem.items() if k != "dem-fidelity-full"):
        lines += ["", "The half-domain cases above ran as `fidelity=\"auto\"` before auto kept the whole "
                  "width for an obstacle on the mirror line; at their commit auto took the same code path "
                  "that `fidelity=\"half\"` names now."]
    return lines


def pareto_points(results: dict[str, dict]) -> list[tuple[str, str, float, float, float]]:
    """(case, solver, wall s, error against the solver's reference, error against the paper)."""
    ref_c = continuum_reference(results)
    ref_d = DEM_REFERENCE if DEM_REFERENCE in results else None
    points = []
    for case_id, r in results.items():
        ref_id = ref_c if r["solver"] == "continuum" else ref_d
        # twins of the reference at its resolution have no discretisation error estimate
        known = ref_id is not None and _resolution(r) != _resolution(results[ref_id])
        own = headline(errors_against(r, results[ref_id])) if known else math.nan
        paper = headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))
        points.append((case_id, r["solver"], r["wall_s"], own, paper))
    return points


def pareto_plot(results: dict[str, dict]) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = pareto_points(results)
    if not points:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, col, title in ((axes[0], 3, "against the solver's finest run"),
                           (axes[1], 4, "against the paper's Table II column")):
        for solver, marker, colour in (("continuum", "o", "tab:blue"), ("dem", "s", "tab:red")):
            pts = [(p[0], p[2], p[col]) for p in points if p[1] == solver and math.isfinite(p[col])]
            if not pts:
                continue
            ax.scatter([p[1] for p in pts], [max(p[2], 1e-4) for p in pts], marker=marker,
                       color=colour, label=solver)
            for name, w, e in pts:
                ax.annotate(name.replace("continuum-", "").replace("dem-", ""), (w, max(e, 1e-4)),
                            fontsize=6, xytext=(3, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time for 1.3 simulated s (shared 2-core machine), s")
        ax.set_ylabel("largest relative error of h1, u1, Fr1, h2" + (", V_pa(t)" if col == 3 else ""))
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

    chosen = [k for k in results if k.endswith("-minmod-auto") or k in ("dem-baseline", DEM_REFERENCE,
                                                                       "dem-particle_scale-6")]
    if not chosen:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for case_id in chosen:
        r = results[case_id]
        t = [f["t"] for f in r["frames"]]
        ax.plot(t, v_pa(r), label=case_id, lw=1.2, ls="-" if r["solver"] == "continuum" else "--")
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


def _resolution(result: dict) -> float:
    """Grid spacing (continuum) or parcel scale (DEM) of a case."""
    cfg = result["config"]
    return cfg["dx"] if result["solver"] == "continuum" else cfg["particle_scale"]


def recommendations(results: dict[str, dict]) -> list[str]:
    """Pick, per question, the cheapest measured case within the stated error."""
    refs = {"continuum": continuum_reference(results),
            "dem": DEM_REFERENCE if DEM_REFERENCE in results else None}
    shock = ("h1", "u1", "Fr1", "h2")
    everything = (*QUANTITIES, "V_pa_history")

    def cheapest(solver: str, limit: float, keys: tuple[str, ...], paper: bool) -> str:
        ref_id = refs[solver]
        ok = []
        for case_id, r in results.items():
            if r["solver"] != solver:
                continue
            if paper:
                err = headline(paper_errors(r), keys=keys)
            elif ref_id is None or _resolution(r) == _resolution(results[ref_id]):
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
        f"| {cheapest('continuum', 0.05, shock, False)} |",
        f"| shock, standoff, vacuum and V_pa history | 15 % of the finest continuum (all) "
        f"| {cheapest('continuum', 0.15, everything, False)} |",
        f"| the same, converged | 1 % of the finest continuum (all) "
        f"| {cheapest('continuum', 0.01, everything, False)} |",
        f"| continuum next to the paper's continuum column | 10 % (h1, u1, Fr1, h2) "
        f"| {cheapest('continuum', 0.10, shock, True)} |",
        f"| DEM trends (particle-scale physics) | 15 % of the finest DEM (h1, u1, Fr1, h2) "
        f"| {cheapest('dem', 0.15, shock, False)} |",
        f"| DEM next to the paper's DEM column | 25 % (h1, u1, Fr1, h2) | {cheapest('dem', 0.25, shock, True)} |",
    ]


def headlines(results: dict[str, dict], all_results: dict[str, dict]) -> list[str]:
    """The closing note: cost and error per continuum grid, the fidelity verdict, the DEM."""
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
    base, default = results.get("dem-baseline"), results.get("dem-fidelity-full")
    if base:
        ref_d = results.get(DEM_REFERENCE)
        own = headline(errors_against(base, ref_d)) if ref_d else math.nan
        out.append(f"- DEM half domain (4 mm parcels, E / 10): {base['cpu_s'] / base['simulated_s']:.0f} s "
                   f"CPU per simulated s; largest error {_pct(own)} against `{DEM_REFERENCE}`, "
                   f"{_pct(headline(paper_errors(base), keys=('h1', 'u1', 'Fr1', 'h2')))} against the paper's "
                   "DEM column.")
    if default:
        out.append(f"- DEM defaults on this scene (whole width): {default['cpu_s'] / default['simulated_s']:.0f} s "
                   f"CPU per simulated s; "
                   f"{_pct(headline(paper_errors(default), keys=('h1', 'u1', 'Fr1', 'h2')))} against the paper's "
                   "DEM column.")
    return out or ["No case has finished yet."]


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
            f"{dates[-1]} UTC. **The machine was shared** (two cases usually ran side by side, "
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


def write_report(all_results: dict[str, dict]) -> None:
    results = paper_scene_cases(all_results)
    reductions = {k: v for k, v in all_results.items() if k not in results}
    pareto = pareto_plot(results)
    vpa = v_pa_plot(results)
    lines = [
        "# granflow: speed against accuracy", "",
        "Generated by `python benchmarks/speed_accuracy.py` (resumable; raw results in the "
        "git-ignored `benchmarks/results/speed_accuracy/`). Every case but the 1D-reduction pair is "
        "the `paper-2022` preset run for 1.3 simulated s (inlet off at 1.0 s); wall and CPU time cover the "
        "solver's construction and stepping, not the diagnostics or the numba compile; continuum cases "
        f"with dx >= {CHEAP_DX * 1e3:g} mm are timed {CHEAP_REPEATS} times and report the fastest run.", "",
        machine_line(all_results) if all_results else "No case has run yet.", "",
        "## Continuum", "", *continuum_section(results), "",
        "## Fidelity auto against full (continuum, paper scene)", "",
        "`fidelity=\"auto\"` (the default) computes the half domain of this mirror-symmetric "
        "scene, skips the cells further than four cells from material at least h_dry thick and "
        "computes the columns where every row holds the same inflow on one row (copied to the "
        "others); `full` computes every cell of the whole width. The issue asks for at most 1 % difference "
        "in the diagnostics and at least 2x speed-up; the speed-up is judged on CPU (process) time, "
        "which other processes on the shared machine disturb far less than wall time.", "",
        *fidelity_section(results, all_results), "",
        f"'Side by side': auto and full alternately in one process, {PAIR_REPEATS} times each, stepping frame "
        "by frame as the study does (ratio of the fastest runs); the single runs of the other columns "
        "ran in separate processes, minutes apart, where the host's own load varies by 10-20 %.", "",
        "### The 1D reduction", "", *reduction_section(reductions), "",
        "## DEM", "", *dem_section(results), "",
        "## Pareto front", "",
    ]
    if pareto:
        lines += [f"![Pareto](figures/{pareto.name})", "",
                  "Left: error against each solver's own finest run (not a statement about "
                  "the physics: a DEM and a continuum model of the same flow differ by far more "
                  "than their discretisation errors). Right: against the paper's Table II "
                  "column of the same method. A diagnostic the case misses (no shock foot found) counts as "
                  "a 100 % error.", ""]
    if vpa:
        lines += [f"![V_pa history](figures/{vpa.name})", ""]
    lines += ["## Recommendations", "", *recommendations(results), ""]
    lines += ["## Headline figures", "", *headlines(results, all_results), ""]
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC.relative_to(ROOT)}")


def print_table(results: dict[str, dict]) -> None:
    for case_id, wall, own, paper in ((p[0], p[2], p[3], p[4]) for p in pareto_points(results)):
        print(f"{case_id:36s} {wall:9.1f} s  err(own ref) {_pct(own):>8s}  err(paper) {_pct(paper):>8s}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="*", help="glob of case ids to run (default all)")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the report")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds allowed per case")
    parser.add_argument("--list", action="store_true", help="list the case ids and exit")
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
    print_table(paper_scene_cases(results))
    write_report(results)


if __name__ == "__main__":
    main()
