"""CMA-ES places and turns a splitting wedge to shelter the protected zone (ObstaclePlacement-v1).

A 20 degree, 40 mm wedge (:mod:`granflow_env.placement_shapes`) on the paper's chute; the
action is its centroid (x, y) over the env's admissible region and its heading in
[-45, 45] degrees (0: the apex points upslope), all normalised to [-1, 1]. The objective
is the env's default, ``protect_zone``: minus the mass (kg) in the protected rectangle at
the outflow end while the inlet runs. CMA-ES (the ``cma`` package) minimises minus the
reward in generations of ``--popsize`` until ``--budget`` evaluations are spent (each one env
step: continuum runs to steady state, lattice-interpolated, so up to 4 runs), starting
from the middle of the box (the wedge on the centre line, heading 0). Then the landscape
around the optimum: the reward over a ``--grid`` x ``--grid`` lattice of positions at the
found heading, and the reward against the heading at the found position (``--headings``
values and the found one), drawn to ``--out`` (PNG).

    python examples/cma_wedge_placement.py                       # dx 5 mm, 48 evaluations
    python examples/cma_wedge_placement.py --dx 0.004 --budget 80 --out runs/wedge.png

Needs ``cma`` (in granflow's dev extras: ``pip install cma``). The reward ripples along the
heading by several per cent (the cut cells' merging changes as the wedge turns; measured in
docs/envs.md, Structures), so a found heading can sit on a spike of that ripple: read the
heading plot before trusting it, and confirm at a finer ``--dx``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cma
import gymnasium as gym
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch
from matplotlib.patches import Rectangle

import granflow_env
from granflow_env.rewards import default_zone
from solvers import load_scene

HEADING_RANGE = (-45.0, 45.0)
"""Headings CMA-ES may give the wedge, degrees from +x (downslope)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="paper-2022", help="preset name or scene file")
    parser.add_argument("--dx", type=float, default=0.005, help="continuum grid spacing, m")
    parser.add_argument("--budget", type=int, default=48, help="CMA-ES evaluations (env steps)")
    parser.add_argument("--popsize", type=int, default=8)
    parser.add_argument("--sigma0", type=float, default=0.4, help="initial step, normalised units")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--grid", type=int, default=9, help="landscape positions per axis")
    parser.add_argument("--headings", type=int, default=19, help="landscape headings")
    parser.add_argument("--out", default="runs/cma_wedge_placement.png", help="landscape (PNG)")
    args = parser.parse_args()

    scene = load_scene(args.scene)
    env = gym.make(granflow_env.PLACEMENT_V1, scene=scene, config={"dx": args.dx},
                   structure="wedge", heading_range=HEADING_RANGE)
    placer = env.unwrapped
    x_lo, x_hi, y_lo, y_hi = placer.region
    zone = default_zone(scene)
    print(f"{scene.name}, dx = {args.dx * 1e3:g} mm: a wedge {placer.structure.dimensions}, "
          f"centroid x in [{x_lo:.4f}, {x_hi:.4f}] m, y in [{y_lo:.4f}, {y_hi:.4f}] m, heading in "
          f"{HEADING_RANGE} deg; protected zone x [{zone[0]:.4f}, {zone[1]:.4f}], "
          f"y [{zone[2]:.4f}, {zone[3]:.4f}] m")

    def evaluate(action: np.ndarray) -> tuple[float, dict]:
        env.reset(seed=0)
        _, reward, _, _, info = env.step(np.asarray(action, dtype=np.float64))
        return float(reward), info

    start = time.perf_counter()
    es = cma.CMAEvolutionStrategy(np.zeros(3), args.sigma0,
                                  {"bounds": [-1.0, 1.0], "popsize": args.popsize,
                                   "seed": args.seed, "verbose": -9})
    evaluations, failures = 0, 0
    best = (-np.inf, np.zeros(3), {})
    print(f"{'gen':>4} {'evals':>5} {'best reward (g)':>16} {'x (m)':>8} {'y (m)':>8} "
          f"{'heading':>8} {'wall (s)':>8}")
    while not es.stop() and evaluations < args.budget:
        candidates = es.ask()
        scores = []
        for a in candidates:
            reward, info = evaluate(a)
            evaluations += 1
            failures += "failure" in info
            scores.append(-reward)
            if reward > best[0]:
                best = (reward, np.asarray(a), info)
        es.tell(candidates, scores)
        x, y, heading, *_ = best[2]["placement"][0]
        print(f"{es.countiter:4d} {evaluations:5d} {1e3 * best[0]:16.4f} {x:8.4f} {y:8.4f} "
              f"{heading:8.2f} {time.perf_counter() - start:8.0f}", flush=True)
    wall = time.perf_counter() - start
    reward, action, info = best
    x, y, heading, *_ = info["placement"][0]
    reference, _ = evaluate(np.zeros(3))
    print(f"\nbest placement after {evaluations} evaluations ({failures} infeasible), "
          f"{wall:.0f} s: centroid ({x:.4f}, {y:.4f}) m, heading {heading:.2f} deg, "
          f"reward {1e3 * reward:.4f} g (minus the mass in the zone); the start (centre line, "
          f"heading 0): {1e3 * reference:.4f} g")

    start = time.perf_counter()
    axis = np.linspace(-1.0, 1.0, args.grid)
    landscape = np.array([[evaluate(np.array([ax, ay, action[2]]))[0] for ax in axis]
                          for ay in axis])
    headings = np.unique(np.append(np.linspace(-1.0, 1.0, args.headings), action[2]))
    sweep = np.array([evaluate(np.array([action[0], action[1], h]))[0] for h in headings])
    print(f"landscape: {args.grid}x{args.grid} positions and {args.headings} headings in "
          f"{time.perf_counter() - start:.0f} s")
    env.close()
    plot(args.out, placer, info, zone, axis, landscape, headings, sweep, (x, y, heading, reward))


