"""Ripple of the ObstaclePlacement protect-zone reward for a polygon structure: along a line
of positions and along a sweep of headings (prints a table).

``granflow/ObstaclePlacement-v1`` with ``structure`` (default the 20 degree, 40 mm wedge
of :mod:`granflow_env.placement_shapes`) on paper-2022 with the continuum at ``--dx``:
the heading swept from -20 to 20 degrees in ``--heading-step`` (0.5) degree steps with the
reference point at (``--x``, ``--y``), and the reference point moved along y from 85 to
115 mm in ``--step`` (0.1 mm) steps at heading 0. The ripple is the largest deviation of
the reward from a quadratic least-squares fit along the line, over the mean |reward|
(:func:`placement_ripple.ripple`), with :func:`placement_ripple.smoothness`'s criteria.

    python benchmarks/placement_heading_ripple.py --dx 0.002
    python benchmarks/placement_heading_ripple.py --dx 0.002 --lines heading --lattice off
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np
from placement_ripple import ripple, smoothness

import granflow_env  # noqa: F401  (registers the envs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=0.002)
    parser.add_argument("--structure", default="wedge")
    parser.add_argument("--dimensions", default="{}", help="fixed dimensions (JSON)")
    parser.add_argument("--x", type=float, default=0.30, help="reference point x, m")
    parser.add_argument("--y", type=float, default=0.10, help="reference point y (heading line), m")
    parser.add_argument("--heading-step", type=float, default=0.5, help="degrees")
    parser.add_argument("--heading-span", type=float, nargs=2, default=(-20.0, 20.0))
    parser.add_argument("--step", type=float, default=1e-4, help="position line step, m")
    parser.add_argument("--y-range", type=float, nargs=2, default=(0.085, 0.115))
    parser.add_argument("--lines", nargs="+", default=["heading", "position"],
                        choices=["heading", "position"])
    parser.add_argument("--config", default="{}", help="continuum config (JSON) besides dx")
    parser.add_argument("--json", help="also write the raw numbers here")
    args = parser.parse_args()
    env = gym.make("granflow/ObstaclePlacement-v1", structure=args.structure,
                   dimensions=json.loads(args.dimensions), heading_range=(-45.0, 45.0),
                   config={**json.loads(args.config), "dx": args.dx}, normalized_actions=False)
    print(f"load average at the start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"{args.structure} {env.unwrapped.structure.dimensions}, dx {args.dx * 1e3:g} mm, "
          f"config {args.config}")

    def score(x: float, y: float, heading: float) -> float:
        env.reset(seed=0)
        _, reward, _, _, info = env.step(np.array([x, y, heading]))
        if "failure" in info:
            raise RuntimeError(info["termination"])
        return reward

    lines = {
        "heading": (f"heading (deg) at ({args.x}, {args.y}) m",
                    np.round(np.arange(args.heading_span[0], args.heading_span[1] + 1e-9,
                                       args.heading_step), 6), 1.0,
                    lambda h: score(args.x, args.y, h)),
        "position": (f"y (m) at x = {args.x} m, heading 0",
                     np.round(np.arange(args.y_range[0], args.y_range[1] + 1e-9, args.step), 7),
                     args.dx, lambda y: score(args.x, y, 0.0)),
    }
    raw = {}
    print("\n| line | points | rewards (g): min / mean / max | ripple vs quadratic fit "
          "| largest step (% of mean) | local maxima | mirror diff | wall (s) |")
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: |")
    for name in args.lines:
        label, s, cell, fn = lines[name]
        start = time.perf_counter()
        r = np.array([fn(v) for v in s])
        rip, _ = ripple(s, r)
        crit = smoothness(s, r, cell)
        jump = float(np.max(np.abs(np.diff(r))) / np.mean(np.abs(r)))
        raw[name] = {"s": s.tolist(), "reward": r.tolist(), "criteria": crit}
        print(f"| {label} | {len(s)} | {1e3 * r.min():.4f} / {1e3 * r.mean():.4f} / "
              f"{1e3 * r.max():.4f} | {rip:.2%} | {jump:.2%} | {crit['local_maxima']} "
              f"| {crit['mirror']:.1e} | {time.perf_counter() - start:.0f} |", flush=True)
    env.close()
    print(f"load average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(raw, f)


if __name__ == "__main__":
    main()
