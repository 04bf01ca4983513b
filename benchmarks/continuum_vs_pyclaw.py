"""granflow's continuum solver against Clawpack's PyClaw, time to solution (prints a Markdown table).

The problem of issue 14: the paper's inlet on the obstacle-free chute
(``paper-2022-no-obstacle``: 40 degree chute, Coulomb friction delta = 18 degrees, empty
chute at t = 0), 330 x 200 cells at dx = 1 mm, 0.5 s simulated, the whole 2D grid
(granflow ``fidelity="full"``; PyClaw has no reductions). Every run is a fresh process
timed from outside: wall time and CPU time (user + system of the process and its
threads) *include start-up* (interpreter, imports, grid set-up); granflow's numba
kernels come from its on-disk cache (one untimed run per configuration fills it first),
as PyClaw's Fortran comes compiled from its wheel. Runs are interleaved over
``--repeat`` rounds and each configuration's fastest round is reported, next to the
load average, since the machine is shared.

PyClaw runs ``benchmarks/peers/pyclaw_chute.py`` in its own Python (``--pyclaw-python``,
default ``/work/bench-clawpack/bin/python``: ``apt-get install gfortran`` and
``python3 -m venv /work/bench-clawpack && /work/bench-clawpack/bin/pip install clawpack numpy``);
without gfortran or clawpack it says so and measures granflow alone.

    python benchmarks/continuum_vs_pyclaw.py                 # the table
    python benchmarks/continuum_vs_pyclaw.py --write         # ... and into docs/performance.md
    python benchmarks/continuum_vs_pyclaw.py --dx 0.004      # a quick look
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYCLAW_SCRIPT = ROOT / "benchmarks" / "peers" / "pyclaw_chute.py"
DOC = ROOT / "docs" / "performance.md"
MARK_START, MARK_END = "<!-- continuum-vs-pyclaw:start -->", "<!-- continuum-vs-pyclaw:end -->"
SCENE = "paper-2022-no-obstacle"
GRANFLOW_RUNS = [("muscl-hancock", 2), ("muscl-hancock", 1), ("kp-rk2", 2), ("kp-rk2", 1)]


def granflow_case(scheme: str, threads: int, dx: float, t_end: float) -> dict:
    """Runs inside the child process: the solve, and what it reports."""
    from solvers import make_solver

    solver = make_solver("continuum", SCENE, {"dx": dx, "fidelity": "full", "scheme": scheme,
                                              "threads": threads})
    start = time.perf_counter()
    solver.step(t_end)
    h = solver._full_fields()[0]
    grid = solver.grid
    return {"steps": solver.steps, "cells": grid.nx * grid.ny, "run_wall_s": time.perf_counter() - start,
            "x": grid.x.tolist(), "h_centre": h[grid.ny // 2].tolist(), "cfl": solver.config.courant}


def pyclaw_parameters(dx: float, t_end: float) -> dict:
    from solvers import preset

    scene = preset(SCENE)
    c = scene.chute
    return {"x_min": c.x_min, "x_max": c.x_max, "y_min": c.y_min, "y_max": c.y_max,
            "nx": round(c.length / dx), "ny": round(c.width / dx), "g": c.g,
            "zeta_deg": c.inclination_deg, "delta_deg": scene.friction.delta_deg,
            "h0": scene.inlet.h0, "u0": scene.inlet.u0, "h_dry": 1e-6, "t_end": t_end}


def timed(args: list[str], env: dict | None = None) -> tuple[dict, float, float]:
    """(the child's last JSON line, its wall s, its CPU s) for one child process (run in a
    scratch directory: PyClaw writes a log file where it runs)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        out = subprocess.run(args, check=True, capture_output=True, text=True, env=env,
                             cwd=scratch).stdout
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return json.loads(out.strip().splitlines()[-1]), wall, cpu


def pyclaw_missing(python: str) -> str | None:
    """Why PyClaw cannot run here, or None."""
    if shutil.which("gfortran") is None:
        return "gfortran is not installed (apt-get install gfortran)"
    if not Path(python).exists():
        return f"{python} does not exist (python3 -m venv /work/bench-clawpack && pip install clawpack)"
    with tempfile.TemporaryDirectory() as scratch:  # importing PyClaw writes a log file there
        probe = subprocess.run([python, "-c", "import clawpack.pyclaw, clawpack.riemann.sw_aug_2D"],
                               capture_output=True, text=True, cwd=scratch)
    if probe.returncode:
        return f"{python} cannot import clawpack's PyClaw and sw_aug_2D: {probe.stderr.strip()[-200:]}"
    return None


def profile_gap(run: dict, reference: dict) -> float:
    """Relative L1 difference of the centre-line thickness profiles."""
    a, b = run["h_centre"], reference["h_centre"]
    return sum(abs(p - q) for p, q in zip(a, b, strict=True)) / sum(b)


