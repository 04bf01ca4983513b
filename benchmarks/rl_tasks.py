"""Reference scores of granflow's benchmark tasks (granflow_env.tasks), regenerated or checked.

``granflow/RandomInletChute-v1`` (return per episode, g, mean over held-out scenes):

* ``random``: a fair coin per decision (generator seeded with the episode's scene seed);
* ``always_on``: the inlet never shut;
* ``best_open_loop``: the best of examples/train_ppo.py's periodic family (always on and
  k-on/m-off, k = 1..``--patterns``, m = 1..5), re-searched on the search scenes and
  scored on the held-out ones (its name recorded).

``granflow/TinyPlacement-v1`` (reward, g: minus the mass in the protected zone):

* ``random``: uniform normalised placements (seeded), mean;
* ``best_open_loop``: the best of a ``--grid`` x ``--grid`` lattice of normalised placements
  over the region (the placement recorded).

No oracle is defined for either here (the inlet task's per-scene best schedule would need a
search per scene; the placement task's optimum is what the grid approximates), and PPO is
not part of this command (examples/train_ppo.py; docs/rl.md). Every score is deterministic
(continuum, fixed seeds), so ``--check`` recomputes the stored settings and fails (exit 1,
naming the score) when a stored value no longer reproduces to ``TOLERANCE``::

    python benchmarks/rl_tasks.py            # regenerate benchmarks/data/rl_tasks.json
    python benchmarks/rl_tasks.py --check    # fail loudly when the stored scores moved

The file also holds a ``cheap`` entry (2 scenes, 2 placements) that tests/envs/test_rl_tasks.py
recomputes.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
from itertools import product
from pathlib import Path

import gymnasium as gym
import numpy as np

import granflow_env
from granflow_env.tasks import INLET_STEPS

DATA = Path(__file__).resolve().parent / "data" / "rl_tasks.json"
EVAL_SEED = 10_000
SEARCH_SEED = 20_000
PLACEMENT_SEED = 30_000
TOLERANCE = 1e-9
"""Largest relative change, |new - stored| / |stored|, a check accepts (the runs are
deterministic: it allows only another platform's last-bit differences)."""
GRAMS = 1000.0


def periodic_family(patterns: int) -> dict[str, tuple[int, ...]]:
    """Always on and every k-on/m-off schedule (k = 1..patterns, m = 1..5), by name."""
    family = {"on": (1,) * INLET_STEPS}
    for on, off in product(range(1, patterns + 1), range(1, 6)):
        family[f"{on}-on/{off}-off"] = tuple(int(k % (on + off) < on) for k in range(INLET_STEPS))
    return family


def inlet_returns(first_seed: int, scenes: int, act) -> np.ndarray:
    """Returns (g) of ``scenes`` episodes from seeds first_seed + i, all stepped together in
    the native vector env; ``act(k, seeds)`` gives step k's actions."""
    envs = gym.make_vec(granflow_env.INLET_TASK_ID, num_envs=scenes,
                        vectorization_mode="vector_entry_point")
    envs.reset(seed=first_seed)
    total = np.zeros(scenes)
    for k in range(INLET_STEPS):
        _, reward, terminated, _, info = envs.step(act(k))
        if terminated.any():
            raise RuntimeError(f"the solver stopped: {info['termination']}")
        total += reward
    envs.close()
    return GRAMS * total


def inlet_scores(scenes: int, patterns: int) -> dict:
    seeds = np.arange(EVAL_SEED, EVAL_SEED + scenes)
    coins = np.array([np.random.default_rng(int(s)).integers(0, 2, INLET_STEPS) for s in seeds])
    family = periodic_family(patterns)
    searched = {name: float(inlet_returns(SEARCH_SEED, scenes,
                                          lambda k, s=s: np.full(scenes, s[k])).mean())
                for name, s in family.items()}
    best = max(searched, key=searched.get)
    return {
        "random": float(inlet_returns(EVAL_SEED, scenes, lambda k: coins[:, k]).mean()),
        "always_on": float(inlet_returns(EVAL_SEED, scenes,
                                         lambda k: np.ones(scenes, dtype=int)).mean()),
        "best_open_loop": float(inlet_returns(
            EVAL_SEED, scenes, lambda k: np.full(scenes, family[best][k])).mean()),
        "best_open_loop_schedule": best,
    }


def placement_rewards(actions: np.ndarray) -> np.ndarray:
    """Rewards (g) of the normalised placements ``actions`` (n, 2), evaluated together."""
    envs = gym.make_vec(granflow_env.PLACEMENT_TASK_ID, num_envs=len(actions),
                        vectorization_mode="vector_entry_point", autoreset_mode="same_step")
    rewards, infos = envs.unwrapped.evaluate(actions.astype(np.float32))
    if infos["final_info"].get("_failure", np.zeros(1, bool)).any():
        raise RuntimeError(f"a reference placement failed: {infos['final_info']['termination']}")
    envs.close()
    return GRAMS * rewards


def placement_scores(placements: int, grid: int) -> dict:
    rng = np.random.default_rng(PLACEMENT_SEED)
    random = placement_rewards(rng.uniform(-1.0, 1.0, size=(placements, 2)))
    axis = np.linspace(-0.9, 0.9, grid)
    lattice = np.array([(x, y) for x in axis for y in axis])
    scored = placement_rewards(lattice)
    k = int(np.argmax(scored))
    return {"random": float(random.mean()), "best_open_loop": float(scored[k]),
            "best_open_loop_action": [float(v) for v in lattice[k]]}


def compute(settings: dict) -> dict:
    return {"inlet": inlet_scores(settings["scenes"], settings["patterns"]),
            "placement": placement_scores(settings["placements"], settings["grid"])}


def commit() -> str:
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True)
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "solvers", "granflow_env"],
                           cwd=root, capture_output=True, text=True).stdout.strip()
    return out.stdout.strip() + ("+changes" if dirty else "")


