"""Ripple of the ObstaclePlacement protect-zone reward along a line of positions (prints tables).

A design optimiser sees the reward as a function of the obstacle's position; on a grid of
cells it should be smooth, not ripple with the cell size. One cylinder (the paper's 28 mm)
at x = 0.30 m, y from 0.085 to 0.115 m in steps of ``--step`` (default 0.1 mm),
``--id`` (default ``granflow/ObstaclePlacement-v1``, lattice-smoothed; v0: single runs)
with its defaults (``protect_zone`` reward, run to steady state, the reward read over the
steady window; the continuum's defaults, cut-cell obstacles, with ``--config``
on top) on the continuum at dx = 4, 2 and 1 mm. The ripple is the largest deviation of the reward from a quadratic
least-squares fit along the line, over the mean |reward|; :func:`smoothness` gives the
issue's criteria: local maxima, finite differences against the fit's slope where the
fitted change over one cell exceeds the fit's largest residual, the fit's axis. Then 7 placements spread over
the admissible region (cell-aligned and off-grid) are ranked at dx = 2 and 1 mm.

    python benchmarks/placement_ripple.py                       # both tables
    python benchmarks/placement_ripple.py --dx 0.004 0.002      # the line at 4 and 2 mm only
    python benchmarks/placement_ripple.py --config '{"obstacles": "staircase"}'
    python benchmarks/placement_ripple.py --id granflow/ObstaclePlacement-v0 --step 0.0005
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import granflow_env  # noqa: F401  (registers the envs)

X_OBSTACLE = 0.30
Y_RANGE = (0.085, 0.115)
PLACEMENTS = [(0.2000, 0.1000), (0.2500, 0.0700), (0.2750, 0.1300), (0.3003, 0.0851),
              (0.3255, 0.1127), (0.3450, 0.0602), (0.2247, 0.1441)]
"""(x, y), m: cell centres and faces of the 1 and 2 mm grids (0.2000, 0.2500, ...) and
positions off both grids, over the default admissible region (x 0.1995-0.348 m, y 0.028-0.172 m)."""


def rewards(env_id: str, config: dict, positions, desc: str) -> tuple[np.ndarray, list[dict]]:
    env = gym.make(env_id, config=config, normalized_actions=False)
    out, infos = [], []
    for x, y in tqdm(positions, desc=desc, leave=False):
        env.reset(seed=0)
        _, reward, _, _, info = env.step(np.array([x, y]))
        out.append(reward)
        infos.append({"t": info["t"], "steady": info["steady"], "placement": info["placement"]})
    env.close()
    return np.array(out), infos


def ripple(y: np.ndarray, r: np.ndarray) -> tuple[float, np.ndarray]:
    """(largest |r - quadratic fit| / mean |r|, the fit)."""
    fit = np.polyval(np.polyfit(y, r, 2), y)
    return float(np.max(np.abs(r - fit)) / np.mean(np.abs(r))), fit


def smoothness(y: np.ndarray, r: np.ndarray, cell: float, rtol: float = 1e-9) -> dict:
    """The issue's criteria for a line of rewards r(y) (y in m, uniform steps; ``cell``: the
    compute cell, m): interior local maxima (a flat top counts once); finite differences of
    the opposite sign to the quadratic fit's slope at their midpoint (a zero difference, a
    flat top, is not opposite), counted where the fitted change over one cell exceeds the
    fit's largest residual; the fit's axis (vertex), m; the largest mirror difference
    |r(y) - r(2 y_mid - y)| over mean |r|. Differences between neighbours below ``rtol``
    times mean |r| (round-off of the interpolation) count as zero."""
    coef = np.polyfit(y, r, 2)
    residual = float(np.max(np.abs(r - np.polyval(coef, y))))
    step = np.diff(r)
    step[np.abs(step) <= rtol * np.mean(np.abs(r))] = 0.0
    signs = np.sign(step[step != 0.0])
    maxima = int(np.sum((signs[:-1] > 0) & (signs[1:] < 0)))  # a rise, then a fall
    mid = 0.5 * (y[1:] + y[:-1])
    slope = np.polyval(np.polyder(coef), mid)
    fd = step / np.diff(y)
    checked = np.abs(slope) * cell > residual
    return {"local_maxima": maxima, "fd_checked": int(checked.sum()),
            "fd_wrong_sign": int(np.sum(checked & (fd * slope < 0.0))),
            "axis": float(-coef[1] / (2.0 * coef[0])), "fit_residual": residual,
            "mirror": float(np.max(np.abs(r - r[::-1])) / np.mean(np.abs(r)))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, nargs="+", default=[4e-3, 2e-3, 1e-3])
    parser.add_argument("--rank-dx", type=float, nargs="*", default=[2e-3, 1e-3])
    parser.add_argument("--step", type=float, default=1e-4, help="line step, m")
    parser.add_argument("--y-range", type=float, nargs=2, default=Y_RANGE, help="line ends, m")
    parser.add_argument("--id", default="granflow/ObstaclePlacement-v1")
    parser.add_argument("--config", default="{}", help="continuum config (JSON) besides dx")
    parser.add_argument("--json", help="also write the raw numbers here")
    args = parser.parse_args()
    base = json.loads(args.config)  # the env and solver defaults besides these fields
    print(f"load average at the start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"{args.id}, config {base}")
    y_line = np.round(np.arange(args.y_range[0], args.y_range[1] + 1e-9, args.step), 7)
    raw: dict = {"line": {}, "rank": {}}
    print()
    print("| dx (mm) | rewards (kg): min / mean / max | ripple vs quadratic fit | local maxima "
          "| FD signs wrong / checked | fit axis (mm) | mirror diff | stop times (s) | wall (s) |")
    print("| ---: | --- | ---: | ---: | ---: | ---: | ---: | --- | ---: |")
    for dx in args.dx:
        start = time.perf_counter()
        r, infos = rewards(args.id, {**base, "dx": dx}, [(X_OBSTACLE, y) for y in y_line],
                           f"line dx={dx * 1e3:g} mm")
        rip, _ = ripple(y_line, r)
        crit = smoothness(y_line, r, dx)
        stops = sorted({round(i["t"], 3) for i in infos})
        raw["line"][dx] = {"y": y_line.tolist(), "reward": r.tolist(), "t": [i["t"] for i in infos],
                           "criteria": crit}
        print(f"| {dx * 1e3:g} | {r.min():.5f} / {r.mean():.5f} / {r.max():.5f} | {rip:.2%} "
              f"| {crit['local_maxima']} | {crit['fd_wrong_sign']} / {crit['fd_checked']} "
              f"| {crit['axis'] * 1e3:.3f} | {crit['mirror']:.1e} "
              f"| {', '.join(f'{t:g}' for t in stops)} | {time.perf_counter() - start:.0f} |", flush=True)
    if args.rank_dx:
        print()
        ranks = {}
        for dx in args.rank_dx:
            r, _ = rewards(args.id, {**base, "dx": dx}, PLACEMENTS, f"placements dx={dx * 1e3:g} mm")
            ranks[dx] = (r, np.argsort(np.argsort(-r)))
            raw["rank"][dx] = r.tolist()
        head = " | ".join(f"reward at {dx * 1e3:g} mm (kg) | rank" for dx in args.rank_dx)
        print(f"| placement (x, y) m | {head} |")
        print("| --- |" + " ---: | ---: |" * len(args.rank_dx))
        for k, (x, y) in enumerate(PLACEMENTS):
            cells = " | ".join(f"{ranks[dx][0][k]:.5f} | {ranks[dx][1][k] + 1}" for dx in args.rank_dx)
            print(f"| ({x:.4f}, {y:.4f}) | {cells} |")
        orders = [tuple(ranks[dx][1]) for dx in args.rank_dx]
        print(f"\nsame ranking at every dx: {all(o == orders[0] for o in orders)}")
    print(f"load average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(raw, f)


if __name__ == "__main__":
    main()
