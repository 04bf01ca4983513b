"""Cross-verification of the lammps kind against granflow's DEM, and LAMMPS strong scaling.

Runs the reduced paper scene (``paper-2022`` with the DEM kind's default knobs, the same
seed) to ``--t-end`` with the ``dem`` kind and the ``lammps`` kind on 1 and 2 ranks, side by
side in one process, and prints per kind: wall time, particle-steps per second, LAMMPS time
vs driver time (coarse-graining, frames, Python), the V_pa history difference, h2 and the
vacuum area at the last frame with the inlet on and the mass ledgers; plus the ``uptime``
load before and after (the machine is shared). Results go to
``benchmarks/results/lammps_cross_check.json``.

    python benchmarks/lammps_cross_check.py --t-end 0.5
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from solvers import load_scene, make_solver


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run(kind: str, scene, config: dict, seed: int) -> dict:
    solver = make_solver(kind, scene, config)
    solver.reset(seed=seed)
    rows = []
    start = time.perf_counter()
    particle_steps = 0.0
    dt = solver.describe()["dt_s"]
    n_frames = int(round(scene.t_end / scene.output_interval))
    for _ in range(n_frames):
        n_before = solver.diagnostics()["n_simulated"]
        obs = solver.step(scene.output_interval)
        d = solver.diagnostics()
        particle_steps += 0.5 * (n_before + d["n_simulated"]) * scene.output_interval / dt
        rows.append({"t": obs.t, "V_pa": obs.V_pa, "h2": d.get("h2"),
                     "vacuum_area": d.get("vacuum_area"), "mass": d["mass"],
                     "mass_in": d["mass_in"], "mass_out": d["mass_out"],
                     "mass_balance": d["mass_balance"], "n_particles": d["n_particles"],
                     "n_inserted": d["n_inserted"]})
    wall = time.perf_counter() - start
    out = {"kind": kind, "config": config, "wall_s": wall, "particle_steps": particle_steps,
           "frames": rows, "timings": getattr(solver, "timings", None)}
    if hasattr(solver, "close"):
        solver.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--kinds", default="dem,lammps:1,lammps:2")
    parser.add_argument("--report", action="store_true", help="only print the saved results")
    parser.add_argument("--name", default="lammps_cross_check", help="results file name")
    args = parser.parse_args()
    if args.report:
        report(json.loads((Path(__file__).parent / "results" / f"{args.name}.json").read_text()))
        return
    scene = load_scene("paper-2022").model_copy(update={"t_end": args.t_end})
    results = {"load_before": _load(), "runs": []}
    for spec in args.kinds.split(","):
        kind, _, ranks = spec.partition(":")
        config = {"ranks": int(ranks)} if ranks else {}
        print(f"running {spec} (load {_load()}) ...", flush=True)
        results["runs"].append(run(kind, scene, config, args.seed))
        out = Path(__file__).parent / "results" / f"{args.name}.json"
        out.parent.mkdir(exist_ok=True)
        out.write_text(json.dumps(results, indent=1, default=float))
    results["load_after"] = _load()
    out.write_text(json.dumps(results, indent=1, default=float))
    report(results)
    print(f"wrote {out}")


def _steady_mean(frames, name, t_from):
    vals = [f[name] for f in frames if f["t"] >= t_from - 1e-9 and f[name] is not None]
    return float(np.nanmean(vals)) if vals else float("nan")


def report(results: dict) -> None:
    """The side-by-side table: throughput, LAMMPS vs driver time, agreement with the first kind
    (V_pa per frame; h2 and vacuum area averaged over the last 40 % of the run, the steady
    state; mass ledger closure)."""
    runs = results["runs"]
    ref = runs[0]["frames"]
    t_from = 0.6 * ref[-1]["t"]
    v_ref = np.array([x["V_pa"] for x in ref])
    wet = v_ref > 0.1
    print(f"\nload before {results['load_before']}, after {results.get('load_after')} "
          "(1/5/15-min averages, 2 cores, shared)")
    print(f"steady means over t >= {t_from:.2f} s; differences relative to {runs[0]['kind']}")
    print(f"{'kind':<10} {'wall s':>7} {'Mps/s':>6} {'lammps s':>8} {'driver %':>8} "
          f"{'max dV %':>8} {'mean dV %':>9} {'h2 mm':>6} {'dh2 %':>6} {'vac cm2':>7} {'dvac %':>6} "
          f"{'ledger kg':>9}")
    h2_ref, vac_ref = _steady_mean(ref, "h2", t_from), _steady_mean(ref, "vacuum_area", t_from)
    for r in runs:
        f = r["frames"]
        v = np.array([x["V_pa"] for x in f])
        dv = np.abs(v[wet] - v_ref[wet]) / v_ref[wet] * 100
        h2, vac = _steady_mean(f, "h2", t_from), _steady_mean(f, "vacuum_area", t_from)
        tm = r["timings"] or {}
        drv = 100 * tm["driver_s"] / tm["lammps_s"] if tm else float("nan")
        ledger = max(abs(x["mass_balance"]) for x in f)
        name = r["kind"] + (f":{r['config']['ranks']}" if "ranks" in r["config"] else "")
        print(f"{name:<10} {r['wall_s']:7.1f} {r['particle_steps'] / r['wall_s'] / 1e6:6.3f} "
              f"{tm.get('lammps_s', float('nan')):8.1f} {drv:8.1f} {dv.max():8.2f} {dv.mean():9.2f} "
              f"{1e3 * h2:6.2f} {100 * (h2 / h2_ref - 1):6.2f} {1e4 * vac:7.2f} "
              f"{100 * (vac / vac_ref - 1):6.2f} {ledger:9.1e}")


if __name__ == "__main__":
    main()