def mismatches(stored: dict, new: dict, where: str = "") -> list[str]:
    """Every stored score that ``new`` does not reproduce, as 'path: stored -> new'."""
    bad = []
    for key, value in stored.items():
        path = f"{where}.{key}" if where else key
        if isinstance(value, dict):
            bad += mismatches(value, new[key], path)
        elif isinstance(value, float):
            if not abs(new[key] - value) <= TOLERANCE * max(abs(value), 1e-12):
                bad.append(f"{path}: stored {value!r}, now {new[key]!r}")
        elif value != new[key]:
            bad.append(f"{path}: stored {value!r}, now {new[key]!r}")
    return bad


def check(entry: dict) -> list[str]:
    """Recompute one stored entry (its settings) and list what no longer reproduces."""
    return mismatches(entry["scores"], compute(entry["settings"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="recompute and compare the stored scores")
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--patterns", type=int, default=3)
    parser.add_argument("--placements", type=int, default=8)
    parser.add_argument("--grid", type=int, default=3)
    args = parser.parse_args()
    if args.check:
        stored = json.loads(DATA.read_text())
        bad = [f"{name}: {line}" for name in ("reference", "cheap") for line in check(stored[name])]
        if bad:
            sys.exit("stored benchmark scores no longer reproduce (computed at "
                     f"{stored['commit']}):\n  " + "\n  ".join(bad))
        print(f"stored scores reproduce (computed at {stored['commit']})")
        return
    settings = {"scenes": args.scenes, "patterns": args.patterns, "placements": args.placements,
                "grid": args.grid}
    cheap = {"scenes": 2, "patterns": 1, "placements": 2, "grid": 1}
    result = {"commit": commit(), "date": datetime.date.today().isoformat(),
              "units": "g (inlet: return per episode; placement: reward)",
              "reference": {"settings": settings, "scores": compute(settings)},
              "cheap": {"settings": cheap, "scores": compute(cheap)}}
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
