"""Obstacle representation under refinement: staircase against cut cells on the paper scene.

The paper scene (``paper-2022``, 1.3 s), muscl-hancock, minmod, fidelity auto, one numba
thread, dx = 2, 1, 0.5, 0.25 mm with ``obstacles = "staircase"`` and ``"cut-cell"``, every
case in its own process with the measurement of ``benchmarks/speed_accuracy.py`` (its
``run_case``: diagnostics every 0.01 s, the steady quantities averaged over 0.9-1.0 s).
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
import fnmatch
import json
import math
import subprocess
import sys
from pathlib import Path

import speed_accuracy as SA

RESULTS = SA.ROOT / "benchmarks" / "results" / "obstacle_convergence"
OBSTACLES = ("staircase", "cut-cell")
GRIDS_MM = (2.0, 1.0, 0.5, 0.25)
MARK_START, MARK_END = "<!-- obstacle-axis:start -->", "<!-- obstacle-axis:end -->"
COMPARED = ("h1", "u1", "Fr1", "h2", "ssd_over_d", "vacuum_length")
CASES = {f"{obstacles}-dx{dx:g}": {"solver": "continuum", "config": {
    "dx": dx * 1e-3, "scheme": "muscl-hancock", "obstacles": obstacles, "limiter": "minmod",
    "fidelity": "auto", "threads": SA.THREADS}}
    for dx in GRIDS_MM for obstacles in OBSTACLES}


def run_missing(pattern: str, timeout_s: float) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    for case_id in CASES:
        path = RESULTS / f"{case_id}.json"
        if path.exists() or not fnmatch.fnmatch(case_id, pattern):
            continue
        print(f"running {case_id} ...", flush=True)
        out = subprocess.run([sys.executable, __file__, "--case", case_id], check=True,
                             capture_output=True, text=True, timeout=timeout_s).stdout
        result = json.loads(out.strip().splitlines()[-1])
        path.write_text(json.dumps(result))
        print(f"  {result['cpu_s']:.1f} s CPU", flush=True)


def load() -> dict[str, dict]:
    return {c: json.loads((RESULTS / f"{c}.json").read_text()) for c in CASES
            if (RESULTS / f"{c}.json").exists()}


def richardson(coarse: float, mid: float, fine: float) -> tuple[float, float]:
    """(observed order p, extrapolated limit) from three grids in ratio 2; NaN limit when the
    differences do not shrink (p <= 0) or change sign (no asymptotic range)."""
    p = SA.observed_order(coarse, mid, fine)
    if not math.isfinite(p) or p <= 0.0 or (coarse - mid) * (mid - fine) < 0.0:
        return p, math.nan
    return p, fine + (fine - mid) / (2.0 ** p - 1.0)


def _value(q: str, s: dict[str, float]) -> str:
    v = s[q]
    if q in ("h1", "h2", "vacuum_length"):
        return SA._fmt(v * 1e3, 4)
    return SA._fmt(v, 4)


def section(results: dict[str, dict]) -> list[str]:
    units = {"h1": "h1 mm", "u1": "u1 m/s", "Fr1": "Fr1", "h2": "h2 mm", "ssd_over_d": "SSD/D",
             "vacuum_length": "vacuum mm"}
    lines = [
        "## Obstacle representation (continuum): staircase against cut cells",
        "",
        "`python benchmarks/obstacle_convergence.py`: the paper scene, 1.3 s, muscl-hancock, "
        "minmod, fidelity auto, one thread, each case in its own process; steady means over "
        "0.9-1.0 s. Load average (1 min) before / after each case is given: the machine was shared.",
        "",
        "| case | steps | CPU s | load | " + " | ".join(units[q] for q in COMPARED) + " |",
        "|---|---:|---:|---|" + "---:|" * len(COMPARED),
    ]
    for case_id, r in results.items():
        s = SA.steady(r)
        load = f"{r['load_average_before'][0]:.1f} / {r['load_average_after'][0]:.1f}"
        lines.append(f"| {case_id} | {r['steps']} | {SA._seconds(r['cpu_s'])} | {load} | "
                     + " | ".join(_value(q, s) for q in COMPARED) + " |")
    lines += ["", "Observed order p from 1 / 0.5 / 0.25 mm and the Richardson limit (`-`: the "
              "differences do not shrink monotonically, no asymptotic range):", "",
              "| representation | " + " | ".join(f"{units[q]}: p | limit" for q in COMPARED) + " |",
              "|---|" + "---:|---:|" * len(COMPARED)]
    for obstacles in OBSTACLES:
        ids = [f"{obstacles}-dx{dx:g}" for dx in (1.0, 0.5, 0.25)]
        if not all(i in results for i in ids):
            continue
        s = [SA.steady(results[i]) for i in ids]
        cells = []
        for q in COMPARED:
            p, lim = richardson(*(x[q] for x in s))
            scale = 1e3 if q in ("h1", "h2", "vacuum_length") else 1.0
            cells.append(f"{SA._fmt(p, 2)} | {SA._fmt(lim * scale, 4)}")
        lines.append(f"| {obstacles} | " + " | ".join(cells) + " |")
    return lines


def write_section(lines: list[str], extra: str) -> None:
    text = SA.DOC.read_text()
    body = [MARK_START, *lines, *(["", extra.strip()] if extra.strip() else []), MARK_END]
    block = "\n".join(body)
    if MARK_START in text:
        head, rest = text.split(MARK_START, 1)
        text = head + block + rest.split(MARK_END, 1)[1]
    else:
        text = text.replace("\n## Pareto front", f"\n{block}\n\n## Pareto front", 1)
    SA.DOC.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--cases", default="*", help="glob of case ids to run")
    parser.add_argument("--timeout", type=float, default=3600.0, help="per case, s")
    parser.add_argument("--notes", default="", help="Markdown file appended to the section")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        SA.CASES[args.case] = CASES[args.case]
        print(json.dumps(SA.run_case(args.case)))
        return
    if not args.report_only:
        run_missing(args.cases, args.timeout)
    lines = section(load())
    print("\n".join(lines))
    write_section(lines, Path(args.notes).read_text() if args.notes else "")


if __name__ == "__main__":
    main()
