"""Env step throughput on numba's TBB layer (granflow's choice) beside GNU OpenMP.

granflow runs its parallel kernels on TBB because GNU OpenMP does not survive fork()
(:mod:`solvers.threading_layer`). This benchmark checks what that costs: the cases of
``benchmarks/env_overhead.py`` (``granflow/Chute-v0`` through ``gym.make``), each in a
fresh process per layer, the layers interleaved and repeated, so both see the same
machine load. Prints a table of median env steps/s and the TBB / OpenMP ratio::

    python benchmarks/threading_layer.py                      # 3 repeats, 1 and 2 threads
    python benchmarks/threading_layer.py --repeats 5 --steps 300 --solvers continuum
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
LAYERS = {"tbb (granflow default)": None, "omp (GNU OpenMP)": "omp"}
"""Layer label -> NUMBA_THREADING_LAYER of the worker (None: granflow's own choice)."""


def worker(case: int, threads: int, steps: int, warmup: int) -> None:
    """Run one env_overhead case in this process and print its result as JSON."""
    sys.path.insert(0, str(HERE))
    import numba
    from env_overhead import CASES, measure

    kind, _, scene, config, share = CASES[case]
    run_config = {**config, "threads": threads}
    result = measure(kind, scene, run_config, max(5, round(share * steps)), warmup)
    print(json.dumps({**result, "layer": numba.threading_layer()}))


def run_worker(layer: str | None, case: int, threads: int, steps: int, warmup: int) -> dict:
    env = dict(os.environ)
    env.pop("NUMBA_THREADING_LAYER", None)
    if layer is not None:
        env["NUMBA_THREADING_LAYER"] = layer
    out = subprocess.run([sys.executable, __file__, "--worker", str(case), "--threads",
                          str(threads), "--steps", str(steps), "--warmup", str(warmup)],
                         env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="timed steps per case")
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--solvers", nargs="+", default=["continuum", "dem"],
                        choices=["continuum", "dem"])
    parser.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        worker(args.worker, args.threads[0], args.steps, args.warmup)
        return
    sys.path.insert(0, str(HERE))
    from env_overhead import CASES

    load_start = os.getloadavg()[0]
    lines = ["| solver | scene | threads | " + " | ".join(f"{label} steps/s" for label in LAYERS)
             + " | tbb / omp |", "|---|---|---:|" + "---:|" * (len(LAYERS) + 1)]
    for case, (kind, name, *_) in enumerate(CASES):
        if kind not in args.solvers:
            continue
        for threads in args.threads:
            rates: dict[str, list[float]] = {label: [] for label in LAYERS}
            for _ in range(args.repeats):
                for label, layer in LAYERS.items():
                    result = run_worker(layer, case, threads, args.steps, args.warmup)
                    expected = layer or "tbb"
                    if result["layer"] != expected:
                        raise RuntimeError(f"{label}: numba ran on {result['layer']!r}")
                    rates[label].append(result["steps_per_s"])
            medians = [statistics.median(r) for r in rates.values()]
            spreads = [f"{m:.1f} ({min(r):.0f}-{max(r):.0f})" for m, r in zip(medians, rates.values(),
                                                                             strict=True)]
            lines.append(f"| {kind} | {name} | {threads} | " + " | ".join(spreads)
                         + f" | {medians[0] / medians[1]:.2f} |")
            print(lines[-1], flush=True)
    print()
    print("\n".join(lines))
    print(f"\nmedian (min-max) of {args.repeats} interleaved fresh-process runs per layer; "
          f"{os.cpu_count()} cores, load average {load_start:.1f} at the start and "
          f"{os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
