"""Cross-verification of the lammps kind against granflow's DEM, and LAMMPS strong scaling.

Runs the reduced paper scene (``paper-2022`` with the DEM kind's default knobs, the same
seed) to ``--t-end`` with the ``dem`` kind and the ``lammps`` kind on 1 and 2 ranks, side by
side in one process, and prints per kind: wall time, particle-steps per second, LAMMPS time
vs driver time (coarse-graining, frames, Python), the V_pa history difference, h2 and the
vacuum area at the last frame with the inlet on and the mass ledgers; plus the ``uptime``
load before and after (the machine is shared). Results go to
``benchmarks/results/lammps_cross_check.json``.

    python benchmarks/lammps_cross_check.py --t-end 0.5

The wedge cross-check (``docs/obstacles.md``): ``--preset paper-2022-wedge --same-inlet``
runs the ``dem`` kind with ``inlet_jam_release=False``, the lammps kind's inlet, so both
insert the same parcels at the same steps; one results file per seed (``--name``), and
``--summary name1,name2`` prints steady means per seed and their mean and spread. The kind
``dem-rounded`` is the dem kind on the outline LAMMPS holds (convex corners rounded by
``--corner-rounding`` parcel radii, the lammps kind's ``corner_rounding``,
:func:`rounded_outline`).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from solvers import load_scene, make_solver
from solvers.dem.walls import PrismWall
from solvers.lammps.config import LammpsConfig
from solvers.lammps.translate import RoundedPrism


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def rounded_outline(wall: PrismWall, radius: float, points_per_arc: int = 17) -> PrismWall:
    """The prism ``wall`` as the lammps kind holds it: its convex corners rounded by
    ``radius`` (m) (:class:`RoundedPrism`), each arc sampled at ``points_per_arc`` vertices
    (odd: a wedge's apex arc keeps a vertex on the axis)."""
    rp = RoundedPrism.of(wall, radius)
    outline = []
    for k, v in enumerate(rp.v):
        if not rp.convex[k]:
            outline.append(v)
            continue
        start = v + rp.setback[k] * rp.a[k] - rp.centres[k]
        end = v + rp.setback[k] * rp.b[k] - rp.centres[k]
        a0, a1 = np.arctan2(start[1], start[0]), np.arctan2(end[1], end[0])
        a1 = a1 + 2 * np.pi if a1 < a0 else a1  # counter-clockwise, as the outline runs
        outline += [rp.centres[k] + radius * np.array([np.cos(t), np.sin(t)])
                    for t in np.linspace(a0, a1, points_per_arc)]
    return replace(wall, vertices=tuple(tuple(map(float, q)) for q in outline))


def run(kind: str, scene, config: dict, seed: int, corner_rounding: float) -> dict:
    """``kind`` ``dem-rounded``: the dem kind whose prism walls are the lammps kind's
    outlines, convex corners rounded by ``corner_rounding`` parcel radii
    (:func:`rounded_outline`); the scene, its solid mask and the diagnostics' stagnation
    line stay the sharp polygon's, as in the lammps kind."""
    solver = make_solver("dem" if kind == "dem-rounded" else kind, scene, config)
    if kind == "dem-rounded":
        sharp, radius = solver.walls, 0.5 * corner_rounding * solver.parcel_diameter
        solver.walls = lambda: [rounded_outline(w, radius) if isinstance(w, PrismWall) else w
                                for w in sharp()]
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
    out = {"kind": kind, "config": config, "corner_rounding": corner_rounding, "wall_s": wall,
           "particle_steps": particle_steps, "frames": rows, "timings": getattr(solver, "timings", None)}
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
    parser.add_argument("--preset", default="paper-2022",
                        help="scene preset (paper-2022-wedge: the wedge cross-check)")
    parser.add_argument("--same-inlet", action="store_true",
                        help="dem kind with inlet_jam_release=False (the lammps kind's inlet)")
    parser.add_argument("--t-from", type=float, default=None,
                        help="start of the steady window, s (default 0.6 t_end)")
    parser.add_argument("--corner-rounding", type=float,
                        default=LammpsConfig.model_fields["corner_rounding"].default,
                        help="prisms' corner rounding, parcel radii (lammps and dem-rounded)")
    parser.add_argument("--summary", default=None,
                        help="comma-separated results names (one per seed): steady means")
    args = parser.parse_args()
    if args.summary:
        summary([json.loads((Path(__file__).parent / "results" / f"{n}.json").read_text())
                 for n in args.summary.split(",")], args.t_from)
        return
    if args.report:
        report(json.loads((Path(__file__).parent / "results" / f"{args.name}.json").read_text()))
        return
    scene = load_scene(args.preset).model_copy(update={"t_end": args.t_end})
    results = {"preset": args.preset, "seed": args.seed, "load_before": _load(), "runs": []}
    for spec in args.kinds.split(","):
        kind, _, ranks = spec.partition(":")
        config = {"ranks": int(ranks)} if ranks else {}
        if kind.startswith("dem") and args.same_inlet:
            config["inlet_jam_release"] = False
        if kind == "lammps":
            config["corner_rounding"] = args.corner_rounding
        print(f"running {spec} (load {_load()}) ...", flush=True)
        results["runs"].append(run(kind, scene, config, args.seed, args.corner_rounding))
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



def summary(results: list[dict], t_from: float | None) -> None:
    """Steady means (V_pa, h2, vacuum area over t >= t_from) of each kind per seed, the
    kinds' mean over seeds with the seeds' half range, the relative differences of the means
    against the first kind, and per kind the inlet's mass in and particles at the end and
    the largest ledger imbalance."""
    kinds = [r["kind"] + (f":{r['config']['ranks']}" if "ranks" in r["config"] else "")
             for r in results[0]["runs"]]
    t_from = 0.6 * results[0]["runs"][0]["frames"][-1]["t"] if t_from is None else t_from
    names = ("V_pa", "h2", "vacuum_area")
    means = {k: {n: [] for n in names} for k in kinds}
    print(f"preset {results[0].get('preset')}, steady means over t >= {t_from:.2f} s")
    print(f"{'seed':>4} {'kind':<9} {'V_pa m/s':>9} {'h2 mm':>7} {'vac cm2':>8} {'mass_in kg':>11} "
          f"{'n_inserted':>10} {'max |balance| kg':>16} {'load':>16}")
    for res in results:
        for k, r in zip(kinds, res["runs"], strict=True):
            f = r["frames"]
            vals = [_steady_mean(f, n, t_from) for n in names]
            for n, v in zip(names, vals, strict=True):
                means[k][n].append(v)
            print(f"{res.get('seed', '?'):>4} {k:<9} {vals[0]:9.4f} {1e3 * vals[1]:7.2f} "
                  f"{1e4 * vals[2]:8.2f} {f[-1]['mass_in']:11.6f} {int(f[-1]['n_inserted']):>10} "
                  f"{max(abs(x['mass_balance']) for x in f):16.1e} "
                  f"{res['load_before']:>8}")
    ref = kinds[0]
    print(f"\nmean over {len(results)} seed(s) +- half range; difference of the means to {ref}")
    for k in kinds:
        row = []
        for n, scale in zip(names, (1.0, 1e3, 1e4), strict=True):
            v = np.array(means[k][n])
            d = 100 * (v.mean() / np.mean(means[ref][n]) - 1)
            row.append(f"{n} {scale * v.mean():.4g} +- {scale * 0.5 * np.ptp(v):.2g} ({d:+.2f} %)")
        print(f"{k:<9} " + "; ".join(row))


if __name__ == "__main__":
    main()
