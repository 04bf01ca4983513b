"""The DEM's shock readings under the two density conventions (``docs/density.md``).

Runs a preset (``paper-2022``: spheres carry rho_s = 811.54 kg/m^3; ``paper-2022-bulk``:
rho_s is the flowing layer's bulk density, spheres rho_s / phi) with the DEM's defaults plus
any ``--config`` overrides to ``--t-end`` s and averages the shock diagnostics over the frames
in ``--window`` (s, 0.01 s apart): h1 / h2 on the mass-equivalent depth h
(mass / (rho_s area)) and on the free surface (``h1_surface``, ``h2_surface``), u1, Fr1,
SSD/D, the mass on the chute and the parcel count.

    python benchmarks/dem_density.py --preset paper-2022 --tag particle
    python benchmarks/dem_density.py --preset paper-2022-bulk --tag bulk
    python benchmarks/dem_density.py --preset paper-2022-bulk --config '{"inlet_solid_fraction": 0.46}'

Results go to ``benchmarks/results/dem_density/<tag>.json`` (not in git).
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
RESULTS = ROOT / "benchmarks" / "results" / "dem_density"
KEYS = ("h1", "h1_surface", "u1", "Fr1", "h2", "h2_surface", "ssd_over_d", "mass",
        "n_particles", "solid_fraction")
BAND = (0.20, 0.25)
"""Centre-line band (x, m) of the upstream readings, ahead of the cylinder's influence."""


def band_means(obs) -> tuple[float, float, float]:
    """Free surface (m), h (m) and mass-weighted u (m/s) over ``BAND`` on the centre row."""
    j = int(abs(obs.y - 0.5 * (obs.y[0] + obs.y[-1])).argmin())
    cols = (obs.x >= BAND[0]) & (obs.x <= BAND[1])
    h = obs.h[j, cols]
    return (float(obs.surface_height[j, cols].mean()), float(h.mean()),
            float((h * obs.u[j, cols]).sum() / h.sum()))


def readings(preset: str, config: dict, t_end: float, window: tuple[float, float],
             seed: int) -> dict:
    """Window means (and frame counts) of ``KEYS`` for one run."""
    from solvers import make_solver
    from solvers import preset as load_preset

    scene = load_preset(preset).model_copy(update={"t_end": t_end})
    solver = make_solver("dem", scene, config)
    solver.reset(seed=seed)
    rows, start, wall = [], time.process_time(), time.perf_counter()
    while solver.t < t_end - 1e-9:
        obs = solver.step(0.01)
        if solver.t >= window[0] - 1e-9:
            d = solver.diagnostics()
            rows.append([d.get(k, math.nan) for k in KEYS] + list(band_means(obs)))
    values = np.array(rows)
    found = np.isfinite(values)
    names = KEYS + ("band_surface", "band_h", "band_u")
    means = {k: float(np.nanmean(values[:, i])) if found[:, i].any() else math.nan
             for i, k in enumerate(names)}
    return {"preset": preset, "config": config, "seed": seed, "window_s": list(window),
            "band_x_m": list(BAND), "frames": len(rows),
            "found": {k: int(found[:, i].sum()) for i, k in enumerate(KEYS)},
            "means": means, "cpu_s": time.process_time() - start,
            "wall_s": time.perf_counter() - wall,
            "parcel_density_kg_m3": solver.parcel_density,
            "describe": {k: solver.describe()[k] for k in
                         ("inlet_stream_depth_m", "inlet_solid_fraction", "inlet_mass_flow_kg_s",
                          "expected_particles")}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper-2022")
    ap.add_argument("--config", default="{}", help="DEMConfig overrides (JSON)")
    ap.add_argument("--t-end", type=float, default=0.7)
    ap.add_argument("--window", type=float, nargs=2, default=(0.5, 0.7))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tag", default="particle")
    args = ap.parse_args()
    config = {"threads": 1, **json.loads(args.config)}
    result = readings(args.preset, config, args.t_end, tuple(args.window), args.seed)
    result["load"] = os.getloadavg()
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.tag}.json").write_text(json.dumps(result, indent=1))
    m = result["means"]
    print(f"{args.tag}: {args.preset} {config}, window {args.window} s, {result['frames']} frames, "
          f"{result['cpu_s']:.0f} CPU-s, rho_p {result['parcel_density_kg_m3']:.1f} kg/m3")
    print(f"  h1 {m['h1'] * 1e3:.1f} mm, h1_surface {m['h1_surface'] * 1e3:.1f} mm, "
          f"u1 {m['u1']:.3f} m/s, Fr1 {m['Fr1']:.2f}, h2 {m['h2'] * 1e3:.1f} mm, "
          f"h2_surface {m['h2_surface'] * 1e3:.1f} mm, SSD/D {m['ssd_over_d']:.3f}, "
          f"mass {m['mass']:.3f} kg, parcels {m['n_particles']:.0f}, phi_b {m['solid_fraction']:.3f}"
          f" (foot found in {result['found']['h1']} of {result['frames']})")
    print(f"  centre line x in {BAND} m: free surface {m['band_surface'] * 1e3:.1f} mm, "
          f"h {m['band_h'] * 1e3:.1f} mm, u {m['band_u']:.3f} m/s")


if __name__ == "__main__":
    main()
