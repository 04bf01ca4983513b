"""Closed-loop inlet control with PPO on a randomised chute, against the best open-loop schedule.

The task (:data:`TASK`): ``granflow/Chute-v0`` on the env tests' 60 x 40 mm chute with its
10 mm cylinder (continuum, dx = 2 mm), 0.3 s episodes of 30 decisions (control_dt =
0.01 s), reward ``delivery_with_shock_limit`` with a fixed 12 mm limit on the shock
height at the cylinder, in grams. Every reset draws the inlet anew (``randomize``):
h0 uniform in [3, 9] mm and u0 in [0.6, 1.4] m/s. Thin or fast inflows stay below the
limit with the inlet always on; slow, thick ones pile a bow shock of up to 29 mm and
must be pulsed. An open-loop schedule is one 30-step on/off sequence for every
episode; a policy that sees the flow can tell the inflow apart and act on it.

The script (1) searches open-loop schedules: always on, every periodic k-on/m-off
pattern (k = 1..10, m = 0..5), then ``--climb-passes`` passes of bit-flip hill climbing
from the best of them, all scored on ``--search-episodes`` training scenes; (2) trains SB3 PPO for each
``--seeds`` (``--timesteps`` steps each, 4 envs in a ``DummyVecEnv``); (3) scores every
policy and the best schedule on the same ``--eval-episodes`` held-out scenes, and
prints the returns (mean and spread over the PPO seeds), steps/s and wall times::

    python examples/train_ppo.py --timesteps 60000 --search-episodes 8 --climb-passes 1
                                                                  # the docs/rl.md run
    python examples/train_ppo.py                                  # longer: 100 000 steps
    python examples/train_ppo.py --timesteps 2000 --seeds 0 --eval-episodes 4 \\
        --search-episodes 2 --patterns 2                          # a smoke run, a minute

Needs ``stable-baselines3`` and ``torch`` (the ``dev`` extra).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from itertools import product
from pathlib import Path

import gymnasium as gym
import numpy as np

import granflow_env
from solvers import Chute, CoulombFriction, Inlet, Obstacle, Scene

SCENE = Scene(
    name="tiny-chute",
    chute=Chute(x_min=0.15, x_max=0.21, y_min=0.0, y_max=0.04),
    obstacles=[Obstacle(center=(0.18, 0.02), diameter=0.01)],
    inlet=Inlet(h0=0.006, u0=1.0), friction=CoulombFriction(delta_deg=18.0),
    t_end=0.3, output_interval=0.01, obs_dx=0.004,
)
TASK = {
    "scene": SCENE, "config": {"dx": 0.002}, "control_dt": 0.01,
    "reward": "delivery_with_shock_limit", "reward_kwargs": {"limit": 0.012},
    "randomize": {"h0": (0.003, 0.009), "u0": (0.6, 1.4)},
}
"""Keywords of ``gym.make(granflow_env.CHUTE_ID, ...)`` for the randomised task."""
STEPS = 30
"""Decisions per episode: t_end / control_dt."""
EVAL_SEED = 10_000
SEARCH_SEED = 20_000
"""First reset seeds of the held-out and the schedule-search scenes (disjoint sets)."""


def make_env() -> gym.Env:
    """The task for an agent: observation flattened and scaled to [-1, 1] by its bounds,
    reward in grams."""
    env = gym.make(granflow_env.CHUTE_ID, **TASK)
    env = gym.wrappers.FlattenObservation(env)
    ones = np.ones(env.observation_space.shape, dtype=np.float32)
    env = gym.wrappers.RescaleObservation(env, -ones, ones)
    return gym.wrappers.TransformReward(env, lambda r: 1e3 * r)


def episode_return(env: gym.Env, seed: int, act) -> float:
    """Return (g) of one episode from reset(seed); ``act(obs, k)`` gives step k's action."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for k in range(STEPS):
        obs, reward, terminated, truncated, info = env.step(act(obs, k))
        total += reward
        if terminated:
            raise RuntimeError(f"the solver stopped: {info['termination']}")
        if truncated:
            break
    return total


def schedule_returns(env: gym.Env, schedule: np.ndarray, seeds: range) -> list[float]:
    return [episode_return(env, seed, lambda obs, k: int(schedule[k])) for seed in seeds]


