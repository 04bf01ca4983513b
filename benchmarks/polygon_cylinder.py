"""The paper's cylinder given as a polygon: Table II's diagnostics of both at t = 1.0 s.

``paper-2022`` (muscl-hancock, cut cells, the default fidelity, one numba thread) with its
28 mm cylinder, and with the cylinder replaced by the regular n-gon whose vertices lie on
its circle (the polygon's area is short of the circle's by (2 pi / n)^2 / 6 = 1e-4 at
n = 256). Prints h1, u1, Fr1, h2, SSD/D and the vacuum of both and their relative
differences, and the CPU time of each run.

    python benchmarks/polygon_cylinder.py                # dx = 1 mm, n = 256
    python benchmarks/polygon_cylinder.py --dx 0.002 --n 64
"""

from __future__ import annotations

import argparse
import math
import time

from solvers import make_solver, preset
from solvers.scene import Polygon

QUANTITIES = ("h1", "u1", "Fr1", "h2", "ssd_over_d", "vacuum_length", "vacuum_area", "V_pa")


def circle_polygon(center: tuple[float, float], diameter: float, n: int) -> Polygon:
    """The regular n-gon inscribed in the circle (one vertex at the circle's upstream point)."""
    r = 0.5 * diameter
    return Polygon(vertices=[(center[0] - r * math.cos(2 * math.pi * k / n),
                              center[1] - r * math.sin(2 * math.pi * k / n)) for k in range(n)])


def paper_as_polygon(n: int):
    """``paper-2022`` with its cylinder as an n-gon."""
    scene = preset("paper-2022")
    ob = scene.obstacles[0]
    return scene.model_copy(update={"name": f"paper-2022-{n}-gon",
                                    "obstacles": [circle_polygon(ob.center, ob.diameter, n)]})


def diagnostics_at_one_second(scene, dx: float) -> tuple[dict[str, float], float]:
    start = time.process_time()
    solver = make_solver("continuum", scene, {"dx": dx, "threads": 1})
    solver.step(1.0)
    return solver.diagnostics(), time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=1e-3, help="grid spacing, m")
    parser.add_argument("--n", type=int, default=256, help="polygon vertices")
    args = parser.parse_args()
    cyl, t_cyl = diagnostics_at_one_second(preset("paper-2022"), args.dx)
    gon, t_gon = diagnostics_at_one_second(paper_as_polygon(args.n), args.dx)
    print(f"paper-2022 at t = 1.0 s, dx = {args.dx * 1e3:g} mm: cylinder ({t_cyl:.0f} s CPU) "
          f"against the {args.n}-gon ({t_gon:.0f} s CPU)\n")
    print("| quantity | cylinder | polygon | difference |\n|---|---|---|---|")
    for q in QUANTITIES:
        a, b = cyl[q], gon[q]
        print(f"| {q} | {a:.5g} | {b:.5g} | {100 * (b / a - 1):+.3f} % |")


if __name__ == "__main__":
    main()
