"""How much of a Gymnasium step is spent outside the solver, and the env step throughput.

Steps ``granflow/Chute-v0`` (made with ``gym.make``, so with Gymnasium's checker,
order-enforcing and time-limit wrappers) on small scenes with the inlet on, and times
every ``env.step`` from outside. The solver's share is the time inside its ``step`` and
``diagnostics`` (``info["solver_wall_time"]``); the rest is env overhead: observation
conversion and checks, reward, info and the wrappers. The issue asks for at most 10 %
on a tiny continuum scene.

Prints a table and writes it to the ``## Gymnasium environments`` section of
``docs/performance.md`` (other sections are left as they are)::

    python benchmarks/env_overhead.py                 # continuum and DEM, a minute or two
    python benchmarks/env_overhead.py --threads 0 2   # solvers' own thread choice, and 2
    python benchmarks/env_overhead.py --steps 200 --solvers continuum
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import granflow_env
from solvers import Chute, CoulombFriction, Inlet, Obstacle, Scene

DOC = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
SECTION = "## Gymnasium environments"
OVERHEAD_LIMIT = 0.10

TINY = Scene(
    name="tiny-chute",
    chute=Chute(x_min=0.15, x_max=0.21, y_min=0.0, y_max=0.04),
    obstacles=[Obstacle(center=(0.18, 0.02), diameter=0.01)],
    inlet=Inlet(h0=0.006, u0=1.0), friction=CoulombFriction(delta_deg=18.0),
    t_end=10.0, output_interval=0.01, obs_dx=0.004,
)
"""The env tests' 60 x 40 mm chute with its 10 mm cylinder (t_end long: no truncation)."""
PAPER = Scene(name="paper-2022-long", obstacles=[Obstacle(center=(0.300, 0.100), diameter=0.028)],
              t_end=10.0)
"""The paper's 330 x 200 mm domain and 28 mm cylinder, inlet always on."""

CASES = [
    # solver, scene label, scene, config, share of --steps timed
    ("continuum", "tiny, 60 x 40 mm, obs 4 mm", TINY, {"dx": 0.002}, 1.0),
    ("continuum", "paper-2022 domain, obs 2 mm", PAPER, {"dx": 0.004}, 0.2),
    ("dem", "tiny, 60 x 40 mm, obs 4 mm", TINY, {}, 0.5),
]


def measure(kind: str, scene: Scene, config: dict, steps: int, warmup: int) -> dict[str, float]:
    """Time ``steps`` env steps after ``warmup`` (compilation, run-up) ones."""
    env = gym.make(granflow_env.CHUTE_ID, scene=scene, solver=kind, config=config,
                   control_dt=0.01, report_timing=True)
    env.reset(seed=0)
    for _ in range(warmup):
        env.step(1)
    total, inside = [], []
    for _ in range(steps):
        start = time.perf_counter()
        _, _, terminated, truncated, info = env.step(1)
        total.append(time.perf_counter() - start)
        inside.append(info["solver_wall_time"])
        assert not (terminated or truncated), info
    threads = env.unwrapped.solver.describe().get(
        "threads", config.get("threads", "solver's choice"))
    env.close()
    total_s, inside_s = float(np.sum(total)), float(np.sum(inside))
    return {"threads": threads, "steps": steps, "steps_per_s": steps / total_s,
            "step_ms": 1e3 * total_s / steps,
            "solver_ms": 1e3 * inside_s / steps, "overhead": 1.0 - inside_s / total_s}


