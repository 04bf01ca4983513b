"""The DEM's obstacle-free flow along the chute: how the inlet stream settles.

Runs ``paper-2022-no-obstacle`` (or ``--preset``) with the DEM's defaults on a periodic
cross-slope strip of ``--strip`` m (the scene is one-dimensional, so the strip stands for
the whole width) plus any ``--config`` overrides, and averages the centre-line fields over
the frames in ``--window`` (s): downslope velocity u(x), free-surface height, mass-equivalent
depth h (mass / (material.density area)) and column solid fraction h_solid / surface, where
h_solid is the solid volume per area. Also reports the Eq. 14 steady state of the DEM's
basal friction for comparison of u.

    python benchmarks/dem_inlet.py                                  # today's default inlet
    python benchmarks/dem_inlet.py --config '{"inlet_solid_fraction": 0.46}' --tag settled
    python benchmarks/dem_inlet.py --preset paper-2022-bulk --tag bulk

Results go to ``benchmarks/results/dem_inlet/<tag>.json`` (not in git); a summary table is
printed.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "dem_inlet"
STATIONS = (0.16, 0.18, 0.20, 0.22, 0.25, 0.28, 0.32, 0.40)


def profiles(preset: str, config: dict, t_end: float, window: tuple[float, float],
             seed: int, profile: str | None = None) -> dict:
    """Centre-line profiles of the obstacle-free DEM averaged over ``window`` (s)."""
    from solvers import make_solver
    from solvers import preset as load_preset

    scene = load_preset(preset).model_copy(update={"t_end": t_end})
    if profile is not None:
        scene = scene.model_copy(update={"inlet": scene.inlet.model_copy(
            update={"profile": profile})})
    solver = make_solver("dem", scene, config)
    solver.reset(seed=seed)
    rho_p = solver.parcel_density
    sums = {k: 0.0 for k in ("u", "surface", "h", "h_solid")}
    frames, start, wall = 0, time.process_time(), time.perf_counter()
    while solver.t < t_end - 1e-9:
        obs = solver.step(0.01)
        if obs.t < window[0] - 1e-9:
            continue
        j = obs.h.shape[0] // 2
        mass_area = obs.h[j] * scene.material.density
        sums["u"] = sums["u"] + obs.u[j] * mass_area
        sums["surface"] = sums["surface"] + obs.surface_height[j]
        sums["h"] = sums["h"] + obs.h[j]
        sums["h_solid"] = sums["h_solid"] + mass_area / rho_p
        frames += 1
    cpu, wall = time.process_time() - start, time.perf_counter() - wall
    mass = sums["h"] * scene.material.density
    with np.errstate(invalid="ignore", divide="ignore"):
        u = sums["u"] / mass
        phi = sums["h_solid"] / sums["surface"]
    x = obs.x
    return {"preset": preset, "config": config, "profile": scene.inlet.profile, "seed": seed, "window_s": list(window),
            "frames": frames, "cpu_s": cpu, "wall_s": wall, "x_m": x.tolist(),
            "u_m_s": np.nan_to_num(u).tolist(),
            "surface_m": (sums["surface"] / frames).tolist(),
            "h_m": (sums["h"] / frames).tolist(),
            "solid_fraction": np.nan_to_num(phi).tolist(),
            "parcel_density_kg_m3": rho_p,
            "inlet_stream_depth_m": solver.describe()["inlet_stream_depth_m"],
            "inlet_solid_fraction": solver.describe().get("inlet_solid_fraction")}


def at(result: dict, key: str, x0: float) -> float:
    x = np.asarray(result["x_m"])
    return float(np.asarray(result[key])[int(np.argmin(abs(x - x0)))])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper-2022-no-obstacle")
    ap.add_argument("--config", default="{}", help="DEMConfig overrides (JSON)")
    ap.add_argument("--strip", type=float, default=0.04, help="lateral_width, m")
    ap.add_argument("--t-end", type=float, default=0.5)
    ap.add_argument("--window", type=float, nargs=2, default=(0.35, 0.5))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile", choices=("uniform", "linear"), default=None,
                    help="the scene's inlet velocity profile (default: the preset's)")
    ap.add_argument("--tag", default="loose")
    args = ap.parse_args()
    config = {"lateral_width": args.strip, "threads": 1, **json.loads(args.config)}
    result = profiles(args.preset, config, args.t_end, tuple(args.window), args.seed,
                      args.profile)
    result["load"] = os.getloadavg()
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.tag}.json").write_text(json.dumps(result, indent=1))
    print(f"{args.tag}: {args.preset} {config}, window {args.window} s, "
          f"{result['cpu_s']:.0f} CPU-s, stream depth {result['inlet_stream_depth_m'] * 1e3:.1f} mm")
    print(" x (m)   u (m/s)  surface (mm)  h (mm)  phi")
    for x0 in STATIONS:
        print(f" {x0:.2f}   {at(result, 'u_m_s', x0):6.3f}   {at(result, 'surface_m', x0) * 1e3:8.1f}"
              f"   {at(result, 'h_m', x0) * 1e3:6.1f}  {at(result, 'solid_fraction', x0):.3f}")


if __name__ == "__main__":
    main()
