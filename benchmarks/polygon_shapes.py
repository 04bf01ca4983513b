"""Protection structures on the paper's chute: stability, conservation and cost of polygons.

``paper-2022`` (muscl-hancock, cut cells, the default fidelity, one numba thread) to
t = 1.0 s with its cylinder replaced by a V-deflector, a dam anchored at the side y = 0,
a catching dam across the slope and a wedge turned 7 degrees off the flow, at dx = 2 and
1 mm. Prints h2, SSD/D, the vacuum area, the mass balance over the inflow, the steps and
the CPU time of each run (a small cell would show as a collapsed time step: compare the
steps with the cylinder's).

    python benchmarks/polygon_shapes.py
"""

from __future__ import annotations

import time

from solvers import Polygon, Scene, make_solver, preset

CASES = {
    "cylinder (paper-2022)": None,
    "V-deflector, apex (0.27, 0.10), 35 deg, arms 50 mm, 4 mm thick":
        [Polygon.v_deflector((0.27, 0.1), 35.0, 0.05, 0.004)],
    "dam anchored at y = 0, (0.25, 0) to (0.35, 0.07), 6 mm":
        [Polygon(vertices=[(0.25, 0.0), (0.256, 0.0), (0.356, 0.07), (0.35, 0.07)])],
    "catching dam across the slope at x = 0.40, y 0.03-0.17, 6 mm":
        [Polygon.wall((0.40, 0.03), (0.40, 0.17), 0.006)],
    "wedge 25 deg, 50 mm, heading 7 deg": [Polygon.wedge((0.27, 0.093), 25.0, 0.05, heading_deg=7.0)],
}


def main() -> None:
    base = preset("paper-2022")
    print("| structure | dx | mode | h2 (mm) | SSD/D | vacuum (m^2) | mass balance / inflow | steps | CPU |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, obstacles in CASES.items():
        scene = base if obstacles is None else Scene.model_validate(
            base.model_dump() | {"obstacles": [o.model_dump() for o in obstacles]})
        for dx in (2e-3, 1e-3):
            start = time.process_time()
            solver = make_solver("continuum", scene, {"dx": dx, "threads": 1})
            solver.step(1.0)
            d = solver.diagnostics()
            print(f"| {name} | {dx * 1e3:g} mm | {solver.grid.mode} | {1e3 * d['h2']:.1f} | "
                  f"{d['ssd_over_d']:.3f} | {d['vacuum_area']:.2e} | {d['mass_balance'] / d['mass_in']:.0e} | "
                  f"{solver.steps} | {time.process_time() - start:.1f} s |")


if __name__ == "__main__":
    main()