def plot(out: str, placer, info: dict, zone, axis, landscape, headings, sweep, found) -> None:
    """The position landscape at the found heading and the heading sweep at the found position."""
    x, y, heading, reward = found
    x_lo, x_hi, y_lo, y_hi = placer.region
    xs, ys = x_lo + 0.5 * (axis + 1.0) * (x_hi - x_lo), y_lo + 0.5 * (axis + 1.0) * (y_hi - y_lo)
    degrees = HEADING_RANGE[0] + 0.5 * (headings + 1.0) * (HEADING_RANGE[1] - HEADING_RANGE[0])
    c = placer.base_scene.chute
    fig = Figure(figsize=(12, 4.5))
    left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    mesh = left.pcolormesh(xs, ys, 1e3 * landscape, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=left, label="reward (g): minus the mass in the zone")
    left.add_patch(PolygonPatch(np.asarray(info["obstacles"][0]["vertices"]), closed=True,
                                fill=False, edgecolor="white", lw=1.5, label="best wedge"))
    left.add_patch(Rectangle((zone[0], zone[2]), zone[1] - zone[0], zone[3] - zone[2],
                             fill=False, edgecolor="red", lw=1.5, label="protected zone"))
    left.plot([x], [y], "w+", ms=10)
    left.set(xlim=(c.x_min, c.x_max), ylim=(c.y_min, c.y_max), aspect="equal",
             xlabel="x (m, downslope)", ylabel="y (m)",
             title=f"wedge centroid over the region at heading {heading:.1f} deg")
    left.legend(loc="lower left", fontsize=8)
    right.plot(degrees, 1e3 * sweep, "o-", ms=3)
    right.axvline(heading, color="k", ls=":", label=f"found: {heading:.1f} deg, {1e3 * reward:.3f} g")
    right.set(xlabel="heading (deg from +x)", ylabel="reward (g)",
              title=f"heading at the found centroid ({x:.3f}, {y:.3f}) m")
    right.legend(fontsize=8)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"landscape saved to {out}")


if __name__ == "__main__":
    main()
