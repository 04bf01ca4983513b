"""Stiffness and time-step convergence of the DEM, to choose the reference run's settings.

The case: ``paper-2022-no-obstacle`` (the paper's inlet and material, no cylinder) on a
periodic strip ``STRIP_WIDTH`` wide standing for the whole width, with parcels of
``--particle-scale`` particle diameters (default 2: 1/8 of the particle count at scale 1,
the same layer depth and inlet), run to ``T_END`` for each ``stiffness_scale`` of
``--scales`` and each ``dt_fraction`` (time step / Rayleigh time) of ``--dt-fractions``.
Over the steady window ``WINDOW`` it records the time-averaged thickness h
(solid-equivalent), free-surface height and depth-averaged u along x, V_pa, and the mean
and largest overlap / radius. Every case's error is taken against the stiffest one
at the shortest time step (stiffness_scale 1, Table I's E = 5.17 MPa; dt_fraction 0.2 in
the study as run): the largest relative difference of the h and u profiles over x in
``X_RANGE`` and of V_pa. A setting whose errors sit within the run-to-run spread of seeds
(``--seeds``) is converged.

    python benchmarks/dem_stiffness.py                        # scales 1, 0.3, 0.1, 0.03, 0.01
    python benchmarks/dem_stiffness.py --scales 1,0.1 --seeds 0,1
    python benchmarks/dem_stiffness.py --scales 1,0.1 --dt-fractions 0.2,0.3,0.4,0.5
    python benchmarks/dem_stiffness.py --report-only

Each case is cached as JSON under ``benchmarks/results/dem_stiffness/`` (not in git), so an
interrupted study resumes; the table is printed with the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "dem_stiffness"
STRIP_WIDTH = 0.012
T_END = 0.40
WINDOW = (0.30, 0.40)
FRAME = 0.01
X_RANGE = (0.180, 0.460)


def run_case(scale: float, dt_fraction: float, seed: int, particle_scale: float,
             threads: int | None) -> dict:
    from tqdm.auto import tqdm

    from solvers import make_solver

    config = {"particle_scale": particle_scale, "stiffness_scale": scale,
              "dt_fraction": dt_fraction, "fidelity": "full", "lateral_width": STRIP_WIDTH,
              "threads": threads}
    solver = make_solver("dem", "paper-2022-no-obstacle", config)
    solver.reset(seed=seed)
    load_before = os.getloadavg()
    start, cpu0 = time.perf_counter(), time.process_time()
    h, hs, u, v_pa, overlap_mean, overlap_max = [], [], [], [], [], []
    desc = f"stiffness_scale={scale:g} dt_fraction={dt_fraction:g} seed={seed}"
    for k in tqdm(range(1, round(T_END / FRAME) + 1), desc=desc, unit="frame"):
        obs = solver.step(k * FRAME - solver.t)
        if obs.t < WINDOW[0] - 1e-9:
            continue
        h.append(obs.h[0])
        hs.append(obs.surface_height[0])
        u.append(obs.u[0])
        v_pa.append(obs.V_pa)
        sys_ = solver.system
        worst = sys_.worst[: sys_.n][sys_.in_domain_mask]
        overlap_mean.append(float(worst.mean()) if worst.size else 0.0)
        overlap_max.append(float(worst.max()) if worst.size else 0.0)
    return {
        "stiffness_scale": scale, "dt_fraction": dt_fraction, "seed": seed,
        "particle_scale": particle_scale,
        "x": obs.x.tolist(), "h": np.mean(h, axis=0).tolist(),
        "surface_height": np.mean(hs, axis=0).tolist(), "u": np.mean(u, axis=0).tolist(),
        "V_pa": float(np.mean(v_pa)), "overlap_mean": float(np.mean(overlap_mean)),
        "overlap_max": float(np.max(overlap_max)), "dt_s": solver.system.dt,
        "n_particles": solver.diagnostics()["n_particles"],
        "wall_s": time.perf_counter() - start, "cpu_s": time.process_time() - cpu0,
        "load_before": load_before, "load_after": os.getloadavg(),
    }


def _key(scale: float, dt_fraction: float, seed: int, particle_scale: float) -> str:
    return f"ps{particle_scale:g}-E{scale:g}-dt{dt_fraction:g}-seed{seed}"


def errors(case: dict, ref: dict) -> dict[str, float]:
    x = np.asarray(case["x"])
    sel = (x >= X_RANGE[0]) & (x <= X_RANGE[1])
    out = {}
    for name in ("h", "surface_height", "u"):
        a, b = np.asarray(case[name])[sel], np.asarray(ref[name])[sel]
        out[name] = float(np.max(np.abs(a - b) / np.abs(b)))
    out["V_pa"] = abs(case["V_pa"] - ref["V_pa"]) / ref["V_pa"]
    return out


def report(results: dict[str, dict]) -> None:
    if not results:
        print("no results yet")
        return
    cases = sorted(results.values(),
                   key=lambda r: (-r["stiffness_scale"], r["dt_fraction"], r["seed"]))
    ref = cases[0]
    print(f"reference: stiffness_scale={ref['stiffness_scale']:g}, dt_fraction="
          f"{ref['dt_fraction']:g}, seed {ref['seed']}; errors are the largest relative "
          f"difference over x in {X_RANGE} m of the {WINDOW} s averages")
    print("| stiffness_scale | dt_fraction | seed | dt (us) | particles | mean / max overlap (r) "
          "| err h | err h_surface | err u | err V_pa | wall (s) | CPU (s) | load before / after |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in cases:
        e = errors(r, ref)
        print(f"| {r['stiffness_scale']:g} | {r['dt_fraction']:g} | {r['seed']} | "
              f"{r['dt_s'] * 1e6:.2f} | {r['n_particles']:.0f} | "
              f"{r['overlap_mean']:.4f} / {r['overlap_max']:.3f} | {e['h']:.3f} | "
              f"{e['surface_height']:.3f} | {e['u']:.3f} | {e['V_pa']:.4f} | "
              f"{r['wall_s']:.0f} | {r['cpu_s']:.0f} | {r['load_before'][0]:.1f} / "
              f"{r['load_after'][0]:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scales", default="1,0.3,0.1,0.03,0.01")
    parser.add_argument("--dt-fractions", default="0.2")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--particle-scale", type=float, default=2.0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--report-only", action="store_true")
    args = parser.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        for scale in (float(s) for s in args.scales.split(",")):
            for dt_fraction in (float(s) for s in args.dt_fractions.split(",")):
                for seed in (int(s) for s in args.seeds.split(",")):
                    path = RESULTS / f"{_key(scale, dt_fraction, seed, args.particle_scale)}.json"
                    if path.exists():
                        continue
                    path.write_text(json.dumps(run_case(scale, dt_fraction, seed,
                                                        args.particle_scale, args.threads)))
    results = {p.stem: json.loads(p.read_text()) for p in sorted(RESULTS.glob("*.json"))}
    report({k: r for k, r in results.items() if r["particle_scale"] == args.particle_scale})


if __name__ == "__main__":
    main()
