"""Graininess and lanes of the DEM's coarse-grained fields on the default paper run.

Runs ``paper-2022`` with the DEM's defaults (what ``granflow run --preset paper-2022
--solver dem`` does, plus any ``--config`` overrides) to 0.5 s and, at every frame of
``FRAMES`` s (0.01 s apart), coarse-grains the same particles with each kernel width of
``--widths`` (parcel diameters). Over the window x in ``X_WINDOW``, y in ``Y_WINDOW``
(upstream of the cylinder's shock, 20 mm off the side walls) it reports

* the single-frame coefficient of variation of h (std / mean over the window's cells), mean
  and largest over the frames (target < 0.20);
* the lane CV: the CV across y of the time-averaged h, averaged over the window's x first
  (target < 0.05; stripes that follow the inlet show up here);
* in how many frames the shock foot (h1 and u1 of ``solvers.diagnostics``) is found.

    python benchmarks/dem_fields.py                         # defaults, widths 0 .. 1.5
    python benchmarks/dem_fields.py --config '{"size_spread": 0.1}' --seed 2
    python benchmarks/dem_fields.py --run runs/old.h5       # the h frames of a stored run

Results go to ``benchmarks/results/dem_fields/`` (JSON, not in git); the table is printed
with the machine's load.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "dem_fields"
X_WINDOW = (0.170, 0.260)
Y_WINDOW = (0.020, 0.180)
FRAMES = (0.30, 0.50)
FRAME = 0.01


def window(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column and row masks of the measurement window."""
    return ((x >= X_WINDOW[0]) & (x <= X_WINDOW[1]), (y >= Y_WINDOW[0]) & (y <= Y_WINDOW[1]))


def field_metrics(frames: list[np.ndarray], feet: list[bool], x: np.ndarray,
                  y: np.ndarray) -> dict[str, float]:
    """Single-frame CVs, the lane CV and the shock-foot count of h frames (ny, nx)."""
    cols, rows = window(x, y)
    cut = [h[np.ix_(rows, cols)] for h in frames]
    cvs = [float(h.std() / h.mean()) for h in cut]
    profile = np.mean(cut, axis=0).mean(axis=1)
    return {"cv_frame_mean": float(np.mean(cvs)), "cv_frame_max": float(np.max(cvs)),
            "cv_lanes": float(profile.std() / profile.mean()), "frames": len(frames),
            "foot_found": int(sum(feet)), "h_mean_mm": float(np.mean(cut) * 1e3)}


def in_window(t: float) -> bool:
    return FRAMES[0] - 1e-9 <= t <= FRAMES[1] + 1e-9


def measure_run(path: Path) -> dict[str, dict[str, float]]:
    from solvers import read_run

    run = read_run(path)
    frames, feet = [], []
    for k, t in enumerate(run.t):
        if in_window(float(t)):
            frames.append(run.frame(k).h)
            feet.append(math.isfinite(run.diagnostics["h1"][k]))
    return {"stored": field_metrics(frames, feet, run.x, run.y)}


def measure_live(config: dict, seed: int, widths: list[float]) -> tuple[dict, dict]:
    from tqdm.auto import tqdm

    from solvers import make_solver
    from solvers.diagnostics import flow_diagnostics

    solver = make_solver("dem", "paper-2022", config)
    solver.reset(seed=seed)
    frames = {w: [] for w in widths}
    feet = {w: [] for w in widths}
    start = time.perf_counter()
    for k in tqdm(range(1, round(FRAMES[1] / FRAME) + 1), desc="dem paper-2022", unit="frame"):
        solver.step(k * FRAME - solver.t)
        if not in_window(solver.t):
            continue
        for w in widths:
            obs = solver.coarse_grained(w)
            d = flow_diagnostics(obs.h, obs.u, obs.v, obs.x, obs.y, obs.solid, solver.scene)
            frames[w].append(obs.h)
            feet[w].append(math.isfinite(d["h1"]) and math.isfinite(d["u1"]))
    info = {"wall_s": time.perf_counter() - start, "n_particles": solver.diagnostics()["n_particles"],
            "describe_reductions": solver.describe()["reductions"]}
    x, y = solver.coarse_grained().x, solver.coarse_grained().y
    return {f"{w:g}": field_metrics(frames[w], feet[w], x, y) for w in widths}, info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", type=Path, help="measure the h frames of this run file instead")
    parser.add_argument("--config", default="{}", help="DEM config overrides (JSON)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--widths", default="0,0.25,0.5,0.75,1,1.5",
                        help="kernel widths to compare, parcel diameters")
    parser.add_argument("--label", help="name of the result file (default from the options)")
    args = parser.parse_args()
    load_before = os.getloadavg()
    if args.run:
        results, info = measure_run(args.run), {"run": str(args.run)}
        label = args.label or args.run.stem
    else:
        config = json.loads(args.config)
        widths = [float(w) for w in args.widths.split(",")]
        results, info = measure_live(config, args.seed, widths)
        info |= {"config": config, "seed": args.seed}
        name = "-".join(f"{k}{v}" for k, v in sorted(config.items())) or "defaults"
        label = args.label or f"{name}-seed{args.seed}"
    info |= {"load_before": load_before, "load_after": os.getloadavg()}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{label}.json").write_text(json.dumps({"results": results, "info": info},
                                                      indent=2, default=str))
    print(f"# {label}: {json.dumps({k: v for k, v in info.items() if k != 'describe_reductions'}, default=str)}")
    print("| cg_width (d) | CV single frame (mean / max) | lane CV | shock foot found | mean h (mm) |")
    print("|---|---|---|---|---|")
    for w, m in results.items():
        print(f"| {w} | {m['cv_frame_mean']:.3f} / {m['cv_frame_max']:.3f} | {m['cv_lanes']:.3f} "
              f"| {m['foot_found']}/{m['frames']} | {m['h_mean_mm']:.2f} |")


if __name__ == "__main__":
    main()
