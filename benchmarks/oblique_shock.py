"""The continuum's polygon wedge against the exact shallow-water oblique-shock relations.

A supercritical stream on a frictionless horizontal bed split by a symmetric polygon wedge
(``tests/continuum/polygon_wedge.py``), muscl-hancock with cut cells, the default
fidelity (the half domain: the scene is mirror-symmetric), one numba thread:

* attached jumps: for each (F, theta) pair, the jump angle beta and the depth ratio
  h2 / h1 measured after four transits of the stream against the weak-jump solution;
* detachment: per Froude number, a sweep of theta in 0.5 degree steps across theta_max(F)
  (24 transits each, so a detached jump has walked to its stand-off); the jump counts as
  detached when it stands more than two cells ahead of the apex on the centre line. The
  transition angle is the midpoint between the last attached and the first detached theta.

Prints a Markdown report (for docs/obstacles.md) and writes
``benchmarks/results/oblique_shock.json``.

    python benchmarks/oblique_shock.py               # dx = 1 mm (about 2 CPU-minutes)
    python benchmarks/oblique_shock.py --dx 0.002
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "continuum"))
import polygon_wedge as PW  # noqa: E402  (the exact solutions the tests use)

from solvers import make_solver  # noqa: E402

PAIRS = ((3.0, 10.0), (4.0, 15.0), (5.0, 20.0), (6.0, 25.0))
"""(F, theta in degrees) of the attached jumps."""
SWEEPS = {2.0: [18.0 + 0.5 * k for k in range(10)], 3.0: [30.5 + 0.5 * k for k in range(10)]}
"""Per Froude number, the half-angles (degrees) of the detachment sweep."""
DETACHED_CELLS = 2.0
"""A jump standing more than this many cells ahead of the apex is detached."""


def run(f: float, theta_deg: float, dx: float, passes: float):
    """(observation, CPU s) of the wedge scene after ``passes`` transits."""
    start = time.process_time()
    solver = make_solver("continuum", PW.wedge_scene(f, theta_deg, dx), {"dx": dx, "threads": 1})
    solver.step(PW.settle_time(f, passes))
    obs = solver.observe()
    balance = solver.diagnostics()["mass_balance"]
    return obs, time.process_time() - start, balance


def downstream_froude(f: float, beta: float, theta: float, ratio: float) -> float:
    """Froude number behind the jump (tangential speed kept, normal speed over the ratio)."""
    un, ut = f * math.sin(beta) / ratio, f * math.cos(beta)
    return math.hypot(un, ut) / math.sqrt(ratio)


def attached(dx: float) -> list[dict]:
    rows = []
    for f, theta_deg in PAIRS:
        theta = math.radians(theta_deg)
        beta, ratio = PW.weak_jump(f, theta)
        obs, cpu, balance = run(f, theta_deg, dx, 4.0)
        m = PW.measure_jump(obs.h, obs.x, obs.y, obs.solid, theta)
        rows.append({"F": f, "theta_deg": theta_deg, "beta_deg": math.degrees(beta), "ratio": ratio,
                     "F2": downstream_froude(f, beta, theta, ratio), "beta_measured": m["beta_deg"],
                     "ratio_measured": m["ratio"], "cpu_s": cpu, "mass_balance_kg": balance})
    return rows


def detachment(dx: float) -> list[dict]:
    rows = []
    for f, thetas in SWEEPS.items():
        theta_max = math.degrees(PW.max_deflection(f)[0])
        cases = []
        for theta_deg in thetas:
            obs, cpu, _ = run(f, theta_deg, dx, 24.0)
            cases.append({"theta_deg": theta_deg, "standoff_m": PW.standoff(obs.h, obs.x, obs.y),
                          "cpu_s": cpu})
        detached = [c["standoff_m"] > DETACHED_CELLS * dx for c in cases]
        first = next((k for k, d in enumerate(detached) if d), None)
        transition = (0.5 * (thetas[first - 1] + thetas[first]) if first not in (None, 0) else math.nan)
        rows.append({"F": f, "theta_max_deg": theta_max, "transition_deg": transition, "cases": cases})
    return rows


def report(dx: float, pairs: list[dict], sweeps: list[dict]) -> str:
    lines = [f"Attached jumps, dx = {dx * 1e3:g} mm (`python benchmarks/oblique_shock.py --dx {dx:g}`):", "",
             "| F | theta | F behind | beta exact | beta measured | error | h2/h1 exact | measured | error | CPU |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in pairs:
        lines.append(f"| {r['F']:g} | {r['theta_deg']:g} deg | {r['F2']:.2f} | {r['beta_deg']:.3f} deg | "
                     f"{r['beta_measured']:.3f} deg | {r['beta_measured'] - r['beta_deg']:+.3f} deg | "
                     f"{r['ratio']:.4f} | {r['ratio_measured']:.4f} | "
                     f"{100 * (r['ratio_measured'] / r['ratio'] - 1):+.2f} % | {r['cpu_s']:.1f} s |")
    lines += ["", "Detachment (stand-off on the centre line after 24 transits; detached beyond "
              f"{DETACHED_CELLS:g} cells):", "",
              "| F | theta_max (theory) | transition (measured) | difference | stand-off per theta (mm) |",
              "|---|---|---|---|---|"]
    for r in sweeps:
        cells = ", ".join(f"{c['theta_deg']:g}: {1e3 * c['standoff_m']:.0f}" for c in r["cases"])
        lines.append(f"| {r['F']:g} | {r['theta_max_deg']:.2f} deg | {r['transition_deg']:.2f} deg | "
                     f"{r['transition_deg'] - r['theta_max_deg']:+.2f} deg | {cells} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=1e-3, help="grid spacing, m")
    args = parser.parse_args()
    pairs, sweeps = attached(args.dx), detachment(args.dx)
    out = ROOT / "benchmarks" / "results" / "oblique_shock.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"dx": args.dx, "attached": pairs, "detachment": sweeps}, indent=1))
    print(report(args.dx, pairs, sweeps))


if __name__ == "__main__":
    main()
