"""Env-steps per second of granflow/Chute-v1: one env, Gymnasium's sync and async vector envs and
the native vector env (one numba call per control step over all scenes), side by side (prints a
Markdown table).

Tasks: ``tiny``, examples/train_ppo.py's randomised chute (30 x 20 cells at dx = 2 mm, h0 and u0
drawn at every reset, 30 steps of 0.01 s per episode) and ``paper``, the paper-2022 domain on a
4 mm grid with a 4 mm observation grid (83 x 50 cells, 130 steps). Every env takes random 0/1
actions; episodes end and autoreset as in training (next-step mode, the reset calls counted as
steps, as a trainer sees them). ``single`` is one env stepped alone (N = 1 only), ``sync`` and
``async`` Gymnasium's ``make_vec`` modes (async with at most ``--async-max`` workers: more than
the cores only share them), ``native`` the vector_entry_point env on 1 and 2 numba threads.
Per core: env-steps/s over the threads (native) or the busy workers (async, at most the cores).
Every configuration is timed over the same calls from a fresh reset (``--calls``; default a
whole tiny episode plus its autoreset, 31, and the first 10 steps of a paper episode, its
run-up), so all of them see the same phase of the flow (an empty chute steps faster than a
full one), after an untimed warm-up that loads the compiled kernels into the process.

    NUMBA_NUM_THREADS=2 python benchmarks/vector_env.py                 # both tasks
    NUMBA_NUM_THREADS=2 python benchmarks/vector_env.py --tasks tiny --n 1 8 64
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from train_ppo import TASK  # noqa: E402

import granflow_env  # noqa: E402

TASKS = {
    "tiny": {k: v for k, v in TASK.items()},
    "paper": {"scene": "paper-2022", "config": {"dx": 0.004}, "control_dt": 0.01},
}
PAPER_OBS_DX = 0.004
"""Observation grid of the paper task, m (the scene's own is 2 mm)."""


def task_kwargs(name: str) -> dict:
    kwargs = dict(TASKS[name])
    if name == "paper":
        from solvers import load_scene

        kwargs["scene"] = load_scene("paper-2022").model_copy(update={"obs_dx": PAPER_OBS_DX})
    steps = granflow_env.episode_steps(kwargs["scene"].t_end if not isinstance(kwargs["scene"], str)
                                       else 1.3, kwargs["control_dt"])
    return {**kwargs, "max_episode_steps": steps}


CALLS = {"tiny": 31, "paper": 10}
"""Timed calls per configuration, from a fresh reset."""


def timed(step, n_envs: int, calls: int) -> float:
    """env-steps/s of ``calls`` calls of ``step()`` (one call = n_envs env-steps)."""
    start = time.perf_counter()
    for _ in range(calls):
        step()
    return calls * n_envs / (time.perf_counter() - start)


def single_rate(kwargs: dict, calls: int) -> float:
    env = gym.make(granflow_env.CHUTE_V1, **kwargs)
    rng = np.random.default_rng(0)
    env.reset(seed=0)

    def step():
        _, _, terminated, truncated, _ = env.step(int(rng.integers(2)))
        if terminated or truncated:
            env.reset()

    rate = timed(step, 1, calls)
    env.close()
    return rate


def vector_rate(kwargs: dict, n: int, mode: str, calls: int, threads: int | None = None) -> float:
    envs = gym.make_vec(granflow_env.CHUTE_V1, num_envs=n, vectorization_mode=mode, **kwargs)
    rng = np.random.default_rng(0)
    envs.reset(seed=0)
    previous = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(threads)
    try:
        rate = timed(lambda: envs.step(rng.integers(0, 2, size=n)), n, calls)
    finally:
        numba.set_num_threads(previous)
        envs.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--n", type=int, nargs="+", default=[1, 8, 64, 256])
    parser.add_argument("--async-n", type=int, nargs="+", default=[2, 8])
    parser.add_argument("--sync-max", type=int, default=256)
    parser.add_argument("--calls", type=int, default=None,
                        help=f"timed calls per configuration (default per task: {CALLS})")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    print(f"load average at the start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"{cores} cores, NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS}")
    for task in args.tasks:
        kwargs = task_kwargs(task)
        calls = args.calls or CALLS[task]
        single_rate(kwargs, 2)  # untimed: loads the compiled kernels into this process (and
        vector_rate(kwargs, 1, "vector_entry_point", 2)  # the workers forked from it)
        rows = [("single", 1, single_rate(kwargs, calls), 1)]
        for n in sorted(set(args.async_n)):
            rows.append(("async", n, vector_rate(kwargs, n, "async", calls), min(n, cores)))
        for n in args.n:
            if n <= args.sync_max:
                rows.append(("sync", n, vector_rate(kwargs, n, "sync", calls), 1))
            for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
                rows.append((f"native, {threads} thread{'s' if threads > 1 else ''}", n,
                             vector_rate(kwargs, n, "vector_entry_point", calls, threads),
                             threads))
        print(f"\n{task}: {kwargs['max_episode_steps']} steps per episode, {calls} calls timed "
              f"from a reset\n")
        print("| env | N | env-steps/s | per core |")
        print("| --- | ---: | ---: | ---: |")
        for name, n, rate, busy in rows:
            print(f"| {name} | {n} | {rate:.0f} | {rate / busy:.0f} |", flush=True)
        async2 = next((r for r in rows if r[0] == "async" and r[1] == 2), None)
        native2 = next((r for r in rows if r[0].startswith("native, 2") and r[1] == 64), None)
        native1 = next((r for r in rows if r[0].startswith("native, 1") and r[1] == 64), None)
        if async2 and native2 and native1:
            print(f"\nnative N = 64 on 2 threads / async 2 envs: {native2[2] / async2[2]:.1f}x; "
                  f"per core, native on 1 thread / async 2 envs: "
                  f"{native1[2] / (async2[2] / async2[3]):.1f}x")
    print(f"\nload average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
