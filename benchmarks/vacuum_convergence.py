"""The granular vacuum under grid refinement: length and area behind the paper's cylinder.

The continuum on the Fig. 22 scenes (``paper-2022-tan-21.5``: Coulomb mu = tan 21.5 deg;
``paper-2022-mu-ib``: the paper's mu(I_b) law; both the paper scene with the inlet on to
1.0 s) with the solver's defaults (muscl-hancock, minmod, cut cells, fidelity auto: the half
domain of the mirror-symmetric scene) at dx = 2, 1, 0.5, 0.25 mm (``--grids``), one case per
(law, dx). Each case runs to 1.0 s, the frames 0.01 s apart; over the steady window 0.9-1.0 s
it averages the frames' vacuum readings and the thickness h, and reads the vacuum of the mean
field, each on the observation grid set to the compute grid (``obs_dx = dx``; the default
2 mm observation grid would quantise every length to 2 mm) and with the cells thinner than 0.5, 1 (the paper's contour,
``solvers.diagnostics.VACUUM_THICKNESS``) and 2 mm counting as vacuum
(``solvers.diagnostics.vacuum_diagnostics``: the region connected to the cylinder's rear
half; length from the rear face to the farthest vacuum cell's edge); beside them the
frame mean of the solver's own ``diagnostics()`` (compute grid, 1 mm). The spread of the
length between the 0.5 and 2 mm thresholds, in cells, says over how many cells the tip of
the vacuum rises from 0.5 to 2 mm.

Per law and quantity (the mean field's readings at 1 mm) the observed order and the
Richardson limit from the three finest grids (``richardson``). Each case is cached as JSON in
``--cache`` (outside the repository), so a rerun skips the cases done; the table is printed
and the results written to ``--out`` (default ``docs/vacuum-convergence.json``).

    NUMBA_NUM_THREADS=1 python benchmarks/vacuum_convergence.py
    python benchmarks/vacuum_convergence.py --report-only
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT.parent / "granflow-data" / "vacuum"
OUT = ROOT / "docs" / "vacuum-convergence.json"
LAWS = {"coulomb-21.5": "paper-2022-tan-21.5", "mu_ib": "paper-2022-mu-ib"}
GRIDS_MM = (2.0, 1.0, 0.5, 0.25)
THRESHOLDS_MM = (0.5, 1.0, 2.0)
STEADY = (0.9, 1.0)
FRAME = 0.01
QUANTITIES = ("vacuum_length", "vacuum_area")


def richardson(coarse: float, mid: float, fine: float, ratio: float = 2.0) -> dict[str, float]:
    """Observed order p = log(|mid - coarse| / |fine - mid|) / log(ratio) of three readings on
    grids refined by ``ratio`` and the Richardson limit fine + (fine - mid) / (ratio^p - 1).
    ``monotone`` is 1 when the two differences have one sign; p and the limit are NaN unless
    the readings converge monotonically (same sign, shrinking differences)."""
    d1, d2 = mid - coarse, fine - mid
    monotone = d1 * d2 > 0.0
    if not monotone or abs(d2) >= abs(d1):
        return {"order": math.nan, "limit": math.nan, "monotone": float(monotone)}
    p = math.log(abs(d1) / abs(d2)) / math.log(ratio)
    return {"order": p, "limit": fine + d2 / (ratio**p - 1.0), "monotone": 1.0}


def vacuum_readings(h, x, y, solid, scene) -> dict[str, float]:
    """Vacuum length (m) and area (m^2) at each of ``THRESHOLDS_MM``."""
    from solvers.diagnostics import vacuum_diagnostics

    out = {}
    for mm in THRESHOLDS_MM:
        v = vacuum_diagnostics(h, x, y, solid, scene, threshold=mm * 1e-3)
        out |= {f"{q}_{mm:g}mm": v[q] for q in (*QUANTITIES, "vacuum_open")}
    return out


def run_case(law: str, dx_mm: float) -> dict:
    """One (law, dx) run to STEADY[1] s: window means of the frames' vacuum readings and the
    readings of the window's mean field."""
    from solvers import make_solver, preset

    config = {"dx": dx_mm * 1e-3, "threads": 1}
    make_solver("continuum", LAWS[law], dict(config, dx=8e-3)).step(0.02)  # compile the kernels
    scene = preset(LAWS[law]).model_copy(update={"obs_dx": dx_mm * 1e-3})
    solver = make_solver("continuum", scene, config)
    load_before, cpu0, wall0 = os.getloadavg(), time.process_time(), time.perf_counter()
    frames, sums = [], 0.0
    for k in range(1, round(STEADY[1] / FRAME) + 1):
        obs = solver.step(k * FRAME - solver.t)
        if obs.t >= STEADY[0] - 1e-9:
            d = solver.diagnostics()
            frames.append(vacuum_readings(obs.h, obs.x, obs.y, obs.solid, solver.scene)
                          | {f"solver_{q}": d[q] for q in QUANTITIES})
            sums = sums + obs.h
    h = sums / len(frames)
    mean_field = vacuum_readings(h, obs.x, obs.y, obs.solid, solver.scene)
    frame_mean = {key: float(np.mean([f[key] for f in frames])) for key in frames[0]}
    frame_std = {key: float(np.std([f[key] for f in frames])) for key in frames[0]}
    return {"law": law, "preset": LAWS[law], "dx_mm": dx_mm, "config": config,
            "steady_window_s": STEADY, "n_frames": len(frames), "mean_field": mean_field,
            "frame_mean": frame_mean, "frame_std": frame_std,
            "cpu_s": time.process_time() - cpu0, "wall_s": time.perf_counter() - wall0,
            "load_before": load_before, "load_after": os.getloadavg(),
            "finished_utc": datetime.now(UTC).isoformat(timespec="seconds")}


