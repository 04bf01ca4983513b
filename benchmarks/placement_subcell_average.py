"""How far averaging over sub-cell offsets smooths a wedge's reward along its heading (prints a table).

The continuum's solution depends on where an obstacle's corners sit in their cells (several
per cent of the protect-zone reward at dx = 2 mm, docs/obstacles.md), and a turn moves them.
This study scores the default wedge of ``granflow/ObstaclePlacement-v1`` (protect_zone,
paper-2022, lattice off: single runs) at headings ``--heading-span`` in ``--heading-step``
steps, each at ``--k`` x ``--k`` offsets of the whole wedge, the midpoints of a k x k split of
one cell about the reference point (``--x``, ``--y``). The mean over all offsets is a k-point
rule per axis for the reward's average over the wedge's place in a cell; every second offset
per axis gives the rules of k / 2 points from the same runs. Per rule: the ripple (largest
deviation from a quadratic fit over the mean |reward|, :func:`placement_ripple.ripple`), the
largest step between neighbouring headings and the local maxima.

    python benchmarks/placement_subcell_average.py --k 4 --json runs.json
    python benchmarks/placement_subcell_average.py --report runs.json   # the table again
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np
from placement_ripple import ripple, smoothness
from tqdm import tqdm

import granflow_env  # noqa: F401  (registers the envs)


def score_offsets(args) -> dict:
    """Rewards (kg) per heading: a (k, k) list over the x and y offsets."""
    env = gym.make("granflow/ObstaclePlacement-v1", structure="wedge", heading_range=(-45.0, 45.0),
                   config={"dx": args.dx}, normalized_actions=False, lattice=False)
    offsets = [(-0.5 + (i + 0.5) / args.k) * args.dx for i in range(args.k)]
    headings = np.round(np.arange(args.heading_span[0], args.heading_span[1] + 1e-9,
                                  args.heading_step), 6)
    runs: dict = {"dx": args.dx, "x": args.x, "y": args.y, "k": args.k, "offsets": offsets,
                  "headings": headings.tolist(), "rewards": []}
    for heading in tqdm(headings, desc="headings"):
        table = []
        for ox in offsets:
            row = []
            for oy in offsets:
                env.reset(seed=0)
                _, reward, _, _, info = env.step(np.array([args.x + ox, args.y + oy, heading]))
                if "failure" in info:
                    raise RuntimeError(info["termination"])
                row.append(float(reward))
            table.append(row)
        runs["rewards"].append(table)
    env.close()
    return runs


def report(runs: dict) -> None:
    headings = np.array(runs["headings"])
    rewards = np.array(runs["rewards"])  # (headings, k, k)
    k = runs["k"]
    print(f"\nwedge reference point ({runs['x']}, {runs['y']}) m, dx {runs['dx'] * 1e3:g} mm, "
          f"{len(headings)} headings, {k} x {k} offsets")
    print("\n| rule | runs per heading | ripple vs quadratic fit | largest step (% of mean) "
          "| local maxima |")
    print("| --- | ---: | ---: | ---: | ---: |")
    rules = [(f"{k} x {k} offsets", rewards.mean(axis=(1, 2)), k * k)]
    if k % 2 == 0 and k > 2:
        for a in (0, 1):
            for b in (0, 1):
                rules.append((f"{k // 2} x {k // 2} offsets (x from {a}, y from {b}, every second)",
                              rewards[:, a::2, b::2].mean(axis=(1, 2)), k * k // 4))
    singles = [ripple(headings, rewards[:, i, j])[0] for i in range(k) for j in range(k)]
    for name, r, n in rules:
        rip, _ = ripple(headings, r)
        step = float(np.max(np.abs(np.diff(r))) / np.mean(np.abs(r)))
        print(f"| {name} | {n} | {rip:.2%} | {step:.2%} | "
              f"{smoothness(headings, r, 1.0)['local_maxima']} |")
    print(f"| one offset (each of the {k * k}) | 1 | {min(singles):.2%} to {max(singles):.2%} "
          f"(median {np.median(singles):.2%}) | | |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=0.002)
    parser.add_argument("--x", type=float, default=0.301, help="reference point x, m")
    parser.add_argument("--y", type=float, default=0.099, help="reference point y, m")
    parser.add_argument("--k", type=int, default=4, help="offsets per axis")
    parser.add_argument("--heading-step", type=float, default=0.5, help="degrees")
    parser.add_argument("--heading-span", type=float, nargs=2, default=(-20.0, 20.0))
    parser.add_argument("--json", help="write the runs here")
    parser.add_argument("--report", help="print the table of runs written before, run nothing")
    args = parser.parse_args()
    if args.report:
        with open(args.report) as f:
            report(json.load(f))
        return
    print(f"load average at the start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    start = time.perf_counter()
    runs = score_offsets(args)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(runs, f)
    report(runs)
    print(f"\n{time.perf_counter() - start:.0f} s wall; load average at the end: "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
