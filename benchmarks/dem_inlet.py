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
printed. ``--figure TAG [TAG ...]`` plots stored results instead (u, free surface and solid
fraction along the centre line) to ``docs/figures/dem-inlet-settling.png``.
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
             seed: int, profile: str | None = None,
             solid_fraction: float | None = None) -> dict:
    """Centre-line profiles of the obstacle-free DEM averaged over ``window`` (s)."""
    from solvers import make_solver
    from solvers import preset as load_preset

    scene = load_preset(preset).model_copy(update={"t_end": t_end})
    if solid_fraction is not None:
        scene = scene.model_copy(update={"material": scene.material.model_copy(
            update={"solid_fraction": solid_fraction})})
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
    return {"preset": preset, "config": config, "profile": scene.inlet.profile,
            "material_solid_fraction": scene.material.solid_fraction, "seed": seed, "window_s": list(window),
            "frames": frames, "cpu_s": cpu, "wall_s": wall, "x_m": x.tolist(),
            "u_m_s": np.nan_to_num(u).tolist(),
            "surface_m": (sums["surface"] / frames).tolist(),
            "h_m": (sums["h"] / frames).tolist(),
            "solid_fraction": np.nan_to_num(phi).tolist(),
            "parcel_density_kg_m3": rho_p,
            "inlet_stream_depth_m": solver.describe()["inlet_stream_depth_m"],
            "inlet_solid_fraction": solver.describe().get("inlet_solid_fraction")}


def eq14(x: np.ndarray, x0: float, u0: float, h0: float, delta_deg: float,
         zeta_deg: float = 40.0, g: float = 9.80) -> np.ndarray:
    """Eq. 14's supercritical root u(x) from (u0, h0) at x0 with friction angle delta."""
    z, d = np.radians(zeta_deg), np.radians(delta_deg)
    s1 = np.sin(z) - np.tan(d) * np.cos(z)
    p = 2.0 * g * h0 * np.cos(z)
    return np.array([max(np.roots([1.0, 0.0, -(2.0 * g * s1 * (xi - x0) + u0**2 + p),
                                   p * u0]).real) for xi in x])


def eq14_fit(result: dict, x0: float = 0.17, x1: float = 0.48) -> dict:
    """The friction angle (0.05 deg steps) whose Eq. 14 curve from the run's own (u, free
    surface) at x0 fits u(x) over [x0, x1] best, and the rms misfit up and downstream of
    x = 0.28 m."""
    x, u = np.asarray(result["x_m"]), np.asarray(result["u_m_s"])
    band = (x >= x0) & (x <= x1)
    k = int(np.argmin(abs(x - x0)))
    u0, h0 = u[k], result["surface_m"][k]
    best = min(np.arange(15.0, 30.0, 0.05),
               key=lambda d: float(np.sum((eq14(x[band], x[k], u0, h0, d) - u[band]) ** 2)))
    miss = eq14(x[band], x[k], u0, h0, best) - u[band]
    up = x[band] <= 0.28
    return {"delta_deg": float(best), "rms_up_m_s": float(np.sqrt(np.mean(miss[up] ** 2))),
            "rms_down_m_s": float(np.sqrt(np.mean(miss[~up] ** 2))),
            "max_up_m_s": float(np.abs(miss[up]).max())}


def at(result: dict, key: str, x0: float) -> float:
    x = np.asarray(result["x_m"])
    return float(np.asarray(result[key])[int(np.argmin(abs(x - x0)))])


def figure(tags: list[str]) -> Path:
    """u(x), free surface and solid fraction of the stored results ``tags``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(6.4, 7.2), sharex=True)
    for tag in tags:
        r = json.loads((RESULTS / f"{tag}.json").read_text())
        x = np.asarray(r["x_m"]) * 1e3
        axes[0].plot(x, r["u_m_s"], label=f"{tag} ({r['profile']})")
        axes[1].plot(x, np.asarray(r["surface_m"]) * 1e3)
        axes[2].plot(x, r["solid_fraction"])
    for ax in axes:
        ax.axvline(280.0, color="0.6", lw=0.8, ls="--")
    axes[0].set_ylabel("u (m/s)")
    axes[1].set_ylabel("free surface (mm)")
    axes[2].set_ylabel("solid fraction")
    axes[2].set_xlabel("x (mm)")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"obstacle-free DEM, centre line, mean over {r['window_s']} s", fontsize=9)
    fig.tight_layout()
    out = ROOT / "docs" / "figures" / "dem-inlet-settling.png"
    fig.savefig(out, dpi=110)
    return out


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
    ap.add_argument("--solid-fraction", type=float, default=None,
                    help="material.solid_fraction (the bulk convention, docs/density.md)")
    ap.add_argument("--tag", default="loose")
    ap.add_argument("--figure", nargs="+", metavar="TAG", help="plot stored results")
    ap.add_argument("--fit", nargs="+", metavar="TAG",
                    help="fit Eq. 14 to stored results (see eq14_fit)")
    args = ap.parse_args()
    if args.figure:
        print(figure(args.figure))
        return
    if args.fit:
        for tag in args.fit:
            f = eq14_fit(json.loads((RESULTS / f"{tag}.json").read_text()))
            print(f"{tag}: delta {f['delta_deg']:.2f} deg, rms misfit x <= 0.28 m "
                  f"{f['rms_up_m_s']:.3f} m/s (max {f['max_up_m_s']:.3f}), beyond "
                  f"{f['rms_down_m_s']:.3f} m/s")
        return
    config = {"lateral_width": args.strip, "threads": 1, **json.loads(args.config)}
    result = profiles(args.preset, config, args.t_end, tuple(args.window), args.seed,
                      args.profile, args.solid_fraction)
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