def search_open_loop(env: gym.Env, seeds: range, patterns: int,
                     climb_passes: int) -> tuple[np.ndarray, float, int]:
    """Best schedule on ``seeds``: periodic patterns, then up to ``climb_passes`` passes of
    bit-flip hill climbing (each tries every single-step flip, keeping improvements).

    Returns (schedule, its mean return g, schedules scored).
    """
    candidates = [np.ones(STEPS, dtype=int)]
    for on, off in product(range(1, patterns + 1), range(0, min(patterns, 5) + 1)):
        candidates.append(np.array([(k % (on + off)) < on for k in range(STEPS)], dtype=int))
    scored = {tuple(c): statistics.fmean(schedule_returns(env, c, seeds)) for c in candidates}
    best = max(scored, key=scored.get)
    improved, passes = True, 0
    while improved and passes < climb_passes:
        improved, passes = False, passes + 1
        for k in range(STEPS):
            flipped = list(best)
            flipped[k] = 1 - flipped[k]
            flipped = tuple(flipped)
            if flipped not in scored:
                scored[flipped] = statistics.fmean(schedule_returns(env, np.array(flipped), seeds))
            if scored[flipped] > scored[best]:
                best, improved = flipped, True
    return np.array(best), scored[best], len(scored)


def train_ppo(seed: int, timesteps: int):
    """PPO on 4 DummyVecEnv copies of the task; returns (model, env steps/s, wall time s)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    vec_env = make_vec_env(make_env, n_envs=4, seed=seed)
    model = PPO("MlpPolicy", vec_env, n_steps=128, batch_size=128, n_epochs=10, gamma=0.99,
                learning_rate=3e-4, ent_coef=0.01, seed=seed, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    wall = time.perf_counter() - start
    vec_env.close()
    return model, timesteps / wall, wall


def policy(model):
    """``act(obs, k)`` of a trained SB3 model (its deterministic action)."""
    return lambda obs, k: int(model.predict(obs, deterministic=True)[0])


def spread(values: list[float]) -> str:
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.2f} +- {sd:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=100_000, help="PPO env steps per seed")
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2],
                        help="PPO training seeds (none: the open-loop baselines only)")
    parser.add_argument("--eval-episodes", type=int, default=32)
    parser.add_argument("--search-episodes", type=int, default=16)
    parser.add_argument("--patterns", type=int, default=10, help="largest k of k-on/m-off")
    parser.add_argument("--climb-passes", type=int, default=3,
                        help="bit-flip hill-climbing passes after the periodic patterns")
    parser.add_argument("--skip-search", action="store_true", help="PPO only")
    parser.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    eval_seeds = range(EVAL_SEED, EVAL_SEED + args.eval_episodes)
    env = make_env()
    results: dict = {"task": {k: v for k, v in TASK.items() if k != "scene"},
                     "eval_episodes": args.eval_episodes, "timesteps": args.timesteps}

    baselines = {"always on": np.ones(STEPS, dtype=int), "always off": np.zeros(STEPS, dtype=int)}
    if not args.skip_search:
        start = time.perf_counter()
        best, search_mean, scored = search_open_loop(
            env, range(SEARCH_SEED, SEARCH_SEED + args.search_episodes), args.patterns,
            args.climb_passes)
        results["search"] = {"schedule": best.tolist(), "search_mean": search_mean,
                             "schedules_scored": scored, "wall_s": time.perf_counter() - start}
        print(f"best open-loop schedule ({scored} scored on {args.search_episodes} scenes, "
              f"{results['search']['wall_s']:.0f} s): {''.join(map(str, best))}, "
              f"{search_mean:.2f} g", flush=True)
        baselines["best open-loop"] = best
    for name, schedule in baselines.items():
        returns = schedule_returns(env, schedule, eval_seeds)
        results[name] = returns
        print(f"{name:>16}: {spread(returns)} g per episode", flush=True)
    rng = np.random.default_rng(0)
    results["random"] = [episode_return(env, seed, lambda obs, k: int(rng.integers(2)))
                         for seed in eval_seeds]
    print(f"{'random':>16}: {spread(results['random'])} g per episode", flush=True)

    ppo_means = []
    for seed in args.seeds:
        model, rate, wall = train_ppo(seed, args.timesteps)
        returns = [episode_return(env, s, policy(model)) for s in eval_seeds]
        ppo_means.append(statistics.fmean(returns))
        results[f"ppo seed {seed}"] = {"returns": returns, "steps_per_s": rate, "wall_s": wall}
        print(f"{'PPO seed ' + str(seed):>16}: {spread(returns)} g per episode; "
              f"{rate:.0f} env steps/s, {wall:.0f} s training", flush=True)
    env.close()
    if ppo_means:
        print(f"PPO over {len(ppo_means)} seeds (mean of per-seed means): {spread(ppo_means)} g")
        if "best open-loop" in results:
            margin = statistics.fmean(ppo_means) - statistics.fmean(results["best open-loop"])
            wins = [np.mean(np.array(results[f"ppo seed {seed}"]["returns"])
                            > np.array(results["best open-loop"])) for seed in args.seeds]
            print(f"PPO - best open-loop: {margin:+.2f} g per episode (same held-out scenes); "
                  f"PPO better on {100 * statistics.fmean(wins):.0f} % of them")
    print(f"load average {load_start:.1f} at the start, {os.getloadavg()[0]:.1f} at the end, "
          f"{os.cpu_count()} cores")
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
