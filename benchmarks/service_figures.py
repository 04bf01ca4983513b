"""Measured figures of the granflow service: stream rate, session step overhead, sweep time.

Starts real servers on 127.0.0.1 (``granflow serve``) and, for the Dask figure, a
``distributed.LocalCluster``; prints a table and writes ``docs/service_figures.json``.

    .venv/bin/python benchmarks/service_figures.py [--steps 200] [--points 16]

The machine is shared: run it alone, and read the figures as orders of magnitude.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "server"))

from service_cases import TINY_CONFIG, TINY_SCENE, serve  # noqa: E402

from clients.client import AsyncClient, Client  # noqa: E402
from clients.remote_env import RemoteEnv  # noqa: E402

PAPER_JOB = {"preset": "paper-2022", "config": {"dx": 0.004}, "t_end": 0.3, "output_interval": 0.005}
"""A paper-sized frame (165 x 100 observation cells, three float32 fields) at dx = 4 mm."""


def stream_rate(client: Client, repeats: int = 3) -> dict:
    """Frames per second replayed to one reader, decoded to numpy: Client and AsyncClient
    alternately on the same finished job."""
    job = client.submit(**PAPER_JOB)
    client.wait(job.id, progress=False)

    async def read_async() -> int:
        async with AsyncClient(client.base_url) as reader:
            return sum([1 async for _ in reader.frames(job.id)])

    def read_sync() -> int:
        return sum(1 for _ in client.frames(job.id))

    rates: dict[str, list[float]] = {"sync": [], "async": []}
    for _ in range(repeats):
        for name, read in (("sync", read_sync), ("async", lambda: asyncio.run(read_async()))):
            t0 = time.perf_counter()
            frames = read()
            rates[name].append(frames / (time.perf_counter() - t0))
    ny, nx = 100, 165
    return {
        "frames": frames,
        "cells": nx * ny,
        "fields": 3,
        "frames_per_s_median": statistics.median(rates["sync"]),
        "MB_per_s_median": statistics.median(rates["sync"]) * 3 * nx * ny * 4 / 1e6,
        "async_frames_per_s_median": statistics.median(rates["async"]),
    }


def session_overhead(client: Client, steps: int) -> dict:
    """Per-step wall time of RemoteEnv minus the same step of the local env (same seed, actions)."""
    import gymnasium
    import numba

    import granflow_env  # noqa: F401
    from solvers import Scene

    numba.set_num_threads(1)
    kwargs = {"scene": TINY_SCENE, "config": TINY_CONFIG, "control_dt": 0.002, "report_timing": False}
    local = gymnasium.make("granflow/Chute-v0", **(kwargs | {"scene": Scene.model_validate(TINY_SCENE)}))
    remote = RemoteEnv("granflow/Chute-v0", client=client, **kwargs)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 2, size=steps)
    timings = {}
    for name, env in (("local", local), ("remote", remote)):
        env.reset(seed=3)
        env.step(1)  # warm: first step compiles or loads kernels
        env.reset(seed=3)
        times = []
        for a in actions:
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(int(a))
            times.append(time.perf_counter() - t0)
            if terminated or truncated:
                env.reset(seed=3)
        timings[name] = np.array(times)
        env.close()
    overhead = timings["remote"] - timings["local"]
    return {
        "steps": steps,
        "local_step_ms_median": 1e3 * float(np.median(timings["local"])),
        "remote_step_ms_median": 1e3 * float(np.median(timings["remote"])),
        "overhead_ms_median": 1e3 * float(np.median(overhead)),
        "overhead_ms_p99": 1e3 * float(np.percentile(overhead, 99)),
    }


def sweep_time(client: Client, points: int) -> dict:
    """Wall time of a sweep over obstacle positions (after one warm-up job per worker)."""
    side = int(round(points**0.5))
    xs = np.linspace(0.180, 0.200, side).round(4).tolist()
    ys = np.linspace(0.014, 0.026, points // side).round(4).tolist()
    base = {"scene": TINY_SCENE, "config": TINY_CONFIG}
    warm = client.sweep(base, points=[{}, {}])
    client.wait_sweep(warm.id, progress=False)
    t0 = time.perf_counter()
    sweep = client.sweep(base, grid={"obstacles.0.center": [[x, y] for x in xs for y in ys]}, objective="ssd_over_d")
    sweep = client.wait_sweep(sweep.id, progress=False)
    wall = time.perf_counter() - t0
    return {"points": len(sweep.rows), "wall_s": wall, "done": sweep.counts.get("done", 0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--points", type=int, default=16)
    args = parser.parse_args()
    results: dict = {
        "machine": f"{platform.node()} {os.cpu_count()} cores (shared, loaded)",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_average_start": os.getloadavg(),
    }
    with tempfile.TemporaryDirectory() as tmp:
        with serve(Path(tmp) / "local", workers=2) as server, Client(server.url) as client:
            results["stream"] = stream_rate(client)
            results["session"] = session_overhead(client, args.steps)
            results["sweep_local"] = sweep_time(client, args.points)
        from distributed import LocalCluster

        with LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}
        ) as cluster:
            with (
                serve(Path(tmp) / "dask", args=("--dask-scheduler", cluster.scheduler_address)) as server,
                Client(server.url) as client,
            ):
                results["sweep_dask"] = sweep_time(client, args.points)
    results["load_average_end"] = os.getloadavg()
    s, ss = results["stream"], results["session"]
    print(f"machine: {results['machine']}, {results['date']}")
    load = ", ".join(f"{a:.1f}" for a in results["load_average_start"])
    print(f"load average (1, 5, 15 min) at start: {load}; at end: "
          + ", ".join(f"{a:.1f}" for a in results["load_average_end"]))
    print(f"{'figure':<52} {'value':>12}")
    print(f"{'stream to one reader, frames/s (165x100, h u v)':<52} {s['frames_per_s_median']:12.1f}")
    print(f"{'stream to one reader, MB/s of float32 payload':<52} {s['MB_per_s_median']:12.2f}")
    print(f"{'the same through AsyncClient, frames/s':<52} {s['async_frames_per_s_median']:12.1f}")
    print(f"{'session step, local env, median ms':<52} {ss['local_step_ms_median']:12.2f}")
    print(f"{'session step, RemoteEnv, median ms':<52} {ss['remote_step_ms_median']:12.2f}")
    print(f"{'session step overhead, median ms':<52} {ss['overhead_ms_median']:12.2f}")
    print(f"{'session step overhead, p99 ms':<52} {ss['overhead_ms_p99']:12.2f}")
    for key, label in (("sweep_local", "2 local workers"), ("sweep_dask", "LocalCluster 2x1")):
        r = results[key]
        row = f"{r['points']}-point sweep, {label}, s"
        print(f"{row:<52} {r['wall_s']:12.2f}")
    out = REPO / "docs" / "service_figures.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
