"""Drive granflow/Chute-v0 with a fixed inlet schedule (or a random policy) and print V_pa.

The fixed schedule is the paper's (Cui et al. 2022, Fig. 8): inlet on until 1.0 s, then
off, so the history shows the run-up, the steady state and the run-out of the flow past
the 28 mm cylinder. The default runs the continuum solver on a 4 mm grid: seconds once
its kernels are compiled (the first run of a fresh install compiles them first)::

    python examples/chute_policy.py
    python examples/chute_policy.py --policy random --seed 3
    python examples/chute_policy.py --solver dem --t-end 0.3     # DEM run-up, minutes
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import granflow_env
from solvers import Scene, load_scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="paper-2022", help="preset name or scene file")
    parser.add_argument("--solver", default="continuum", choices=["continuum", "dem"])
    parser.add_argument("--dx", type=float, default=0.004,
                        help="continuum grid spacing, m (ignored for the DEM)")
    parser.add_argument("--policy", default="fixed", choices=["fixed", "random"])
    parser.add_argument("--t-off", type=float, default=1.0, help="fixed policy: inlet off at, s")
    parser.add_argument("--t-end", type=float, default=None, help="episode end, s (scene's)")
    parser.add_argument("--control-dt", type=float, default=0.01, help="s per env step")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    scene = load_scene(args.scene)
    if args.t_end is not None:
        scene = Scene.model_validate({**scene.model_dump(), "t_end": args.t_end})
    config = {"dx": args.dx} if args.solver == "continuum" else None
    env = gym.make(granflow_env.CHUTE_ID, scene=scene, solver=args.solver, config=config,
                   control_dt=args.control_dt)
    rng = np.random.default_rng(args.seed)
    env.reset(seed=args.seed)
    print(f"{scene.name} on the {args.solver} solver, {args.policy} policy; "
          f"inlet mass flow {scene.mass_flow_rate():.4f} kg/s")
    print(f"{'t (s)':>7} {'inlet':>5} {'V_pa (m/s)':>10} {'mass (kg)':>10} {'h2 (mm)':>8} "
          f"{'delivered (kg)':>14}")
    delivered, t = 0.0, 0.0
    while True:
        if args.policy == "fixed":
            action = int(t + 0.5 * args.control_dt < args.t_off)
        else:
            action = int(rng.integers(2))
        obs, reward, terminated, truncated, info = env.step(action)
        delivered += reward
        t = info["t"]
        step = round(t / args.control_dt)
        if step % 5 == 0 or terminated or truncated:
            d = info["diagnostics"]
            h2 = f"{1e3 * d['h2']:8.2f}" if "h2" in d else f"{'-':>8}"
            print(f"{t:7.3f} {'on' if info['inlet'] else 'off':>5} {obs['V_pa'][0]:10.4f} "
                  f"{d['mass']:10.4f} {h2} {delivered:14.4f}")
        if terminated:
            print(f"solver stopped: {info['termination']}")
        if terminated or truncated:
            break
    env.close()


if __name__ == "__main__":
    main()
