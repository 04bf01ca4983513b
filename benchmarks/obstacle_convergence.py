"""Obstacle representation under refinement: staircase against cut cells, analytic and paper scene.

Analytic (``tests/continuum/wedge_flow.py``, cheap, run in this process): slip walls at 15
degrees to the grid on a frictionless horizontal bed, dx = 4, 2, 1, 0.5 mm, fidelity full:
the oblique hydraulic jump of a F1 = 4 stream at a wedge (errors of the depth behind the
jump, at the wall, of the jump angle, and the L1 error of h) and a uniform stream along the
wall (largest deviation of h and of the velocity).

The paper scene (``paper-2022``, 1.3 s), muscl-hancock, minmod, fidelity auto, one numba
thread, dx = 2, 1, 0.5, 0.25 mm with ``obstacles = "staircase"`` and ``"cut-cell"``, every
case in its own process with the measurement of the speed-accuracy study
(``speed_accuracy_cases.run_case``: diagnostics every 0.01 s, the steady quantities averaged over 0.9-1.0 s).
Per representation and quantity: the observed order p = log2(|q(1) - q(0.5)| / |q(0.5) -
q(0.25)|) and the Richardson limit q(0.25) + (q(0.25) - q(0.5)) / (2^p - 1) (for p > 0).
Results are cached under ``benchmarks/results/obstacle_convergence/``; the report replaces
the section between its markers in ``docs/speed-accuracy.md`` (nothing else there).

    python benchmarks/obstacle_convergence.py                 # run missing cases, write the section
    python benchmarks/obstacle_convergence.py --report-only
    python benchmarks/obstacle_convergence.py --cases '*dx0.25'
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import speed_accuracy_analysis as SAA
import speed_accuracy_cases as SAC
import speed_accuracy_report as SAR

sys.path.insert(0, str(SAC.ROOT / "tests" / "continuum"))
import wedge_flow as WF  # noqa: E402  (the exact solutions the tests use)

RESULTS = SAC.ROOT / "benchmarks" / "results" / "obstacle_convergence"
OBSTACLES = ("staircase", "cut-cell")
GRIDS_MM = (2.0, 1.0, 0.5, 0.25)
MARK_START, MARK_END = "<!-- obstacle-axis:start -->", "<!-- obstacle-axis:end -->"
COMPARED = ("h1", "u1", "Fr1", "h2", "ssd_over_d", "vacuum_length")
CASES = {f"{obstacles}-dx{dx:g}": {"solver": "continuum", "config": {
    "dx": dx * 1e-3, "scheme": "muscl-hancock", "obstacles": obstacles, "limiter": "minmod",
    "fidelity": "auto", "threads": SAC.THREADS}}
    for dx in GRIDS_MM for obstacles in OBSTACLES}


ANALYTIC_DX_MM = (4.0, 2.0, 1.0, 0.5)


def run_analytic() -> dict[str, dict]:
    """Errors on the wedge and the parallel stream per representation and dx (cached)."""
    from solvers import make_solver

    path = RESULTS / "analytic.json"
    if path.exists():
        return json.loads(path.read_text())
    out: dict[str, dict] = {}
    for obstacles in OBSTACLES:
        for dx_mm in ANALYTIC_DX_MM:
            dx = dx_mm * 1e-3
            config = {"dx": dx, "scheme": "muscl-hancock", "obstacles": obstacles, "fidelity": "full"}
            row = {}
            for name, scene in (("wedge", WF.wedge_scene(dx)), ("parallel", WF.parallel_scene(dx))):
                solver = make_solver("continuum", scene, config)
                solver.step(WF.settle_time())
                o = solver.observe()
                row[name] = (WF.wedge_errors(o.h, o.x, o.y, o.solid) if name == "wedge"
                             else WF.parallel_errors(o.h, o.u, o.v, o.solid))
            out[f"{obstacles}-dx{dx_mm:g}"] = row
            print(f"analytic {obstacles} dx = {dx_mm:g} mm: {row}", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out))
    return out


def analytic_section(rows: dict[str, dict]) -> list[str]:
    lines = [
        f"Slip walls at 15 degrees to the grid, exact solutions (`tests/continuum/wedge_flow.py`; "
        f"muscl-hancock, fidelity full): the weak oblique jump of an F1 = 4 stream at a wedge "
        f"(beta = {math.degrees(WF.BETA):.2f} deg, h2 / h1 = {WF.RATIO:.4f}) and a uniform stream "
        "along the wall. Errors: h2 and h at the wall relative to the exact h2, the jump angle in "
        "degrees (`-`: no attached jump found), L1 of h over h1; the stream's largest deviation of "
        "h and of the velocity (relative) and its L1 of h over h1.",
        "",
        "| representation | dx mm | wedge: h2 | h at wall | beta (deg) | L1(h) | stream: max h | max velocity "
        "| L1(h) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for case_id, row in rows.items():
        obstacles, dx = case_id.rsplit("-dx", 1)
        w, p = row["wedge"], row["parallel"]
        lines.append(f"| {obstacles} | {dx} | {w['h2']:+.2%} | {w['h_wall']:+.2%} | "
                     f"{SAR._fmt(w['beta_deg'], 2)} | {w['l1']:.4f} | {p['h']:.2%} | {p['velocity']:.2%} "
                     f"| {p['l1']:.2e} |")
    return lines


def richardson(coarse: float, mid: float, fine: float) -> tuple[float, float]:
    """(observed order p, extrapolated limit) from three grids in ratio 2; NaN limit when the
    differences do not shrink (p <= 0) or change sign (no asymptotic range)."""
    p = SAA.observed_order(coarse, mid, fine)
    if not math.isfinite(p) or p <= 0.0 or (coarse - mid) * (mid - fine) < 0.0:
        return p, math.nan
    return p, fine + (fine - mid) / (2.0 ** p - 1.0)


def _value(q: str, s: dict[str, float]) -> str:
    v = s[q]
    if q in ("h1", "h2", "vacuum_length"):
        return SAR._fmt(v * 1e3, 4)
    return SAR._fmt(v, 4)


def section(results: dict[str, dict], analytic: dict[str, dict]) -> list[str]:
    units = {"h1": "h1 mm", "u1": "u1 m/s", "Fr1": "Fr1", "h2": "h2 mm", "ssd_over_d": "SSD/D",
             "vacuum_length": "vacuum mm"}
    lines = [
        "## Obstacle representation (continuum): staircase against cut cells",
        "",
        *analytic_section(analytic),
        "",
        "`python benchmarks/obstacle_convergence.py`: the paper scene, 1.3 s, muscl-hancock, "
        "minmod, fidelity auto, one thread, each case in its own process; steady means over "
        "0.9-1.0 s. Load average (1 min) before / after each case is given: the machine was shared.",
        "",
        "| case | steps | CPU s | load | " + " | ".join(units[q] for q in COMPARED) + " |",
        "|---|---:|---:|---|" + "---:|" * len(COMPARED),
    ]
    for case_id, r in results.items():
        s = SAA.steady(r)
        load = f"{r['load_average_before'][0]:.1f} / {r['load_average_after'][0]:.1f}"
        lines.append(f"| {case_id} | {r['steps']} | {SAR._seconds(r['cpu_s'])} | {load} | "
                     + " | ".join(_value(q, s) for q in COMPARED) + " |")
    lines += ["", "Observed order p from three grids in ratio 2 and the Richardson limit (`-`: the "
              "differences do not shrink monotonically, no asymptotic range):", "",
              "| representation | grids mm | " + " | ".join(f"{units[q]}: p | limit" for q in COMPARED)
              + " |", "|---|---|" + "---:|---:|" * len(COMPARED)]
    for obstacles, grids in ((o, g) for g in ((2.0, 1.0, 0.5), (1.0, 0.5, 0.25)) for o in OBSTACLES):
        ids = [f"{obstacles}-dx{dx:g}" for dx in grids]
        if not all(i in results for i in ids):
            continue
        s = [SAA.steady(results[i]) for i in ids]
        cells = []
        for q in COMPARED:
            p, lim = richardson(*(x[q] for x in s))
            scale = 1e3 if q in ("h1", "h2", "vacuum_length") else 1.0
            cells.append(f"{SAR._fmt(p, 2)} | {SAR._fmt(lim * scale, 4)}")
        lines.append(f"| {obstacles} | {' / '.join(f'{g:g}' for g in grids)} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--cases", default="*", help="glob of case ids to run")
    parser.add_argument("--timeout", type=float, default=3600.0, help="per case, s")
    parser.add_argument("--notes", default="", help="Markdown file appended to the section")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        SAC.CASES[args.case] = CASES[args.case]
        print(json.dumps(SAC.run_case(args.case)))
        return
    analytic = run_analytic() if not args.report_only or (RESULTS / "analytic.json").exists() else {}
    if not args.report_only:
        SAC.run_cases_in_processes(__file__, CASES, RESULTS, args.cases, args.timeout)
    lines = section(SAC.load_cached(CASES, RESULTS), analytic)
    print("\n".join(lines))
    SAR.write_study_block(MARK_START, MARK_END, lines,
                         Path(args.notes).read_text() if args.notes else "")


if __name__ == "__main__":
    main()