def analyse(cases: dict[tuple[str, float], dict], grids: tuple[float, ...]) -> dict:
    """Per law and quantity: the mean-field readings at 1 mm by dx, the three finest grids'
    order and Richardson limit, and the tip's 0.5-2 mm spread in cells per dx."""
    out = {}
    for law in LAWS:
        done = [dx for dx in sorted(grids, reverse=True) if (law, dx) in cases]
        row: dict = {"dx_mm": done}
        for q in QUANTITIES:
            values = [cases[law, dx]["mean_field"][f"{q}_1mm"] for dx in done]
            row[q] = values
            row[f"{q}_frames"] = [cases[law, dx]["frame_mean"][f"{q}_1mm"] for dx in done]
            row[f"{q}_richardson"] = (richardson(*values[-3:]) if len(values) >= 3 else None)
        row["tip_spread_cells"] = [
            (cases[law, dx]["mean_field"]["vacuum_length_2mm"]
             - cases[law, dx]["mean_field"]["vacuum_length_0.5mm"]) / (dx * 1e-3) for dx in done]
        out[law] = row
    return out


def table(cases: dict[tuple[str, float], dict]) -> str:
    head = ("| law | dx mm | length mm (0.5 / 1 / 2 mm threshold) | area cm^2 (0.5 / 1 / 2) | "
            "frame-mean length mm (std) | solver's diagnostics() length mm | "
            "tip 0.5-2 mm spread, cells | CPU s |")
    lines = [head, "|---|---:|---|---|---|---:|---:|---:|"]
    for (law, dx), c in sorted(cases.items(), key=lambda kv: (kv[0][0], -kv[0][1])):
        m = c["mean_field"]
        lengths = " / ".join(f"{1e3 * m[f'vacuum_length_{t:g}mm']:.1f}" for t in THRESHOLDS_MM)
        areas = " / ".join(f"{1e4 * m[f'vacuum_area_{t:g}mm']:.2f}" for t in THRESHOLDS_MM)
        spread = (m["vacuum_length_2mm"] - m["vacuum_length_0.5mm"]) / (dx * 1e-3)
        lines.append(f"| {law} | {dx:g} | {lengths} | {areas} | "
                     f"{1e3 * c['frame_mean']['vacuum_length_1mm']:.1f} "
                     f"({1e3 * c['frame_std']['vacuum_length_1mm']:.1f}) | "
                     f"{1e3 * c['frame_mean']['solver_vacuum_length']:.1f} | {spread:.1f} | "
                     f"{c['cpu_s']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--grids", type=float, nargs="+", default=list(GRIDS_MM),
                        help="dx values, mm (default 2 1 0.5 0.25)")
    parser.add_argument("--laws", nargs="+", choices=sorted(LAWS), default=list(LAWS))
    parser.add_argument("--cache", type=Path, default=CACHE)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--report-only", action="store_true", help="run nothing; report the cache")
    args = parser.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    grids = tuple(sorted(args.grids, reverse=True))
    cases = {}
    for law in args.laws:
        for dx in grids:
            path = args.cache / f"{law}-dx{dx:g}.json"
            if not path.exists() and not args.report_only:
                print(f"running {law} dx = {dx:g} mm ...", flush=True)
                path.write_text(json.dumps(run_case(law, dx)))
            if path.exists():
                cases[law, dx] = json.loads(path.read_text())
    print(table(cases))
    analysis = analyse(cases, grids)
    for law, row in analysis.items():
        for q in QUANTITIES:
            r = row[f"{q}_richardson"]
            if r is not None:
                print(f"{law} {q}: order {r['order']:.2f}, Richardson limit {r['limit']:.4g} "
                      f"(three finest of dx = {row['dx_mm']})")
    args.out.write_text(json.dumps({"analysis": analysis, "cases": list(cases.values())},
                                   indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
