"""Table II per earth-pressure option: the paper scene with K = 1 and with Savage-Hutter's K.

Runs ``paper-2022`` (basal friction tan 18 deg) and ``paper-2022-tan-21.5`` (tan 21.5 deg, the
DEM's wall-particle angle) on the continuum defaults (muscl-hancock, cut cells, auto fidelity)
to 1.0 s, each with hydrostatic pressure (K = 1) and with Savage-Hutter's active / passive K
(internal angle 26 deg, the grains' static inter-particle angle; the basal angle is the law's
delta), and prints h1, u1, Fr1, h2, SSD/D as the mean of the diagnostics of the frames every
10 ms over 0.9-1.0 s (the reading of docs/validation.md's Table II), with the steps and CPU time.
Nothing is cached or written.

    python benchmarks/earth_pressure.py                 # dx = 1 mm
    python benchmarks/earth_pressure.py --dx 0.002 --ramp 1 0.3
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from solvers import CoulombFriction, make_solver, preset
from solvers.scene import SavageHutterPressure

KEYS = (("h1 (mm)", "h1", 1e3), ("u1 (m/s)", "u1", 1.0), ("Fr1", "Fr1", 1.0), ("h2 (mm)", "h2", 1e3),
        ("SSD / D", "ssd_over_d", 1.0))
EXPERIMENT = {"h1": 0.0119, "u1": 1.53, "Fr1": 5.11, "h2": 0.072, "ssd_over_d": 0.21}
PRESETS = {"paper-2022": "tan 18", "paper-2022-tan-21.5": "tan 21.5"}
"""The scenes read, by the basal friction they carry."""
STEADY = (0.9, 1.0)
FRAME = 0.01


def reading(preset_name: str, earth: SavageHutterPressure | None, dx: float) -> dict[str, float]:
    """The steady Table II values of one run, its steps and CPU seconds."""
    scene = preset(preset_name)
    law = CoulombFriction(delta_deg=scene.friction.delta_deg, earth_pressure=earth)
    scene = scene.model_copy(update={"friction": law, "inlet_schedule": [], "t_end": STEADY[1]})
    solver = make_solver("continuum", scene, {"dx": dx, "threads": 1})
    start = time.process_time()
    solver.step(STEADY[0])
    frames = [solver.diagnostics()]
    for _ in range(round((STEADY[1] - STEADY[0]) / FRAME)):
        solver.step(FRAME)  # a duration
        frames.append(solver.diagnostics())
    out = {key: float(np.nanmean([f[key] for f in frames])) for _, key, _ in KEYS}
    return out | {"steps": solver.steps, "cpu_s": time.process_time() - start}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dx", type=float, default=1e-3, help="grid spacing, m (default 0.001)")
    parser.add_argument("--ramp", type=float, nargs="+", default=[SavageHutterPressure().ramp],
                        help="Savage-Hutter switching ramp(s) (default: the schema's)")
    parser.add_argument("--internal-deg", type=float, default=26.0)
    parser.add_argument("--presets", nargs="+", default=list(PRESETS), choices=list(PRESETS),
                        help="scenes to read (default: both)")
    args = parser.parse_args()
    print(f"dx = {args.dx * 1e3:g} mm, internal angle {args.internal_deg:g} deg, machine "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    columns = {}
    for name in args.presets:
        label = PRESETS[name]
        columns[f"{label}, K = 1"] = reading(name, None, args.dx)
        print(f"{label}, K = 1: {columns[f'{label}, K = 1']}", flush=True)
        for ramp in args.ramp:
            earth = SavageHutterPressure(internal_deg=args.internal_deg, ramp=ramp)
            delta = preset(name).friction.delta_deg
            k_act, k_pass = earth.coefficients(delta)
            column = f"{label}, Savage-Hutter K {k_act:.3f}/{k_pass:.3f} (ramp {ramp:g})"
            columns[column] = reading(name, earth, args.dx)
            print(f"{column}: {columns[column]}", flush=True)
    head = list(columns) + ["experiment"]
    print("\n| quantity | " + " | ".join(head) + " |")
    print("|---|" + "---:|" * len(head))
    for label, key, scale in KEYS:
        cells = [f"{c[key] * scale:.3g}" if math.isfinite(c[key]) else "-" for c in columns.values()]
        print(f"| {label} | " + " | ".join(cells + [f"{EXPERIMENT[key] * scale:.3g}"]) + " |")
    print("| steps | " + " | ".join(str(c["steps"]) for c in columns.values()) + " | |")
    print("| CPU (s) | " + " | ".join(f"{c['cpu_s']:.0f}" for c in columns.values()) + " | |")
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