def load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=1e-3, help="grid spacing, m")
    parser.add_argument("--t-end", type=float, default=0.5, help="simulated seconds")
    parser.add_argument("--repeat", type=int, default=2, help="interleaved rounds")
    parser.add_argument("--pyclaw-python", default="/work/bench-clawpack/bin/python")
    parser.add_argument("--write", action="store_true", help="put the table into docs/performance.md")
    parser.add_argument("--case", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        scheme, threads, dx, t_end = args.case
        print(json.dumps(granflow_case(scheme, int(threads), float(dx), float(t_end))))
        return

    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    missing = pyclaw_missing(args.pyclaw_python)
    if missing:
        print(f"PyClaw skipped: {missing}")
    cmd = {run: [sys.executable, __file__, "--case", run[0], str(run[1]), str(args.dx), str(args.t_end)]
           for run in GRANFLOW_RUNS}
    for run in GRANFLOW_RUNS:  # fill numba's cache (untimed)
        subprocess.run(cmd[run][:-1] + ["0.001"], check=True, capture_output=True, env=env)
    loads = [load()]
    best: dict = {}
    for _ in range(args.repeat):
        if not missing:
            params = json.dumps(pyclaw_parameters(args.dx, args.t_end))
            result, wall, cpu = timed([args.pyclaw_python, str(PYCLAW_SCRIPT), params])
            if "pyclaw" not in best or wall < best["pyclaw"][1]:
                best["pyclaw"] = (result, wall, cpu)
            loads.append(load())
        for run in GRANFLOW_RUNS:
            result, wall, cpu = timed(cmd[run], env)
            if run not in best or wall < best[run][1]:
                best[run] = (result, wall, cpu)
            loads.append(load())
    lines = table(best, args, loads)
    print("\n".join(lines))
    if args.write:
        write_doc(lines)


def table(best: dict, args, loads: list[str]) -> list[str]:
    pyclaw = best.get("pyclaw")
    nx_ny = best[GRANFLOW_RUNS[0]][0]["cells"]
    lines = [
        f"`python benchmarks/continuum_vs_pyclaw.py` ({SCENE}, dx = {args.dx * 1e3:g} mm, "
        f"{nx_ny} cells, {args.t_end:g} s, whole 2D grid), {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, fastest of "
        f"{args.repeat} interleaved rounds; load average (1, 5, 15 min) over the run: "
        f"{loads[0]} at the start, then {'; '.join(loads[1:])}.",
        "",
        "| code | threads | steps | cell-updates per CPU-s | wall, start-up included (s) | CPU (s) "
        "| PyClaw's wall / this | PyClaw's CPU / this | centre-line h vs PyClaw (L1) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    rows = ([("Clawpack PyClaw 5.14, sw_aug_2D, unsplit + transverse waves, minmod, CFL 0.9", 1,
              pyclaw)] if pyclaw else [])
    rows += [(f"granflow {run[0]} (cfl {best[run][0]['cfl']:g})", run[1], best[run]) for run in GRANFLOW_RUNS]
    for name, threads, (result, wall, cpu) in rows:
        rate = result["cells"] * result["steps"] / cpu
        if pyclaw:
            ratio_wall = f"{pyclaw[1] / wall:.2f}x"
            ratio_cpu = f"{pyclaw[2] / cpu:.2f}x"
            gap = f"{profile_gap(result, pyclaw[0]):.1e}"
        else:
            ratio_wall = ratio_cpu = gap = "n/a"
        lines.append(f"| {name} | {threads} | {result['steps']} | {rate / 1e6:.2f} M | {wall:.2f} | {cpu:.2f} "
                     f"| {ratio_wall} | {ratio_cpu} | {gap} |")
    if pyclaw:
        from solvers.continuum import ContinuumConfig

        scheme = ContinuumConfig().scheme
        default = best[(scheme, 2)]
        lines += ["", f"granflow's default scheme ({scheme}, 2 threads) against PyClaw (1 core): "
                  f"{pyclaw[1] / default[1]:.2f}x in wall time, {pyclaw[2] / default[2]:.2f}x core for core "
                  "(CPU seconds)."]
    return lines


def write_doc(lines: list[str]) -> None:
    text = DOC.read_text()
    block = "\n".join([MARK_START, *lines, MARK_END])
    if MARK_START in text:
        head, rest = text.split(MARK_START, 1)
        text = head + block + rest.split(MARK_END, 1)[1]
    else:
        text = text.replace("\n## Gymnasium environments", f"\n### Against Clawpack's PyClaw\n\n{block}\n"
                            "\n## Gymnasium environments", 1)
    DOC.write_text(text)


if __name__ == "__main__":
    main()
