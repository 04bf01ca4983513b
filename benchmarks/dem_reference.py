"""The particle-resolved DEM reference: ``paper-2022`` with the paper's 1 mm spheres.

``particle_scale = 1`` (1 mm spheres, about 1.55 million in the domain at steady state), the
whole width (``fidelity = "full"``), ``stiffness_scale`` and ``dt_fraction`` from the
stiffness and time-step convergence study (``benchmarks/dem_stiffness.py``;
``STIFFNESS_SCALE`` and ``DT_FRACTION`` below, override with ``--stiffness-scale`` and
``--dt-fraction``), to ``--t-end`` (default the preset's 1.3 s: run-up, steady state,
inlet off at 1.0 s, run-out; at least 1.0 s). It takes hours: run it in the background,

    nohup python benchmarks/dem_reference.py > ../granflow-data/dem-reference/log.txt 2>&1 &

It writes, outside the repository (default ``../granflow-data/dem-reference/``, see
``--out-dir``):

* ``reference.h5``, the run file (frames every 0.01 s, the paper's snapshot spacing);
* ``reference.ckpt.h5``, a checkpoint every ``--checkpoint-interval`` simulated seconds:
  started again, the script resumes from it, continuing the run file bit for bit as if it
  had never stopped (``granflow run --resume`` does the same by hand);
* ``cost.json``, wall and CPU seconds per session and the machine's load;
* ``summary.json`` at the end (see ``summarise``): the steady diagnostics (mean over
  0.9-1.0 s of the frames' diagnostics and those of the mean field), every frame's
  diagnostics (the V_pa history, the vacuum) and the cost, the reference row of
  ``docs/speed-accuracy.md`` and a column of ``docs/validation.md``. ``--summarise-only``
  rewrites it from the run file.

``--publish`` also writes the summary to ``docs/dem-reference-summary.json``
(``PUBLISHED_SUMMARY``), the copy kept in git that ``benchmarks/speed_accuracy.py`` and
``benchmarks/validation.py`` read by default: the run file and checkpoints stay outside the
repository, so on a new machine the studies still have their reference. Publish only a
finished run of the reference settings.

``--preset`` (default ``paper-2022``) and ``--inlet-solid-fraction``
(``DEMConfig.inlet_solid_fraction``, default the loose conveyor) run the reference under
another density reading or inlet (``docs/density.md``); both are recorded in ``cost.json``
and the summary. Without them the run is the published one, bit for bit. Such a run goes to
its own directory and, published, to its own file beside the reference's:

    nohup python benchmarks/dem_reference.py --preset paper-2022-bulk \\
        --inlet-solid-fraction 0.46 --threads 2 --t-end 1.0 \\
        --out-dir ../granflow-data/dem-reference-bulk > ../granflow-data/dem-reference-bulk/log.txt 2>&1 &
    python benchmarks/dem_reference.py --out-dir ../granflow-data/dem-reference-bulk \\
        --summarise-only --publish docs/dem-reference-bulk-summary.json

``--estimate`` instead times a few steps of the run from the start state, prints the
particle count and extrapolates the cost, and writes nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT.parent / "granflow-data" / "dem-reference"
PUBLISHED_SUMMARY = ROOT / "docs" / "dem-reference-summary.json"
"""The published summary (in git): the studies' default DEM reference."""
STIFFNESS_SCALE = 0.1
"""Chosen with benchmarks/dem_stiffness.py (docs/dem-reference.md): the softest measured
stiffness whose steady h, free-surface height, u and V_pa stay within the spread between
seeds at Table I's E (2.5 %, 1.7 %, 1.0 %, 0.16 %); 0.03 is twice outside it."""
DT_FRACTION = 0.4
"""Time step / Rayleigh time, chosen with benchmarks/dem_stiffness.py --dt-fractions
(docs/dem-reference.md): at stiffness_scale 0.1 the steady profiles at 0.3 and 0.4 stay
within the spread between seeds of those at 0.2 (0.5 just leaves it in the free-surface
height); 0.4 is the upper end of common DEM practice (0.2-0.4) and halves the steps of the
solver's default 0.2 (not the list builds, which the particles' displacement sets)."""
STEADY = (0.9, 1.0)
FRAME = 0.01
MAX_PARTICLES = 3_000_000
TABLE_II = ("h1", "u1", "Fr1", "h1_surface", "h1_upstream", "h1_upstream_surface", "u1_upstream",
            "Fr1_upstream", "Fr1_upstream_surface", "h2", "h2_surface", "ssd_over_d",
            "ssd_mid_over_d", "ssd_foot_over_d", "vacuum_length", "n_particles")