def table(rows: list[tuple[str, str, dict[str, float]]]) -> str:
    lines = ["| solver (config) | scene | numba threads | timed steps | env steps/s | ms per step "
             "| ms in solver | ms outside | share outside |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for kind, scene, r in rows:
        outside = r["step_ms"] - r["solver_ms"]
        lines.append(f"| {kind} | {scene} | {r['threads']} | {r['steps']} | "
                     f"{r['steps_per_s']:.1f} | "
                     f"{r['step_ms']:.2f} | {r['solver_ms']:.2f} | {outside:.3f} | "
                     f"{100 * r['overhead']:.2f} % |")
    return "\n".join(lines)


def write_section(body: str) -> None:
    """Replace (or append) this benchmark's section of docs/performance.md."""
    text = DOC.read_text() if DOC.exists() else "# granflow performance\n"
    section = f"{SECTION}\n\n{body.strip()}\n"
    pattern = re.compile(rf"^{re.escape(SECTION)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text).rstrip() + "\n"
    else:
        text = text.rstrip() + "\n\n" + section
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="timed steps per case")
    parser.add_argument("--warmup", type=int, default=20, help="untimed steps first")
    parser.add_argument("--solvers", nargs="+", default=["continuum", "dem"],
                        choices=["continuum", "dem"])
    parser.add_argument("--threads", type=int, nargs="+", default=[0],
                        help="numba threads (the solver configs' `threads`) to run every case "
                             "with; 0: each solver's own choice for the grid or particle count")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    rows = []
    for threads in args.threads:
        for kind, name, scene, config, share in CASES:
            if kind not in args.solvers:
                continue
            steps = max(5, round(share * args.steps))
            run_config = {**config, "threads": threads} if threads else config
            result = measure(kind, scene, run_config, steps, args.warmup)
            rows.append((f"{kind} {run_config}", name, result))
            print(f"{kind} {name}, {threads} thread(s): {result['steps_per_s']:.1f} steps/s, "
                  f"{100 * result['overhead']:.2f} % outside the solver", flush=True)
    tiny = [r for k, s, r in rows if k.startswith("continuum") and s.startswith("tiny")]
    verdict = ""
    if tiny:
        worst = max(tiny, key=lambda r: r["overhead"])
        ok = worst["overhead"] <= OVERHEAD_LIMIT
        outside = worst["step_ms"] - worst["solver_ms"]
        verdict = (f"Tiny continuum scene: at most {100 * worst['overhead']:.2f} % of the step "
                   f"({outside:.3f} ms) outside the solver ({'within' if ok else 'ABOVE'} the "
                   "10 % target).")
    by_case: dict[tuple[str, str], dict[str, float]] = {}
    for kind, scene, r in rows:
        solver = kind.split()[0]
        by_case.setdefault((solver, scene), {})[str(r["threads"])] = r["step_ms"]
    contrasts = [
        f"{kind}, {scene}: " + ", ".join(f"{ms:.1f} ms per step with {n} thread(s)"
                                         for n, ms in times.items())
        for (kind, scene), times in by_case.items() if len(times) > 1
    ]
    threads_note = ("Thread counts compared: " + "; ".join(contrasts) + ".") if contrasts else ""
    body = "\n\n".join([
        "`python benchmarks/env_overhead.py` steps `granflow/Chute-v0` (through `gym.make`, "
        f"so with Gymnasium's wrappers) with control_dt = 0.01 s and the inlet on: "
        f"{args.warmup} untimed steps, then the timed ones. \"In solver\" is the time "
        "inside the solver's `step` and `diagnostics`; the rest is observation conversion, "
        "reward, info and wrappers.",
        table(rows),
        verdict,
        threads_note,
        f"Measured on {platform.machine()} with {platform.python_implementation()} "
        f"{platform.python_version()}, {time.strftime('%Y-%m-%d', time.gmtime())}, on a "
        f"machine shared with other jobs ({os.cpu_count()} cores, load average "
        f"{load_start:.1f} at the start and {os.getloadavg()[0]:.1f} at the end): absolute "
        "times are indicative, the share outside the solver is the figure to read.",
    ])
    print()
    print(table(rows))
    print(verdict)
    if not args.no_write:
        write_section(body)
        print(f"written to {DOC}")


if __name__ == "__main__":
    main()
