"""Random search for the best cylinder position with granflow/ObstaclePlacement-v0.

Samples cylinder centres uniformly over the env's admissible region of the paper's chute
(the continuum solver on a coarse grid), runs each placement once to steady state and
scores it with the three design objectives of :mod:`granflow_env.rewards`:

* protect_zone: least material in a protected rectangle at the outflow end;
* least_peak_thickness: least material piled against the cylinder;
* largest_vacuum_area: largest sheltered (granular vacuum) area behind it.

The env's reward is the first objective; the others are the same pure functions applied
to ``env.unwrapped.last_outcome`` (the finished run), so every placement is simulated
once. Prints the best placement per objective and saves the objective landscape::

    python examples/obstacle_search.py                         # 40 placements
    python examples/obstacle_search.py --candidates 100 --out landscape.png

The default takes well under a minute once the continuum kernels are compiled (the first
run of a fresh install compiles them first).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

import granflow_env
from granflow_env.rewards import PLACEMENT_REWARDS, default_zone
from solvers import Scene, load_scene

OBJECTIVES = ("protect_zone", "least_peak_thickness", "largest_vacuum_area")
UNITS = {"protect_zone": "kg (minus the mass in the zone)",
         "least_peak_thickness": "m (minus the peak thickness)",
         "largest_vacuum_area": "m^2 (sheltered vacuum area)"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="paper-2022", help="preset name or scene file")
    parser.add_argument("--solver", default="continuum", choices=["continuum", "dem"])
    parser.add_argument("--dx", type=float, default=0.005, help="continuum grid spacing, m")
    parser.add_argument("--t-end", type=float, default=0.8,
                        help="longest run per placement, s (runs stop earlier when steady)")
    parser.add_argument("--candidates", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="obstacle_search.png", help="landscape plot (PNG)")
    args = parser.parse_args()

    base = load_scene(args.scene)
    scene = Scene.model_validate({**base.model_dump(), "t_end": args.t_end, "obs_dx": 0.005})
    zone = default_zone(scene)
    # the continuum's defaults (cut-cell obstacles: the reward moves smoothly with the
    # position) at the chosen grid spacing
    config = {"dx": args.dx} if args.solver == "continuum" else None
    env = gym.make(granflow_env.PLACEMENT_ID, scene=scene, solver=args.solver, config=config,
                   reward="protect_zone", reward_kwargs={"zone": zone})
    rng = np.random.default_rng(args.seed)
    low, high = env.action_space.low, env.action_space.high
    candidates = rng.uniform(low, high, size=(args.candidates, low.size)).astype(np.float32)
    print(f"{scene.name}: {args.candidates} placements of a "
          f"{1e3 * env.unwrapped.diameter:.0f} mm cylinder, x in [{low[0]:.3f}, {high[0]:.3f}] m, "
          f"y in [{low[1]:.3f}, {high[1]:.3f}] m; protected zone x in [{zone[0]:.3f}, "
          f"{zone[1]:.3f}], y in [{zone[2]:.3f}, {zone[3]:.3f}] m")
    print(f"{'x (m)':>7} {'y (m)':>7} {'t (s)':>6} {'steady':>6} "
          + " ".join(f"{name:>22}" for name in OBJECTIVES))
    scores = np.zeros((args.candidates, len(OBJECTIVES)))
    for k, action in enumerate(candidates):
        env.reset(seed=args.seed)
        _, reward, _, _, info = env.step(action)
        outcome = env.unwrapped.last_outcome
        scores[k] = [reward] + [PLACEMENT_REWARDS[name](outcome) for name in OBJECTIVES[1:]]
        print(f"{action[0]:7.3f} {action[1]:7.3f} {info['t']:6.2f} {str(info['steady']):>6} "
              + " ".join(f"{s:22.5g}" for s in scores[k]), flush=True)
    env.close()

    print("\nbest placement per objective:")
    for j, name in enumerate(OBJECTIVES):
        best = int(np.argmax(scores[:, j]))
        print(f"  {name:22s} x = {candidates[best, 0]:.4f} m, y = {candidates[best, 1]:.4f} m: "
              f"{scores[best, j]:.5g} {UNITS[name]}")

    c = scene.chute
    fig = Figure(figsize=(15, 4.2), layout="constrained")
    for j, (ax, name) in enumerate(zip(fig.subplots(1, len(OBJECTIVES)), OBJECTIVES, strict=True)):
        points = ax.scatter(candidates[:, 0] * 1e3, candidates[:, 1] * 1e3, c=scores[:, j],
                            cmap="viridis", s=60)
        best = int(np.argmax(scores[:, j]))
        ax.plot(candidates[best, 0] * 1e3, candidates[best, 1] * 1e3, "r*", ms=16)
        ax.add_patch(Rectangle((zone[0] * 1e3, zone[2] * 1e3), (zone[1] - zone[0]) * 1e3,
                               (zone[3] - zone[2]) * 1e3, fill=False, ec="red", ls="--"))
        ax.add_patch(Rectangle((low[0] * 1e3, low[1] * 1e3), (high[0] - low[0]) * 1e3,
                               (high[1] - low[1]) * 1e3, fill=False, ec="0.5", ls=":"))
        ax.set_xlim(c.x_min * 1e3, c.x_max * 1e3)
        ax.set_ylim(c.y_min * 1e3, c.y_max * 1e3)
        ax.set_aspect("equal")
        ax.set_xlabel("cylinder x (mm)")
        ax.set_ylabel("cylinder y (mm)")
        ax.set_title(name)
        fig.colorbar(points, ax=ax, label=UNITS[name], shrink=0.8)
    fig.suptitle(f"{scene.name}: objective per cylinder centre (star: best; dotted: admissible "
                 "region; dashed: protected zone)")
    fig.savefig(args.out, dpi=110)
    print(f"objective landscape saved to {args.out}")


if __name__ == "__main__":
    main()