"""The steady readings printed with the summary (Table II's and the like-for-like ones)."""


PRESET = "paper-2022"
"""The default scene: spheres of rho_s = 811.54 kg/m^3 (``docs/density.md``); the published
summary is of it."""


def reference_config(stiffness_scale: float, dt_fraction: float, threads: int | None,
                     inlet_solid_fraction: float | None = None) -> dict:
    """The reference's ``DEMConfig``; ``inlet_solid_fraction`` (the settled inlet) only when
    given, so the default configuration is the published run's."""
    config = {"particle_scale": 1.0, "stiffness_scale": stiffness_scale,
              "dt_fraction": dt_fraction, "fidelity": "full", "max_particles": MAX_PARTICLES,
              "threads": threads}
    if inlet_solid_fraction is not None:
        config["inlet_solid_fraction"] = inlet_solid_fraction
    return config


class SessionCost:
    """This session's wall and CPU seconds, recorded in ``cost.json`` beside the earlier
    sessions' at every checkpoint and at the end, so a killed session keeps its cost up to
    its last checkpoint."""

    def __init__(self, out_dir: Path, threads: int | None, options: dict | None = None):
        self.path = out_dir / "cost.json"
        self.earlier = json.loads(self.path.read_text()) if self.path.exists() else []
        self.entry = {"started": datetime.now(UTC).isoformat(timespec="seconds"),
                      "threads": threads, **(options or {}), "load_before": os.getloadavg()}
        self._wall0, self._cpu0 = time.perf_counter(), time.process_time()

    def record(self, t_reached: float) -> list[dict]:
        self.entry |= {"t_reached": t_reached, "wall_s": time.perf_counter() - self._wall0,
                       "cpu_s": time.process_time() - self._cpu0, "load_now": os.getloadavg()}
        sessions = [*self.earlier, self.entry]
        self.path.write_text(json.dumps(sessions, indent=2))
        return sessions


STEADINESS = ("h1_upstream_surface", "u1_upstream", "h2_surface", "ssd_mid_over_d",
              "mass")
"""The readings whose change from the window before the steady window the summary reports
(``steadiness``): the mean field's Table II readings and the frames' mass in the domain."""


def _in_window(t: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)


def steadiness(run, window: tuple[float, float]) -> dict:
    """How far the readings of ``window`` are from those of the window of as many frames just
    before it: each of ``STEADINESS`` in both (mean field; ``mass``, the mass in the domain,
    as the frames' mean) and the relative change, so a summary read over a window other than
    STEADY shows whether the flow had settled there."""
    from speed_accuracy_analysis import mean_field_diagnostics

    span = window[1] - window[0]
    before = (window[0] - span - FRAME, window[0] - FRAME)
    rows = {}
    for label, w in (("before", before), ("window", window)):
        diag = mean_field_diagnostics(run, run.scene, w)
        mass = run.diagnostics.get("mass")
        diag["mass"] = (float(np.nanmean(mass[_in_window(run.t, w)]))
                        if mass is not None else math.nan)
        rows[label] = {k: diag.get(k, math.nan) for k in STEADINESS}
    change = {k: (rows["window"][k] - rows["before"][k]) / abs(rows["before"][k])
              if rows["before"][k] else math.nan for k in STEADINESS}
    return {"before_s": before, "window_s": window, **rows, "relative_change": change}


