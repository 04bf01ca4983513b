"""Half domain with mirror-image parcels against the whole width on the paper scene.

Runs ``paper-2022`` with the DEM's defaults (4 mm parcels, E / 10, one thread) on the half
domain (``fidelity="half"``: parcels within 2 r_max + skin of the mirror line interact with
their mirror images, :mod:`solvers.dem.mirror`) and on the whole width
(``fidelity="full"``), for several seeds, to ``T_END`` s (the inlet stays on: the preset
stops it at 1.0 s). For each run it records the V_pa history (every 0.01 s), the CPU time
and the diagnostics of the field averaged over the steady window ``STEADY`` (h1, u1, h2,
vacuum area and length; the mean field as in ``benchmarks/speed_accuracy.py``). The table
compares the seed means of the two fidelities with the run-to-run spread of the seeds
(largest minus smallest seed value within a fidelity): they agree when the difference of
the means is within the larger spread. The V_pa histories are compared by the RMS of the
difference of the seed-mean histories against the largest RMS difference between two seeds
of the same fidelity.

    python benchmarks/dem_symmetry.py run --fidelity half --seeds 1 2 3   # one process each,
    python benchmarks/dem_symmetry.py run --fidelity full --seeds 1 2 3   # in parallel if idle
    python benchmarks/dem_symmetry.py table --write docs/speed-accuracy.md
    python benchmarks/dem_symmetry.py profile    # parcel centres by distance from the line

Results go to ``benchmarks/results/dem_symmetry/`` (JSON, not in git); ``table`` prints the
table with the machine's load and with ``--write`` replaces the section
``SECTION`` of the given Markdown file.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "dem_symmetry"
T_END = 0.7
"""End of each run, s (the flow reaches the cylinder's steady shock by about 0.4 s)."""
STEADY = (0.5, 0.7)
"""Window (s) whose mean field gives the steady diagnostics."""
FRAME = 0.01
QUANTITIES = (("h1", "h1 mm", 1e3), ("u1", "u1 m/s", 1.0), ("h2", "h2 mm", 1e3),
              ("vacuum_area", "vacuum area cm^2", 1e4), ("vacuum_length", "vacuum length mm", 1e3))
SECTION = "## DEM symmetry plane: mirror-image parcels against the whole width"


def run_one(fidelity: str, seed: int, label: str) -> dict:
    from tqdm.auto import tqdm

    from solvers import make_solver
    from solvers.diagnostics import flow_diagnostics

    config = {"fidelity": fidelity, "threads": 1}
    make_solver("dem", "paper-2022", {**config, "particle_scale": 10.0}).step(0.02)  # compile
    load_before = os.getloadavg()
    start, cpu_start = time.perf_counter(), time.process_time()
    solver = make_solver("dem", "paper-2022", config)
    solver.reset(seed=seed)
    frames, sums, n_steady = [], 0.0, 0
    for k in tqdm(range(1, round(T_END / FRAME) + 1), desc=f"{fidelity} seed {seed}"):
        obs = solver.step(k * FRAME - solver.t)
        d = solver.diagnostics()
        frames.append({"t": round(solver.t, 6), "V_pa": obs.V_pa, "mass": d["mass"],
                       "n_simulated": d["n_simulated"],
                       "n_rows": float(solver.system.n + getattr(solver.system, "n_images", 0))})
        if STEADY[0] - 1e-9 <= obs.t <= STEADY[1] + 1e-9:
            sums = sums + np.stack([obs.h, obs.h * obs.u, obs.h * obs.v])
            n_steady += 1
    cpu, wall = time.process_time() - cpu_start, time.perf_counter() - start
    h, m, n = sums / n_steady
    safe = np.where(h > 0.0, h, 1.0)
    mean = flow_diagnostics(h, np.where(h > 0.0, m / safe, 0.0), np.where(h > 0.0, n / safe, 0.0),
                            obs.x, obs.y, obs.solid, solver.scene)
    return {"fidelity": fidelity, "label": label, "seed": seed, "cpu_s": cpu, "wall_s": wall, "t_end": T_END,
            "steady": list(STEADY), "frames": frames,
            "mean_field": {key: float(val) for key, val in mean.items()},
            "sides": solver.describe()["sides"], "reductions": solver.describe()["reductions"],
            "load_average_before": load_before, "load_average_after": os.getloadavg(),
            "finished_utc": datetime.now(UTC).isoformat(timespec="seconds")}


PROFILE_X = (0.10, 0.20)
"""Downslope range (m, upstream of the cylinder) of the centre-line profile."""
PROFILE_TIMES = (0.32, 0.34, 0.36, 0.38, 0.40)
PROFILE_BIN = 1e-3


def centre_profile(fidelity: str, seed: int) -> list[float]:
    """Parcel centres per 1 mm band of distance |y - y_m| from the mirror line (x in
    ``PROFILE_X``, whole-scene counts: the half domain's doubled), mean over
    ``PROFILE_TIMES``."""
    from solvers import make_solver

    solver = make_solver("dem", "paper-2022", {"fidelity": fidelity, "threads": 1})
    solver.reset(seed=seed)
    y_m = solver.scene.mirror_line()
    edges = np.arange(0.0, 12.5 * PROFILE_BIN, PROFILE_BIN)
    counts = np.zeros(len(edges) - 1)
    for t in PROFILE_TIMES:
        solver.step(t - solver.t)
        p = solver.particle_positions()["positions"]
        sel = (p[:, 0] > PROFILE_X[0]) & (p[:, 0] < PROFILE_X[1])
        counts += np.histogram(np.abs(p[sel, 1] - y_m), bins=edges)[0]
    return (counts * (2.0 if solver.strip.mirror_y is not None else 1.0) / len(PROFILE_TIMES)).tolist()


def load() -> dict[str, list[dict]]:
    """Results by label: "half", "full" and any other label run."""
    runs: dict[str, list[dict]] = {"half": [], "full": []}
    for path in sorted(RESULTS.glob("*-seed*.json")):
        r = json.loads(path.read_text())
        runs.setdefault(r.get("label", r["fidelity"]), []).append(r)
    return runs


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


LABELS = {"half": "half, mirror images", "wall": "half, mirror wall", "full": "whole width"}
"""Column titles of the result labels ('wall': the half domain run with a granflow that
still had the frictionless mirror wall on PYTHONPATH)."""


def table(runs: dict[str, list[dict]]) -> tuple[list[str], bool]:
    """Markdown lines comparing each half-domain label with the whole width, and whether
    every quantity of the mirror-image half domain agrees."""
    full = runs["full"]
    halves = [label for label in ("half", "wall") if runs.get(label)]
    head = " | ".join(f"{LABELS[k]} (seeds)" for k in (*halves, "full"))
    checks = " | ".join(f"{LABELS[k]}: difference / spread / agrees" for k in halves)
    lines = [f"| quantity | {head} | {checks} |",
             "|---|" + "---|" * (len(halves) + 1 + len(halves))]
    agree_all = True

    def cells(values):
        return f"{' / '.join(f'{v:.3g}' for v in values)} (mean {np.nanmean(values):.3g})"

    for key, label, scale in QUANTITIES:
        vals = {k: np.array([r["mean_field"][key] for r in runs[k]]) * scale for k in (*halves, "full")}
        out = []
        for k in halves:
            spread = max(np.ptp(vals[k]), np.ptp(vals["full"]))
            diff = abs(np.nanmean(vals[k]) - np.nanmean(vals["full"]))
            agree = bool(np.isfinite(diff) and diff <= spread)
            agree_all &= agree or k != "half"
            out.append(f"{diff:.3g} / {spread:.3g} / {'yes' if agree else 'no'}")
        lines.append(f"| {label} | {' | '.join(cells(vals[k]) for k in (*halves, 'full'))} | "
                     f"{' | '.join(out)} |")
    hist = {k: np.array([[f["V_pa"] for f in r["frames"]] for r in runs[k]]) for k in (*halves, "full")}
    out = []
    for k in halves:
        within = max(_rms(x[i], x[j]) for x in (hist[k], hist["full"])
                     for i, j in itertools.combinations(range(len(x)), 2))
        between = _rms(hist[k].mean(axis=0), hist["full"].mean(axis=0))
        agree = between <= within
        agree_all &= agree or k != "half"
        out.append(f"{between:.3g} / {within:.3g} / {'yes' if agree else 'no'}")
    lines.append(f"| V_pa(t) 0-{T_END:g} s, RMS m/s (spread: RMS of the most different seed "
                 "pair) | " + " | ".join("" for _ in (*halves, "full")) + f" | {' | '.join(out)} |")
    cpu = {k: np.mean([r["cpu_s"] for r in runs[k]]) for k in (*halves, "full")}
    rows = {k: np.mean([np.mean([f["n_rows"] for f in r["frames"]]) for r in runs[k]])
            for k in (*halves, "full")}
    loads = [x for k in (*halves, "full") for r in runs[k]
             for x in (r["load_average_before"][0], r["load_average_after"][0])]
    seeds = sorted({r["seed"] for r in full})
    lines += ["", f"Seeds {seeds}, 0-{T_END:g} s, steady window {STEADY[0]:g}-{STEADY[1]:g} s "
              "(inlet on throughout), one thread each. Mean CPU per run: "
              + ", ".join(f"{LABELS[k]} {cpu[k]:.0f} s ({cpu[k] / cpu['full']:.2f} of the whole "
                          f"width's)" for k in (*halves, "full"))
              + "; array rows (parcels and images) averaged over the frames: "
              + ", ".join(f"{LABELS[k]} {rows[k]:.0f}" for k in (*halves, "full"))
              + f". 1-minute load average at the runs' starts and ends {min(loads):.1f}-"
              f"{max(loads):.1f} on 2 cores (a shared machine; CPU time is the process's own)."]
    profile_path = RESULTS / "profile.json"
    if profile_path.exists():
        prof = json.loads(profile_path.read_text())
        bands = len(prof["full"])
        lines += ["", f"Parcel centres per {PROFILE_BIN * 1e3:g} mm band of distance from the mirror "
                  f"line (x in {PROFILE_X[0]:g}-{PROFILE_X[1]:g} m, mean of t = "
                  f"{', '.join(f'{t:g}' for t in PROFILE_TIMES)} s, seed {prof['seed']}, whole-scene "
                  "counts; `python benchmarks/dem_symmetry.py profile`):", "",
                  "| band mm | " + " | ".join(f"{k}-{k + 1}" for k in range(bands)) + " |",
                  "|---|" + "---|" * bands,
                  "| half, mirror images | " + " | ".join(f"{c:.0f}" for c in prof["half"]) + " |",
                  "| whole width | " + " | ".join(f"{c:.0f}" for c in prof["full"]) + " |"]
    return lines, agree_all


def write_section(path: Path, lines: list[str], agree: bool) -> None:
    verdict = ("Every quantity agrees within the seed spread, so `fidelity=\"auto\"` simulates the "
               "half domain with mirror images for the paper scene." if agree else
               "Not every quantity agrees within the seed spread, so `fidelity=\"auto\"` keeps the "
               "whole width when an obstacle sits on the mirror line. Why images cannot close the "
               "gap: in a mirror-symmetric packing every sphere's centre stays at least its radius "
               "from the plane (a sphere and its own image share x and z and would overlap), and a "
               "sphere touches another sphere's image only when both are pressed within their radii "
               "of the plane. So across the plane a parcel meets almost only its own image, a "
               "contact along y without tangential force: a frictionless wall of twice the "
               "stiffness. The profile shows it: no parcel centre within 2 mm (a radius) of the "
               "line and a layer piled up at one radius in the half domain, parcels spread evenly "
               "up to the line in the whole width, whose instantaneous flow is not symmetric.")
    body = [SECTION, "", "`python benchmarks/dem_symmetry.py` (see its docstring): the paper scene "
            "with the DEM's defaults on the half domain, whose parcels near the mirror line interact "
            "with their mirror images (`solvers.dem.mirror`), against the whole width. Steady "
            "diagnostics of the mean field over the steady window; 'agrees' when the difference of "
            "the seed means is within the run-to-run spread (largest minus smallest seed, the larger "
            "of the two compared settings'). The mirror-wall column is the half domain as it was "
            "before the images (this branch's base commit on PYTHONPATH, `--label wall`).",
            "", *lines, "", verdict, ""]
    text = path.read_text() if path.exists() else ""
    if SECTION in text:
        head, rest = text.split(SECTION, 1)
        tail = rest.split("\n## ", 1)
        text = head + "\n".join(body) + ("\n## " + tail[1] if len(tail) > 1 else "")
    else:
        text = text.rstrip("\n") + "\n\n" + "\n".join(body)
    path.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run")
    run.add_argument("--fidelity", choices=("half", "full"), required=True)
    run.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    run.add_argument("--label", help="results label (default: the fidelity), e.g. 'wall' for "
                     "the half domain of a granflow with the mirror wall on PYTHONPATH")
    prof = sub.add_parser("profile", help="parcel centres by distance from the mirror line")
    prof.add_argument("--seed", type=int, default=1)
    tab = sub.add_parser("table")
    tab.add_argument("--write", type=Path)
    args = parser.parse_args()
    if args.command == "run":
        RESULTS.mkdir(parents=True, exist_ok=True)
        label = args.label or args.fidelity
        for seed in args.seeds:
            result = run_one(args.fidelity, seed, label)
            (RESULTS / f"{label}-seed{seed}.json").write_text(json.dumps(result))
            print(f"{args.fidelity} seed {seed}: CPU {result['cpu_s']:.0f} s, "
                  + ", ".join(f"{k} {result['mean_field'][k]:.4g}" for k, _, _ in QUANTITIES))
        return
    if args.command == "profile":
        RESULTS.mkdir(parents=True, exist_ok=True)
        profile = {"seed": args.seed, "load_before": os.getloadavg()}
        for fidelity in ("half", "full"):
            profile[fidelity] = centre_profile(fidelity, args.seed)
            print(f"{fidelity}: " + " ".join(f"{c:.1f}" for c in profile[fidelity]))
        profile["load_after"] = os.getloadavg()
        (RESULTS / "profile.json").write_text(json.dumps(profile))
        return
    lines, agree = table(load())
    print(f"load now {os.getloadavg()}")
    print("\n".join(lines))
    if args.write:
        write_section(args.write, lines, agree)


if __name__ == "__main__":
    main()