def summarise(run_path: Path, sessions: list[dict], window: tuple[float, float] = STEADY) -> dict:
    """The reference's summary: what ``speed_accuracy.py`` and ``validation.py`` compare with.

    ``steady`` is the mean of the frames' diagnostics over ``window`` (default STEADY),
    ``mean_field`` the diagnostics of the field (h, h u, h v, surface height) averaged over
    it (the study's DEM convention), ``steadiness`` their change from the window before
    (:func:`steadiness`), ``frames`` every frame's diagnostics (V_pa, vacuum_length, ...) at
    the run file's frame times; ``t`` and ``V_pa`` repeat the V_pa history; cost in s of all
    sessions.
    """
    from speed_accuracy_analysis import mean_field_diagnostics

    from solvers import read_run

    run = read_run(run_path)
    steady = _in_window(run.t, window)
    diag = {name: float(np.nanmean(series[steady])) if steady.any() else math.nan
            for name, series in run.diagnostics.items()}
    frames = [{"t": float(t), **run.diagnostics_at(k)} for k, t in enumerate(run.t)]
    simulated = float(run.t[-1] - run.t[0])
    n_simulated = run.diagnostics.get("n_simulated")
    particle_steps = (float(np.mean(n_simulated)) * simulated / run.describe["dt_s"]
                      if n_simulated is not None and "dt_s" in run.describe else math.nan)
    return {"summary_version": 2, "solver": "dem", "t": run.t.tolist(), "V_pa": run.V_pa.tolist(),
            "steady_window_s": window, "steady": diag,
            "mean_field": mean_field_diagnostics(run, run.scene, window) if steady.any() else {},
            "steadiness": steadiness(run, window) if steady.any() else {},
            "frames": frames, "simulated_s": simulated, "particle_steps": particle_steps,
            "preset": run.scene.name, "config": run.config, "describe": run.describe,
            "wall_s": sum(s["wall_s"] for s in sessions),
            "cpu_s": sum(s["cpu_s"] for s in sessions), "sessions": sessions,
            "finished_utc": finished_utc(sessions)}


def finished_utc(sessions: list[dict]) -> str:
    """When the last session stopped (its start plus its wall time), else now."""
    last = sessions[-1] if sessions else {}
    if "started" not in last:
        return datetime.now(UTC).isoformat(timespec="seconds")
    end = datetime.fromisoformat(last["started"]) + timedelta(seconds=last["wall_s"])
    return end.isoformat(timespec="seconds")


def estimate(preset: str, config: dict, steps: int) -> None:
    from solvers import make_solver

    solver = make_solver("dem", preset, config)
    sys_ = solver.system
    solver.step(sys_.dt * 200)  # warm-up: compile, first rows
    n0 = sys_.n
    start = time.perf_counter()
    solver.step(sys_.dt * steps)
    rate = 0.5 * (n0 + sys_.n) * steps / (time.perf_counter() - start)
    particles = solver.expected_particles
    total_steps = solver.scene.t_end / sys_.dt
    print(f"dt = {sys_.dt:.3g} s, {total_steps:.3g} steps to {solver.scene.t_end} s, about "
          f"{particles} particles in the domain at steady state; measured {rate:.3g} "
          f"particle-steps/s on {sys_.n} particles (load {os.getloadavg()[0]:.1f}): at that "
          f"rate the run takes about {0.6 * particles * total_steps / rate / 3600:.1f} h "
          "(0.6 x the steady count on average over the run)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out-dir", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--stiffness-scale", type=float, default=STIFFNESS_SCALE)
    parser.add_argument("--dt-fraction", type=float, default=DT_FRACTION)
    parser.add_argument("--t-end", type=float, default=1.3)
    parser.add_argument("--checkpoint-interval", type=float, default=0.02,
                        help="simulated seconds between checkpoints (default 0.02)")
    parser.add_argument("--threads", type=int, help="numba threads (default: the idle cores)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default=PRESET,
                        help=f"scene preset (default {PRESET}; paper-2022-bulk: rho_s read as the "
                             "bulk density, spheres rho_s / phi, docs/density.md)")
    parser.add_argument("--inlet-solid-fraction", type=float,
                        help="DEMConfig.inlet_solid_fraction, in (0, 0.5]: the settled inlet "
                             "(default: the loose conveyor)")
    parser.add_argument("--estimate", type=int, metavar="STEPS",
                        help="time this many steps and extrapolate the cost; writes nothing")
    parser.add_argument("--summarise-only", action="store_true",
                        help="rewrite summary.json from the run file and cost.json; runs nothing")
    parser.add_argument("--steady-window", type=float, nargs=2, default=STEADY,
                        metavar=("T0", "T1"),
                        help=f"window of the steady readings, s (default {STEADY[0]} {STEADY[1]}); "
                             "another window is for a run stopped before 1.0 s, and the summary's "
                             "'steadiness' shows its readings against the window before it")
    parser.add_argument("--publish", nargs="?", type=Path, const=PUBLISHED_SUMMARY,
                        metavar="PATH",
                        help=f"also write the summary to PATH (default {PUBLISHED_SUMMARY.relative_to(ROOT)}, "
                             "the studies' default reference: a finished run of the reference "
                             "settings only; give another run its own file beside it)")
    args = parser.parse_args()
    if args.t_end < 1.0:
        parser.error("--t-end must be at least 1.0 s (the steady state and the inlet stop)")
    config = reference_config(args.stiffness_scale, args.dt_fraction, args.threads,
                              args.inlet_solid_fraction)
    if args.estimate:
        estimate(args.preset, config, args.estimate)
        return

    from solvers import load_scene, make_solver
    from solvers.dem.checkpoint import Checkpointer, load_checkpoint, save_checkpoint
    from solvers.run import run_to_file

    out_dir = args.out_dir.resolve()
    if ROOT in out_dir.parents or out_dir == ROOT:
        parser.error(f"--out-dir {out_dir} lies inside the repository; keep run files out of git")
    run_path, ckpt = out_dir / "reference.h5", out_dir / "reference.ckpt.h5"
    if args.summarise_only:
        if not run_path.exists():
            parser.error(f"--summarise-only: no run file {run_path}")
        cost = out_dir / "cost.json"
        write_summary(out_dir, run_path, json.loads(cost.read_text()) if cost.exists() else [],
                      args.publish, tuple(args.steady_window))
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    if ckpt.exists():
        solver = load_checkpoint(ckpt)
        print(f"resuming from {ckpt} at t = {solver.t:.4g} s")
    else:
        scene = load_scene(args.preset)
        scene = scene.model_validate(scene.model_dump() | {"t_end": args.t_end,
                                                           "output_interval": FRAME})
        solver = make_solver("dem", scene, config)
        solver.reset(seed=args.seed)
        print(f"starting: {solver.describe()['reductions']}, dt = {solver.system.dt:.3g} s")
    resumed = solver.t > 0.0
    cost = SessionCost(out_dir, args.threads, {
        "preset": solver.scene.name, "inlet_solid_fraction": solver.config.inlet_solid_fraction})
    checkpoints = Checkpointer(solver, ckpt, args.checkpoint_interval, run_file=run_path)

    def on_frame(k, obs, diagnostics):
        saved = checkpoints.saved
        checkpoints(k, obs, diagnostics)
        if checkpoints.saved > saved:
            cost.record(solver.t)

    try:
        if solver.t < args.t_end - 1e-9:
            run_to_file(solver, run_path, t_end=args.t_end, output_interval=FRAME,
                        resume=resumed, on_frame=on_frame)
            save_checkpoint(solver, ckpt, run_file=run_path)
    finally:
        sessions = cost.record(solver.t)
    write_summary(out_dir, run_path, sessions, args.publish, tuple(args.steady_window))


def write_summary(out_dir: Path, run_path: Path, sessions: list[dict],
                  publish: Path | None, window: tuple[float, float] = STEADY) -> None:
    """``summary.json`` in ``out_dir`` and, with ``publish``, a copy there; only a run of
    ``PRESET`` with the loose inlet may replace ``PUBLISHED_SUMMARY``."""
    summary = summarise(run_path, sessions, window)
    options = {"preset": summary["preset"],
               "inlet_solid_fraction": summary["config"].get("inlet_solid_fraction")}
    if publish is not None and publish.resolve() == PUBLISHED_SUMMARY and options != {
            "preset": PRESET, "inlet_solid_fraction": None}:
        raise SystemExit(f"--publish: {PUBLISHED_SUMMARY.relative_to(ROOT)} is the reference "
                         f"of {PRESET} with the loose inlet, this run has {options}; "
                         "publish it to its own file (--publish PATH)")
    text = json.dumps(summary, indent=1, default=str)
    (out_dir / "summary.json").write_text(text)
    if publish is not None:
        publish.write_text(text + "\n")
        print(f"published {publish}")
    steady = summary["steady"]
    print(json.dumps({k: steady.get(k) for k in TABLE_II}, indent=2))
    print("steadiness (mean field against the window before):",
          json.dumps(summary["steadiness"], indent=2, default=str))
    print(f"wrote {out_dir / 'summary.json'} from {run_path}")


if __name__ == "__main__":
    main()
