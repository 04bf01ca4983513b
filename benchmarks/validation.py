"""granflow next to the paper (Cui et al. 2022): writes ``docs/validation.md`` and its figures.

Runs (cached as granflow run files under the git-ignored ``benchmarks/results/validation/``;
a finished file is reused, so the script resumes):

* ``continuum``: ``paper-2022`` with the continuum defaults (dx = 1 mm, minmod, auto
  fidelity), 0-1.3 s, a frame every 2 ms;
* ``dem``: ``paper-2022`` with the DEM defaults (4 mm parcels, E / 10, the whole width),
  0-1.3 s, a frame every 5 ms;
* ``mu-ib`` and ``tan-21.5``: the Fig. 22 pair (``paper-2022-mu-ib``,
  ``paper-2022-tan-21.5``), continuum at dx = 2 mm, 0-1.0 s;
* ``refinement``: the continuum's shock readings at dx = 4, 2, 1 and 0.5 mm, mean over
  0.5-0.6 s (``refinement.json``);
* ``dem-no-obstacle``: ``paper-2022-no-obstacle`` with the DEM defaults on the whole width (a
  half domain would put the centre line on its mirror plane), 0-1.0 s, a frame every
  10 ms: the undisturbed stream the upstream window of the ``dem`` run is checked against;
* the options, Table II columns only (0-1.0 s, a frame every 10 ms): ``continuum-earth-pressure``
  (``paper-2022`` with Savage-Hutter's K, ``friction.earth_pressure``, internal angle 26 deg),
  ``dem-settled-inlet`` (the DEM defaults with ``inlet_solid_fraction`` 0.46) and ``dem-bulk``
  (``paper-2022-bulk``, rho_s read as the bulk density).

Beside them, the particle-resolved DEM (1 mm spheres, ``benchmarks/dem_reference.py``) from
its published summary (``docs/dem-reference-summary.json``, ``--dem-reference PATH``) when
it exists, and the same run under ``paper-2022-bulk`` from ``docs/dem-reference-bulk-summary.json``
(``--dem-reference-bulk PATH``); the report says when either does not exist.

    python benchmarks/validation.py              # run what is missing, write the report
    python benchmarks/validation.py --only continuum,mu-ib,tan-21.5

Steady values are the mean over 0.9-1.0 s (the DEM is noisy; the paper averaged ten DEM
solutions at 1.0 s).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import dem_reference  # noqa: E402  (same directory)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from speed_accuracy_analysis import _shown, mean_field_diagnostics, mean_frame, reference_from_summary  # noqa: E402
from speed_accuracy_report import DEM_REFERENCE_SUMMARY, machine_description  # noqa: E402

from solvers import Scene, make_solver, preset, read_run  # noqa: E402
from solvers.bounds import earth_pressure_coefficients, jump_ratio  # noqa: E402
from solvers.diagnostics import (  # noqa: E402
    DIAGNOSTIC_NAMES,
    SURFACE_DIAGNOSTIC_NAMES,
    UPSTREAM_TOLERANCE,
    VACUUM_THICKNESS,
    flow_diagnostics,
    normal_shock_ratio,
)
from solvers.plotting import draw_overhead  # noqa: E402
from solvers.run import run_to_file  # noqa: E402
from solvers.scene import SavageHutterPressure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "validation"
DOC = ROOT / "docs" / "validation.md"
FIGURES = ROOT / "docs" / "figures"
PAPER = json.loads((ROOT / "tests" / "data" / "paper_2022.json").read_text())

RUNS = {
    "continuum": ("continuum", "paper-2022", {"threads": 1}, 1.3, 0.002),
    "dem": ("dem", "paper-2022", {"threads": 1}, 1.3, 0.005),
    "mu-ib": ("continuum", "paper-2022-mu-ib", {"dx": 2e-3, "threads": 1}, 1.0, 0.05),
    "tan-21.5": ("continuum", "paper-2022-tan-21.5", {"dx": 2e-3, "threads": 1}, 1.0, 0.05),
    "dem-no-obstacle": ("dem", "paper-2022-no-obstacle", {"threads": 1, "fidelity": "full"}, 1.0, 0.01),
    "continuum-earth-pressure": ("continuum", "paper-2022", {"threads": 1}, 1.0, 0.01),
    "dem-settled-inlet": ("dem", "paper-2022", {"threads": 1, "inlet_solid_fraction": 0.46}, 1.0, 0.01),
    "dem-bulk": ("dem", "paper-2022-bulk", {"threads": 1}, 1.0, 0.01),
}
"""name -> (solver, preset, config, t_end s, output interval s); one numba thread each (the
machine is shared: parallel loops would wait for their slowest thread). The option runs (the
last three) stop at 1.0 s: they serve Table II only."""
EARTH_PRESSURE_RUNS = {"continuum-earth-pressure": SavageHutterPressure()}
"""Runs whose preset's friction law takes this earth-pressure model (Savage-Hutter's K from the
grains' static internal angle, 26 deg, and the law's basal angle; the paper's, not fitted)."""


def run_scene(name: str) -> Scene:
    """The scene of run ``name``: its preset, with the earth-pressure model of
    ``EARTH_PRESSURE_RUNS`` when it has one."""
    scene = preset(RUNS[name][1])
    if name not in EARTH_PRESSURE_RUNS:
        return scene
    law = scene.friction
    law = type(law).model_validate({**law.model_dump(), "earth_pressure": EARTH_PRESSURE_RUNS[name].model_dump()})
    return scene.model_copy(update={"friction": law})
STEADY = (0.9, 1.0)
REFINEMENT_DX = (4e-3, 2e-3, 1e-3, 0.5e-3)
REFINEMENT_WINDOW = (0.5, 0.6)
"""The continuum's readings under refinement: ``paper-2022`` at each dx (m), the mean of the
diagnostics every 10 ms over this window (s; the continuum's shock is steady from about 0.2 s)."""
DEPOSIT_SPEED = 0.05
"""A centre-line cell in front of the cylinder counts as deposited below this speed, m/s."""


def run_path(name: str) -> Path:
    return RESULTS / f"{name}.h5"


def ensure_run(name: str) -> None:
    """Compute run ``name`` unless a complete run file exists; time it in a side file."""
    kind, _, config, t_end, interval = RUNS[name]
    path, timing = run_path(name), RESULTS / f"{name}.json"
    expected = round(t_end / interval) + 1
    if path.exists() and timing.exists() and len(read_run(path)) == expected:
        return
    RESULTS.mkdir(parents=True, exist_ok=True)
    print(f"running {name}: {kind} {RUNS[name][1]} {config} to {t_end} s", flush=True)
    solver = make_solver(kind, run_scene(name), config)
    start, cpu = time.perf_counter(), time.process_time()
    run_to_file(solver, path, t_end=t_end, output_interval=interval, progress=False)
    timing.write_text(json.dumps({
        "wall_s": time.perf_counter() - start, "cpu_s": time.process_time() - cpu,
        "load_average_after": os.getloadavg(), "describe": solver.describe(),
        "finished_utc": datetime.now(UTC).isoformat(timespec="seconds")}, default=str))


def ensure_refinement() -> dict[str, dict[str, float]]:
    """dx (mm, as text) -> mean readings over REFINEMENT_WINDOW; cached in refinement.json,
    computing only the grids it lacks."""
    path = RESULTS / "refinement.json"
    done = json.loads(path.read_text()) if path.exists() else {}
    for dx in REFINEMENT_DX:
        key = f"{dx * 1e3:g}"
        if key in done:
            continue
        print(f"refinement: continuum paper-2022 dx = {key} mm to {REFINEMENT_WINDOW[1]} s", flush=True)
        solver = make_solver("continuum", "paper-2022", {"dx": dx, "threads": 1})
        cpu = time.process_time()
        solver.step(REFINEMENT_WINDOW[0])
        rows = [solver.diagnostics()]
        while solver.t < REFINEMENT_WINDOW[1] - 1e-9:
            solver.step(0.01)
            rows.append(solver.diagnostics())
        done[key] = {**{k: float(np.mean([r[k] for r in rows])) for k in READING_KEYS if k in rows[0]},
                     "cpu_s": time.process_time() - cpu}
        RESULTS.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(done, indent=1))
    return done


def refinement_table(done: dict[str, dict[str, float]]) -> list[str]:
    keys = (("h1", 1e3), ("h1_upstream", 1e3), ("u1", 1.0), ("u1_upstream", 1.0), ("h2", 1e3),
            ("ssd_mid_over_d", 1.0), ("ssd_foot_over_d", 1.0), ("x_upstream_start", 1e3),
            ("x_upstream_end", 1e3))
    lines = [f"The continuum's readings under refinement (`paper-2022`, cut cells, mean over "
             f"{REFINEMENT_WINDOW[0]}-{REFINEMENT_WINDOW[1]} s, diagnostics on the compute grid; h in mm, "
             "u in m/s, x in mm):", "", "| dx (mm) | " + " | ".join(f"`{k}`" for k, _ in keys) + " | CPU s |",
             "|---:|" + "---:|" * (len(keys) + 1)]
    for dx in sorted(done, key=float, reverse=True):
        d = done[dx]
        lines.append(f"| {dx} | " + " | ".join(fmt(d.get(k, math.nan), sc, 4) for k, sc in keys)
                     + f" | {d['cpu_s']:.0f} |")
    return lines


def steady(run, key: str) -> float:
    sel = (run.t >= STEADY[0] - 1e-9) & (run.t <= STEADY[1] + 1e-9)
    vals = run.diagnostics[key][sel]
    return float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan


def frame_at(run, t: float):
    return run.frame(int(np.argmin(np.abs(run.t - t))))


# -- timeline ------------------------------------------------------------------------------

def front_arrival(run, scene) -> float:
    """First frame time at which material thicker than 1 mm reaches the cylinder's face, s."""
    ob = scene.obstacles[0]
    reached = np.nonzero(run.diagnostics["front_x"] >= ob.center[0] - ob.radius)[0]
    return float(run.t[reached[0]]) if reached.size else math.nan


def front_face_state(run, scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, mean h, mean speed) of the centre-line cells within one diameter upstream of the
    cylinder's forward face, over the frames after the inlet stops."""
    ob = scene.obstacles[0]
    x_face = ob.center[0] - ob.radius
    cols = (run.x < x_face) & (run.x >= x_face - ob.diameter)
    rows = np.argsort(np.abs(run.y - ob.center[1]))[:2]
    ts, hs, ss = [], [], []
    for k in np.nonzero(run.t >= 1.0 - 1e-9)[0]:
        obs = run.frame(int(k))
        h = obs.h[np.ix_(rows, np.nonzero(cols)[0])]
        s = np.hypot(obs.u, obs.v)[np.ix_(rows, np.nonzero(cols)[0])]
        wet = h >= VACUUM_THICKNESS
        ts.append(obs.t)
        hs.append(float(h.mean()))
        ss.append(float(s[wet].mean()) if wet.any() else 0.0)
    return np.array(ts), np.array(hs), np.array(ss)


def deposit_time(run, scene) -> float:
    """First time after the inlet stops at which the material held in front of the cylinder
    (centre line, one diameter upstream) is at rest (mean speed < DEPOSIT_SPEED) with h >= 1 mm."""
    t, h, s = front_face_state(run, scene)
    rest = np.nonzero((s < DEPOSIT_SPEED) & (h >= VACUUM_THICKNESS) & (t > 1.0))[0]
    return float(t[rest[0]]) if rest.size else math.nan


# -- figures -------------------------------------------------------------------------------

def fig_v_pa(runs, reference: dict | None = None) -> str:
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, style in (("continuum", "-"), ("dem", "--")):
        if name in runs:
            ax.plot(runs[name].t, runs[name].V_pa, style, label=f"granflow {name}")
    if reference is not None:
        ax.plot([f["t"] for f in reference["frames"]], [f["V_pa"] for f in reference["frames"]], "-.",
                label="granflow DEM, 1 mm particles")
    ax.axvline(1.0, color="k", lw=0.8, ls=":", label="inlet off (1.0 s)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("V_pa (m/s)")
    ax.set_title("Mean particle speed in the domain (paper Fig. 8)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save(fig, "validation_v_pa.png")


def fig_overhead(runs, scene) -> str:
    names = [n for n in ("continuum", "dem") if n in runs]
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(5.2 * (len(names) + 1), 3.8))
    frames = {n: mean_frame(runs[n], *STEADY) for n in names}
    vmax = max(float(f.h.max()) for f in frames.values()) * 1e3
    for ax, name in zip(axes, names, strict=False):
        image = draw_overhead(ax, frames[name], scene, vmax=vmax)
        ax.set_title(f"granflow {name}, mean over {STEADY[0]}-{STEADY[1]} s", fontsize=9)
    fig.colorbar(image, ax=axes[len(names) - 1], label="h (mm)", shrink=0.8)
    ax = axes[-1]
    for name, colour in zip(names, ("tab:blue", "tab:red"), strict=False):
        f = frames[name]
        ax.contour(f.x * 1e3, f.y * 1e3, np.where(f.solid, np.inf, f.h * 1e3), levels=[1.0],
                   colors=colour, linewidths=1.2)
        ax.plot([], [], color=colour, label=f"{name}: h = 1 mm")
    ob = scene.obstacles[0]
    ax.add_patch(plt.Circle((ob.center[0] * 1e3, ob.center[1] * 1e3), ob.radius * 1e3, color="0.6"))
    ax.set_aspect("equal")
    ax.set_xlim(scene.chute.x_min * 1e3, scene.chute.x_max * 1e3)
    ax.set_ylim(scene.chute.y_min * 1e3, scene.chute.y_max * 1e3)
    ax.set_title("vacuum boundaries overlaid (paper Fig. 16)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_xlabel("x (mm)")
    return save(fig, "validation_overhead.png")


def fig_centre_line(runs, scene) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    snapshots = PAPER["timeline_s"]["snapshots"]
    yc = scene.obstacles[0].center[1]
    for ax, name in zip(axes, ("continuum", "dem"), strict=True):
        if name not in runs:
            ax.set_title(f"{name}: not run")
            continue
        run = runs[name]
        rows = np.argsort(np.abs(run.y - yc))[:2]
        for t in snapshots:
            f = mean_frame(run, t - 0.01, t + 0.01) if name == "dem" else frame_at(run, t)
            ax.plot(f.x * 1e3, f.h[rows].mean(axis=0) * 1e3, label=f"t = {f.t:.3f} s")
        ob = scene.obstacles[0]
        ax.axvspan((ob.center[0] - ob.radius) * 1e3, (ob.center[0] + ob.radius) * 1e3, color="0.85")
        ax.set_title(f"granflow {name}: centre-line thickness (paper Fig. 14)"
                     + (", mean over t +- 10 ms" if name == "dem" else ""), fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("h at y = 100 mm (mm)")
    axes[0].legend(fontsize=7)
    return save(fig, "validation_centre_line.png")


def fig_mu_ib(runs) -> str:
    names = [n for n in ("tan-21.5", "mu-ib") if n in runs]
    fig, axes = plt.subplots(1, len(names), figsize=(5.2 * len(names), 3.8), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        scene = preset(RUNS[name][1])
        f = frame_at(runs[name], 1.0)
        draw_overhead(ax, f, scene, vmax=60.0)
        ax.set_title(f"{scene.name}, t = {f.t:.2f} s", fontsize=9)
    return save(fig, "validation_mu_ib.png")


def fig_run_out(runs, scene) -> str:
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for name, colour in (("continuum", "tab:blue"), ("dem", "tab:red")):
        if name in runs:
            t, h, s = front_face_state(runs[name], scene)
            ax.plot(t, s, color=colour, label=f"{name}: speed")
            ax.plot(t, h * 10, color=colour, ls=":", label=f"{name}: h x 10 (m)")
    for label, t in PAPER["timeline_s"]["upstream_deposit_at_cylinder_front"].items():
        ax.axvline(t, color="k", lw=0.7, ls="--")
        ax.annotate(f"paper {label}", (t, 0.02), fontsize=6, rotation=90)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m/s")
    ax.set_title("Run-out: material on the centre line within 1 D in front of the cylinder", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return save(fig, "validation_run_out.png")


def fig_readings(runs, scene) -> str:
    """Centre-line speed and thickness of the steady mean fields with the readings marked
    (paper Fig. 15): the upstream window, the foot and the mid-height shock position."""
    names = [n for n in ("continuum", "dem") if n in runs]
    fig, axes = plt.subplots(2, len(names), figsize=(5.5 * len(names), 6), sharex=True, squeeze=False)
    ob = scene.obstacles[0]
    for j, name in enumerate(names):
        f = mean_frame(runs[name], *STEADY)
        d = flow_diagnostics(f.h, f.u, f.v, f.x, f.y, f.solid, scene, surface=f.surface_height)
        rows = np.argsort(np.abs(f.y - ob.center[1]))[:2]
        speed = np.hypot(f.u, f.v)[rows].mean(axis=0)
        axes[0, j].plot(f.x * 1e3, speed, color="k")
        axes[1, j].plot(f.x * 1e3, f.h[rows].mean(axis=0) * 1e3, color="k", label="h (mass-equivalent)")
        if f.surface_height is not None:
            axes[1, j].plot(f.x * 1e3, f.surface_height[rows].mean(axis=0) * 1e3, color="tab:red",
                            label="free surface")
        for ax in axes[:, j]:
            ax.axvspan(d["x_upstream_start"] * 1e3, d["x_upstream_end"] * 1e3, color="tab:green", alpha=0.25,
                       label="upstream window")
            ax.axvline(d["x_foot"] * 1e3, color="tab:orange", ls="--", label="foot")
            ax.axvline(d["x_shock"] * 1e3, color="tab:purple", ls=":", label="mid-height")
            ax.axvspan((ob.center[0] - ob.radius) * 1e3, (ob.center[0] + ob.radius) * 1e3, color="0.85")
            ax.grid(alpha=0.3)
        axes[0, j].set_title(f"granflow {name}, centre line, mean over {STEADY[0]}-{STEADY[1]} s", fontsize=9)
        axes[0, j].set_ylabel("|u| (m/s)")
        axes[1, j].set_ylabel("h (mm)")
        axes[1, j].set_xlabel("x (mm)")
        axes[1, j].legend(fontsize=7)
        axes[0, j].set_xlim(scene.chute.x_min * 1e3, (ob.center[0] + ob.radius) * 1e3)
    return save(fig, "validation_readings.png")


def save(fig, name: str) -> str:
    FIGURES.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(FIGURES / name, dpi=100)
    plt.close(fig)
    return name


# -- report --------------------------------------------------------------------------------

def fmt(x: float, scale: float = 1.0, digits: int = 3) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x * scale:.{digits}g}"


def _reading_values(d: dict[str, float]) -> dict[str, float]:
    """Every shock reading of one column (NaN where the source does not hold it; a source from
    before ``ssd_mid_over_d`` was named gives it as ``ssd_over_d``, the same reading)."""
    out = {k: float(d.get(k, math.nan)) for k in READING_KEYS}
    if "ssd_mid_over_d" not in d:
        out["ssd_mid_over_d"] = out["ssd_over_d"]
    return out


READING_KEYS = (*(n for n in DIAGNOSTIC_NAMES if not n.startswith(("vacuum", "front"))),
                *SURFACE_DIAGNOSTIC_NAMES)
"""The shock readings of ``solvers.diagnostics`` (foot, mid-height, upstream average, free surface)."""

REFERENCE_COLUMN = "granflow DEM particle-resolved, 1 mm (diagnostics of the mean field)"
CONTINUUM_COLUMN = "granflow continuum (mean of the frames' diagnostics)"
DEM_FRAMES_COLUMN = "granflow dem (mean of the frames' diagnostics)"
DEM_MEAN_COLUMN = "granflow dem (diagnostics of the mean field)"
EARTH_PRESSURE_COLUMN = "granflow continuum, Savage-Hutter K (mean of the frames' diagnostics)"
SETTLED_INLET_COLUMN = "granflow dem, settled inlet phi = 0.46 (diagnostics of the mean field)"
BULK_COLUMN = "granflow dem, `paper-2022-bulk` (diagnostics of the mean field)"
BULK_REFERENCE_COLUMN = "granflow DEM particle-resolved, `paper-2022-bulk`, 1 mm (diagnostics of the mean field)"
OPTION_COLUMNS = {"continuum-earth-pressure": EARTH_PRESSURE_COLUMN, "dem-settled-inlet": SETTLED_INLET_COLUMN,
                  "dem-bulk": BULK_COLUMN}
"""Run -> Table II column of each option run (the continuum's from its frames, the DEM's from its
mean field, as the default columns)."""
BULK_REFERENCE_SUMMARY = ROOT / "docs" / "dem-reference-bulk-summary.json"
"""The particle-resolved run under ``paper-2022-bulk``'s reading (``benchmarks/dem_reference.py
--preset paper-2022-bulk``), published beside the first one; its column says 'not run' until
it exists (``--dem-reference-bulk PATH``)."""


def dem_frame_diagnostics(run, scene) -> dict[str, float]:
    """Mean over the steady frames of each frame's readings, recomputed from the run file's
    fields with its free-surface height (the DEM reads its diagnostics on the observation
    grid, so the file's float32 fields give them to single precision)."""
    ks = np.nonzero((run.t >= STEADY[0] - 1e-9) & (run.t <= STEADY[1] + 1e-9))[0]
    rows = []
    for k in ks:
        f = run.frame(int(k))
        rows.append(flow_diagnostics(*(a.astype(float) for a in (f.h, f.u, f.v)), f.x, f.y, f.solid, scene,
                                     surface=f.surface_height.astype(float)))
    return {key: float(np.nanmean([r[key] for r in rows])) if any(math.isfinite(r[key]) for r in rows)
            else math.nan for key in rows[0]}


def granflow_columns(runs, scene, reference: dict | None = None,
                     bulk: dict | None = None) -> dict[str, dict[str, float]]:
    """Column label -> steady shock readings of each granflow run, of the option runs and of the
    particle-resolved references (``reference`` and, under ``paper-2022-bulk``, ``bulk``: study
    results from ``speed_accuracy_analysis.reference_from_summary``)."""
    cols = {}
    if "continuum" in runs:
        r = runs["continuum"]
        cols[CONTINUUM_COLUMN] = _reading_values({k: steady(r, k) for k in READING_KEYS if k in r.diagnostics})
    if "dem" in runs:
        cols[DEM_FRAMES_COLUMN] = _reading_values(dem_frame_diagnostics(runs["dem"], scene))
        cols[DEM_MEAN_COLUMN] = _reading_values(mean_field_diagnostics(runs["dem"], scene))
    if reference is not None:
        label = REFERENCE_COLUMN if reference["steady_from"] == "mean field" else \
            REFERENCE_COLUMN.replace("diagnostics of the mean field", "mean of the frames' diagnostics")
        cols[label] = _reading_values(reference["mean_field"])
    for name, label in OPTION_COLUMNS.items():
        if name in runs:
            run = runs[name]
            cols[label] = _reading_values(mean_field_diagnostics(run, run.scene) if RUNS[name][0] == "dem" else
                                          {k: steady(run, k) for k in READING_KEYS if k in run.diagnostics})
    if bulk is not None:
        cols[BULK_REFERENCE_COLUMN] = _reading_values(bulk["mean_field"])
    return cols


def _is_dem(label: str) -> bool:
    return "dem" in label.lower()


LIKE_FOR_LIKE = (
    ("h1 (mm)", "h1_mm", 1e3, "h1_upstream", "h1_upstream_surface",
     "upstream average over the window (free surface for the DEM)"),
    ("u1 (m/s)", "u1_m_per_s", 1.0, "u1_upstream", "u1_upstream",
     "upstream average over the window (the paper: 'an averaged value according to the velocity profile')"),
    ("Fr1", "Fr1", 1.0, "Fr1_upstream", "Fr1_upstream_surface", "u1 / sqrt(g h1 cos zeta) of the two rows above"),
    ("h2 (mm)", "h2_mm", 1e3, "h2", "h2_surface", "peak within 2 D in front of the face (free surface for the DEM)"),
    ("h2 by Eq. 19 (mm)", None, 1e3, "h2_theory_upstream", "h2_theory_upstream",
     "Eq. 19 from h1_upstream and Fr1_upstream (on the mass-equivalent h for the DEM: the jump "
     "relation holds on the depth that carries the mass, not on a loose layer's free surface)"),
    ("SSD / D, mid-height", "ssd_over_diameter", 1.0, "ssd_mid_over_d", "ssd_mid_over_d",
     "x_face - (where h crosses (h1 + h2) / 2), over D; on the mass-equivalent h for the DEM"),
    ("SSD / D, foot", "ssd_over_diameter", 1.0, "ssd_foot_over_d", "ssd_foot_over_d",
     "x_face - (the foot of the jump), over D; on the mass-equivalent h for the DEM"),
)
"""Table II like for like: label, paper key (None: its Eq. 19 columns), scale, the continuum's
reading, the DEM's reading, the rule."""
EXPERIMENT_TARGETS = (("h1 (mm)", 11.9e-3), ("u1 (m/s)", 1.53), ("Fr1", 5.11), ("h2 (mm)", 72e-3),
                      ("SSD / D, mid-height", 0.21), ("SSD / D, foot", 0.21))


def like_for_like(label: str, vals: dict[str, float]) -> dict[str, float]:
    """Row label -> the column's reading of that row, as the paper reads it."""
    return {row: vals[key_d if _is_dem(label) else key_c] for row, _, _, key_c, key_d, _ in LIKE_FOR_LIKE}


def paper_value(paper_key: str | None, column: str) -> float | None:
    """The paper's Table II value of a row (``None``: its Eq. 19 column) for one column."""
    t2 = PAPER["table_II"]
    if paper_key is None:
        theory = {"dem": "theory_from_dem", "continuum": "theory_from_continuum"}.get(column)
        return None if theory is None else t2["h2_mm"][t2["columns"].index(theory)]
    return t2[paper_key][t2["columns"].index(column)]


def table_ii(runs, scene, reference: dict | None, bulk: dict | None = None) -> list[str]:
    mine = granflow_columns(runs, scene, reference, bulk)
    lfl = {label: like_for_like(label, vals) for label, vals in mine.items()}
    paper_cols = ("experiment", "dem", "continuum")
    absent = [] if bulk is not None else [BULK_REFERENCE_COLUMN]
    head = [f"paper {c}" for c in paper_cols] + list(mine) + absent
    lines = ["### As the paper reads it", "",
             "| quantity | reading rule (granflow) | " + " | ".join(head) + " |",
             "|---|---|" + "---:|" * len(head)]
    for row, paper_key, scale, _, _, rule in LIKE_FOR_LIKE:
        cells = [fmt(paper_value(paper_key, c)) for c in paper_cols]
        cells += [fmt(lfl[label][row], scale) for label in mine] + ["not run"] * len(absent)
        lines.append(f"| {row} | {rule} | " + " | ".join(cells) + " |")
    lines += ["", "The paper's SSD row gives one number per column without saying how the shock "
              "position was read; it is repeated on both SSD rows. Its 'h2 by Eq. 19' are its "
              "Theory-1 (from the DEM) and Theory-2 (from the continuum) columns.", "",
              "### Every reading", "", "| diagnostic | " + " | ".join([*mine, *absent]) + " |",
              "|---|" + "---:|" * (len(mine) + len(absent))]
    for key in READING_KEYS:
        scale = 1.0 if key.startswith(("u1", "Fr1", "ssd")) else 1e3
        unit = "" if key.startswith(("Fr1", "ssd")) else (" (m/s)" if key.startswith("u1") else " (mm)")
        lines.append(f"| `{key}`{unit} | " + " | ".join([*(fmt(v[key], scale) for v in mine.values()),
                                                         *["not run"] * len(absent)]) + " |")
    lines += ["", *READING_NOTES]
    return lines


READING_NOTES = [
    "How each reading is made (`solvers/diagnostics.py`; all on the centre line y = 100 mm of the "
    "primary cylinder, face x_face = 286 mm, D = 28 mm):",
    "",
    "| name | unit | rule | the paper's reading |",
    "|---|---|---|---|",
    "| `h1`, `u1`, `Fr1` | m, m/s, - | at the **foot** of the jump: the first cell upstream of the half-height "
    "point where the thickness stops rising faster than 1 % per mm; Fr1 = u1 / sqrt(g h1 cos zeta) | not the "
    "paper's (a single cell, inside the DEM's upstream influence) |",
    "| `h1_upstream`, `u1_upstream`, `Fr1_upstream` | m, m/s, - | the **upstream average**: means of h and \\|u\\| "
    "over the band of cells around the centre-line speed maximum between the inlet and the jump whose speed is "
    "within 2 % of it (`UPSTREAM_TOLERANCE`); Fr1 from the two means | u1: 'an averaged value according to the "
    "velocity profile given in Fig. 15' (Sec. IV C); h1: the thickness 'upstream of the shock' from the "
    "profiles of Fig. 14, 'the flow thickness upstream of the shock, say, around x = 270 mm' (Sec. V B) |",
    "| `x_upstream_start`, `x_upstream_end` | m | the band's edges, found from each profile | - |",
    "| `h2` | m | the peak thickness within 2 D in front of the face | the shock height at the cylinder's front "
    "(Fig. 14) |",
    "| `h2_theory`, `h2_theory_upstream` | m | Eq. 19 from the foot's and from the upstream average's h1 and Fr1 "
    "| Theory-1 and Theory-2 columns (Eq. 19 from its h1 and Fr1) |",
    "| `x_shock`, `ssd_over_d` = `ssd_mid_over_d` | m, - | the **mid-height** reading: where h crosses "
    "(h1 + h2) / 2, SSD = (x_face - x_shock) / D | not stated |",
    "| `x_foot`, `ssd_foot_over_d` | m, - | the **foot** reading: the foot cell's downstream edge, "
    "(x_face - x_foot) / D | not stated |",
    "| `h1_surface`, `h2_surface`, `h1_upstream_surface`, `Fr1_upstream_surface` | m, m, m, - | DEM only: the "
    "same rules on the free-surface height (twice the mean height of the particle centres; the upstream window "
    "is the speed's, the same as `h1_upstream`'s); the names without `_surface` are read on the "
    "mass-equivalent h (mass per area over rho_s). For the continuum h is both | the experiment's thicknesses "
    "are free-surface heights from side views (Fig. 4) |",
    "",
    "Columns: the continuum's are the mean over the frames of 0.9-1.0 s of the diagnostics the "
    "solver read on its compute grid; the DEM's 'mean of the frames' are recomputed from the run "
    "file's float32 fields with its free surface (they equal the solver's own stored diagnostics "
    "to 1e-8 relative where it has them), 'mean field' are the readings of the 0.9-1.0 s time-averaged "
    "field (the paper averaged ten DEM solutions). The particle-resolved column comes from "
    "`docs/dem-reference-summary.json`, which stores the mean field's foot, mid-height and "
    "free-surface-foot readings only (h1, u1, Fr1, h2, h2_theory, ssd_over_d, x_shock, h1_surface, "
    "h2_surface), not the fields: its upstream averages and foot standoff cannot be read from it ('-') "
    "until the reference is re-run (`benchmarks/dem_reference.py` stores them in its summary through "
    "`speed_accuracy_analysis.mean_field_diagnostics`). The option columns (Savage-Hutter's K, the settled "
    "inlet, `paper-2022-bulk`) are read as the default column of their solver (the continuum's frames, the "
    "DEM's mean field) from runs to 1.0 s with a frame every 10 ms; the bulk-reading particle-resolved "
    "column from `docs/dem-reference-bulk-summary.json`, 'not run' while it does not exist.",
]


def bulk_note(bulk: dict | None, where: str) -> str:
    """Where the bulk-reading particle-resolved column comes from, or that it has not run."""
    if bulk is None:
        return (f"The particle-resolved DEM under `paper-2022-bulk` ({BULK_REFERENCE_COLUMN}) has **not run**: "
                f"its summary `{where}` does not exist (`benchmarks/dem_reference.py --preset paper-2022-bulk`, "
                "published there); `python benchmarks/validation.py --report-only` fills its column once it does.")
    return (f"The particle-resolved column under `paper-2022-bulk` is read from `{where}` "
            f"({bulk['cpu_s'] / 3600:.1f} h CPU, to t = {bulk['frames'][-1]['t']:.3g} s).")


def load_reference(path: Path) -> tuple[dict | None, str]:
    """The particle-resolved run's summary as a study result (or None) and where it was looked for."""
    return (reference_from_summary(json.loads(path.read_text()), path) if path.exists() else None), _shown(path)


def reference_note(reference: dict | None, where: str = _shown(DEM_REFERENCE_SUMMARY)) -> str:
    if reference is None:
        return ("**The particle-resolved DEM is pending.** Its run (`benchmarks/dem_reference.py`: 1 mm "
                f"spheres, about 1.55 million in the domain, whole width, stiffness_scale "
                f"{dem_reference.STIFFNESS_SCALE:g}, dt_fraction {dem_reference.DT_FRACTION:g}, to at least "
                "1.0 s; hours of CPU here, resumable from its checkpoints) has not published its summary "
                f"`{where}` yet (`--publish`); `python benchmarks/validation.py --report-only` adds "
                "its column (and its V_pa history) once it has.")
    return (f"The particle-resolved column is read from `{where}` ({reference['cpu_s'] / 3600:.1f} h CPU, "
            f"to t = {reference['frames'][-1]['t']:.3g} s).")


def write_report(runs, timings, reference: dict | None = None, where: str = _shown(DEM_REFERENCE_SUMMARY),
                 bulk: dict | None = None, bulk_where: str = _shown(BULK_REFERENCE_SUMMARY)) -> None:
    scene = preset("paper-2022")
    figs = {}
    if "continuum" in runs or "dem" in runs:
        figs = {"v_pa": fig_v_pa(runs, reference), "overhead": fig_overhead(runs, scene),
                "centre": fig_centre_line(runs, scene), "run_out": fig_run_out(runs, scene),
                "readings": fig_readings(runs, scene)}
    if "mu-ib" in runs or "tan-21.5" in runs:
        figs["mu_ib"] = fig_mu_ib(runs)
    paper_t = PAPER["timeline_s"]
    lines = [
        "# granflow against the paper (Cui et al. 2022)", "",
        "Generated by `python benchmarks/validation.py` (run files cached in the git-ignored "
        "`benchmarks/results/validation/`).", "",
        f"Machine: {machine_description()}; **shared** (the runs ran one after another beside other "
        "work; load averages after each run below). Dates: " + ", ".join(
            f"{n} {t['finished_utc']}" for n, t in timings.items()) + ".", "",
        "| run | solver, preset, config | wall s | CPU s | load average after | reductions |",
        "|---|---|---:|---:|---:|---|",
    ]
    for name, t in timings.items():
        kind, pre, cfg, _, _ = RUNS[name]
        d = t["describe"]
        red = d.get("reductions", [])
        red = red if isinstance(red, list) else [str(red)]
        pre = f"`{pre}` + Savage-Hutter K" if name in EARTH_PRESSURE_RUNS else f"`{pre}`"
        lines.append(f"| {name} | {kind}, {pre}, {cfg or 'defaults'} | {t['wall_s']:.0f} | "
                     f"{t['cpu_s']:.0f} | {t['load_average_after'][0]:.1f} | {'; '.join(map(str, red))} |")
    lines += ["", "## Table II: the shock at t = 1.0 s", "", *table_ii(runs, scene, reference, bulk), ""]
    lines += [reference_note(reference, where), "", bulk_note(bulk, bulk_where), ""]
    lines += ["## Where granflow still differs from the experiment", "",
              "Read like for like (the table above); issue 23's targets are checked in the findings at the "
              "end of this page. No parameter was tuned to Table II.", "",
              *against_experiment(runs, scene, reference), *options_against_experiment(runs, scene), ""]
    refinement = RESULTS / "refinement.json"
    if refinement.exists():
        lines += [*refinement_table(json.loads(refinement.read_text())), ""]
    if "readings" in figs:
        lines += ["Where each reading is taken, on the centre-line profiles of the steady mean fields "
                  "(the paper's Figs. 14 and 15):", "", f"![readings](figures/{figs['readings']})", ""]
    lines += ["## Timeline", "", "| event | granflow continuum | granflow DEM | paper |", "|---|---:|---:|---|"]
    arrival = {n: front_arrival(runs[n], scene) for n in ("continuum", "dem") if n in runs}
    deposit = {n: deposit_time(runs[n], scene) for n in ("continuum", "dem") if n in runs}
    lines.append(f"| front (h >= 1 mm) reaches the cylinder's face x = 286 mm (s) | "
                 f"{fmt(arrival.get('continuum'), 1, 4)} | {fmt(arrival.get('dem'), 1, 4)} | "
                 f"{paper_t['front_reaches_cylinder']} |")
    dep = paper_t["upstream_deposit_at_cylinder_front"]
    lines.append(f"| deposit at rest in front of the cylinder after the inlet stops at 1.0 s (s) | "
                 f"{fmt(deposit.get('continuum'), 1, 4)} | {fmt(deposit.get('dem'), 1, 4)} | "
                 f"continuum {dep['continuum']}, DEM and experiment {dep['dem_and_experiment']} |")
    lines += ["", f"Deposit: the first frame after 1.0 s at which the centre-line cells within one "
              f"diameter upstream of the forward face hold h >= 1 mm with mean speed below "
              f"{DEPOSIT_SPEED} m/s (the paper reads it from its snapshots; granflow's frames are "
              "2 ms apart for the continuum, 5 ms for the DEM). '-' means it never happened within 1.3 s.", ""]
    if "run_out" in figs:
        lines += [f"![run-out](figures/{figs['run_out']})", "",
                  "## V_pa: run-up, steady state, run-out (Fig. 8)", "", f"![V_pa](figures/{figs['v_pa']})", "",
                  "## Overhead thickness and the h = 1 mm vacuum boundary at t = 1.0 s (Fig. 16)", "",
                  f"![overhead](figures/{figs['overhead']})", "",
                  "## Centre-line thickness at the paper's snapshot times (Fig. 14)", "",
                  f"![centre line](figures/{figs['centre']})", ""]
    if "mu_ib" in figs:
        lines += ["## mu(I_b) against constant tan(21.5 deg): the granular vacuum (Fig. 22)", "",
                  "| preset | vacuum area (cm^2) | vacuum length (mm) | vacuum open to the outflow | h2 (mm) |",
                  "|---|---:|---:|---:|---:|"]
        for name in ("tan-21.5", "mu-ib"):
            if name in runs:
                r = runs[name]
                lines.append(f"| `{RUNS[name][1]}` | {fmt(r.diagnostics['vacuum_area'][-1], 1e4)} | "
                             f"{fmt(r.diagnostics['vacuum_length'][-1], 1e3)} | "
                             f"{fmt(r.diagnostics['vacuum_open'][-1], 1, 1)} | "
                             f"{fmt(r.diagnostics['h2'][-1], 1e3)} |")
        lines += ["", f"![mu(I_b)](figures/{figs['mu_ib']})", "", VACUUM_POINTER, ""]
    lines += ["## Where granflow differs from the paper, and why", "",
              *findings(runs, scene, arrival, deposit, reference, bulk),
              "", "Why:", "", *DIFFERENCES, ""]
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC.relative_to(ROOT)}")


VACUUM_POINTER = ("The vacuum under grid refinement (both laws, thresholds 0.5 / 1 / 2 mm, read on "
                  "an observation grid as fine as the compute grid, where the table above reads "
                  "the 2 mm one): [vacuum.md](vacuum.md).")
SSD_EITHER = "SSD / D, either reading"
TARGETS = ((CONTINUUM_COLUMN, 0.10, ("u1 (m/s)", "h2 (mm)")),
           (DEM_MEAN_COLUMN, 0.25, ("h1 (mm)", "u1 (m/s)", "h2 (mm)", SSD_EITHER)),
           (REFERENCE_COLUMN, 0.15, ("h1 (mm)", "u1 (m/s)", "h2 (mm)", SSD_EITHER)),
           (EARTH_PRESSURE_COLUMN, 0.10, ("u1 (m/s)", "h2 (mm)")),
           (SETTLED_INLET_COLUMN, 0.25, ("h1 (mm)", "u1 (m/s)", "h2 (mm)", SSD_EITHER)),
           (BULK_COLUMN, 0.25, ("h1 (mm)", "u1 (m/s)", "h2 (mm)", SSD_EITHER)),
           (BULK_REFERENCE_COLUMN, 0.15, ("h1 (mm)", "u1 (m/s)", "h2 (mm)", SSD_EITHER)))
"""Issue 23's targets against the experiment: column, tolerance, the rows it applies to
(``SSD_EITHER``: the nearer of the mid-height and foot readings, the paper's being unknown)."""
CONTINUUM_OPTIONS = (CONTINUUM_COLUMN, EARTH_PRESSURE_COLUMN)
"""The continuum's physically motivated options (K = 1, Savage-Hutter's K): the target is on the best."""


def experiment_errors(label: str, vals: dict[str, float]) -> dict[str, float]:
    """Row -> relative difference of the column's like-for-like reading from the experiment (and
    ``SSD_EITHER``)."""
    lfl = like_for_like(label, vals)
    errors = {row: lfl[row] / target - 1.0 for row, target in EXPERIMENT_TARGETS}
    ssd = [e for r, e in errors.items() if r.startswith("SSD") and math.isfinite(e)]
    errors[SSD_EITHER] = min(ssd, key=abs) if ssd else math.nan
    return errors


def best_continuum_option(columns: dict[str, dict[str, float]]) -> list[str]:
    """The continuum option nearest the experiment on the target's rows (largest |difference|)."""
    tol, rows = next((t, r) for label, t, r in TARGETS if label == CONTINUUM_COLUMN)
    worst = {label: max(abs(experiment_errors(label, columns[label])[r]) for r in rows)
             for label in CONTINUUM_OPTIONS if label in columns}
    worst = {label: w for label, w in worst.items() if math.isfinite(w)}
    if len(worst) < 2:
        return []
    best = min(worst, key=worst.get)
    verdict = "met" if worst[best] <= tol else "missed"
    return [f"- **Continuum, best option** on {' and '.join(rows)}: {best}, largest difference "
            f"{100 * worst[best]:.0f} % (the other: " + ", ".join(f"{100 * w:.0f} %" for label, w in worst.items()
                                                             if label != best)
            + f"). Target (within {100 * tol:.0f} %): **{verdict}**."]


def experiment_findings(runs, scene, reference: dict | None, bulk: dict | None = None) -> list[str]:
    """Each granflow column against the experiment, read like for like, and issue 23's targets."""
    out = []
    tolerance = {label: (tol, rows) for label, tol, rows in TARGETS}
    columns = granflow_columns(runs, scene, reference, bulk)
    for label, vals in columns.items():
        lfl = like_for_like(label, vals)
        errors = experiment_errors(label, vals)
        parts = [f"{row} {fmt(lfl[row], 1e3 if '(mm)' in row else 1.0)} ({100 * errors[row]:+.0f} %)"
                 if math.isfinite(errors[row]) else f"{row} not readable" for row, _ in EXPERIMENT_TARGETS]
        line = f"- {label} against the experiment: " + "; ".join(parts) + "."
        if label in tolerance:
            tol, rows = tolerance[label]
            missed = [r for r in rows if math.isfinite(errors[r]) and abs(errors[r]) > tol]
            met = [r for r in rows if math.isfinite(errors[r]) and abs(errors[r]) <= tol]
            unread = [r for r in rows if not math.isfinite(errors[r])]
            line += (f" Target, within {100 * tol:.0f} %: "
                     + "; ".join(text for text in (f"met on {', '.join(met)}" if met else "",
                                                   f"missed on {', '.join(missed)}" if missed else "",
                                                   f"not checkable on {', '.join(unread)}" if unread else "")
                                 if text) + ".")
        out.append(line)
    out += best_continuum_option(columns)
    if bulk is None:
        out.append(f"- {BULK_REFERENCE_COLUMN}: not run (target within 15 % not checkable).")
    return out


def centre_line_mean(run, scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, |u|, h) on the cylinder's centre line (the two rows nearest it) of the 0.9-1.0 s mean
    field (m, m/s, m)."""
    f = mean_frame(run, *STEADY)
    rows = np.argsort(np.abs(f.y - scene.obstacles[0].center[1]))[:2]
    return f.x, np.hypot(f.u, f.v)[rows].mean(axis=0), f.h[rows].mean(axis=0)


PAPER_UPSTREAM_X = 0.270
"""Where the paper reads the flow upstream of the shock, m (Sec. V B: 'the flow thickness upstream
of the shock, say, around x = 270 mm')."""


def influence_onset(runs, scene) -> tuple[float, float, float] | None:
    """(x, m; the obstacle-free speed there and at PAPER_UPSTREAM_X, m/s): x is the upstream
    edge of the stretch, ending at the cylinder's face, along which the DEM's centre-line speed
    is more than UPSTREAM_TOLERANCE below the obstacle-free DEM's (both mean fields over
    0.9-1.0 s); None without both runs."""
    if not {"dem", "dem-no-obstacle"} <= set(runs):
        return None
    x, s_cyl, _ = centre_line_mean(runs["dem"], scene)
    x0, s_free, _ = centre_line_mean(runs["dem-no-obstacle"], scene)
    free = np.interp(x, x0, s_free)
    face = scene.obstacles[0].center[0] - scene.obstacles[0].radius
    i = int(np.searchsorted(x, face)) - 1
    while i > 0 and s_cyl[i - 1] < (1.0 - UPSTREAM_TOLERANCE) * free[i - 1]:
        i -= 1
    return float(x[i] - 0.5 * (x[1] - x[0])), float(free[i]), float(np.interp(PAPER_UPSTREAM_X, x0, s_free))


def against_experiment(runs, scene, reference: dict | None) -> list[str]:
    """Where granflow still differs from the experiment, by how much, and the measured cause left."""
    t2, cols = PAPER["table_II"], PAPER["table_II"]["columns"]
    exp = {k: t2[k][cols.index("experiment")] for k in ("h1_mm", "u1_m_per_s", "Fr1", "h2_mm")}
    own = exp["h1_mm"] * normal_shock_ratio(exp["Fr1"])
    columns = granflow_columns(runs, scene, reference)
    out = []
    if CONTINUUM_COLUMN in columns:
        c = columns[CONTINUUM_COLUMN]
        paper_h2 = t2["h2_mm"][cols.index("continuum")]
        out.append(
            f"- **Continuum h2 {c['h2'] * 1e3:.1f} mm, {100 * (c['h2'] * 1e3 / exp['h2_mm'] - 1):+.0f} % "
            f"against the experiment's {exp['h2_mm']:g} mm.** Its upstream state is the experiment's "
            f"(h1_upstream {c['h1_upstream'] * 1e3:.2f} mm, "
            f"{100 * (c['h1_upstream'] * 1e3 / exp['h1_mm'] - 1):+.0f} %; "
            f"u1_upstream {c['u1_upstream']:.3f} m/s, {100 * (c['u1_upstream'] / exp['u1_m_per_s'] - 1):+.1f} %) "
            f"and its h2 is the paper's continuum's ({paper_h2:g} mm, {100 * (c['h2'] * 1e3 / paper_h2 - 1):+.1f} %). "
            f"The normal-shock relation (Eq. 19, hydrostatic earth pressure K = 1) applied to the experiment's "
            f"own h1 = {exp['h1_mm']:g} mm and Fr1 = {exp['Fr1']:g} gives {own:.1f} mm, "
            f"{100 * (own / exp['h2_mm'] - 1):+.0f} % above the experiment's measured shock; from granflow's "
            f"upstream average it gives {c['h2_theory_upstream'] * 1e3:.1f} mm. So the overshoot is the "
            "depth-averaged jump itself (K = 1 pressure, plus the friction and gravity source over the "
            "heap), not the upstream state and not the numerics. Savage-Hutter's earth pressure "
            "(`friction.earth_pressure`, docs/continuum.md, its Table II readings there and its column "
            "here) does not close the gap: the zone in front of the face sits at the passive coefficient and "
            "the jump overshoots the other way (h2 about 55 mm at 1 mm, SSD/D about 0.44, docs/continuum.md).")
        mid, foot = c["ssd_mid_over_d"], c["ssd_foot_over_d"]
        path = RESULTS / "refinement.json"
        grids = json.loads(path.read_text()) if path.exists() else {}
        by_dx = ", ".join(f"{grids[k]['ssd_mid_over_d']:.3f} / {grids[k]['ssd_foot_over_d']:.3f} at {k} mm"
                          for k in sorted(grids, key=float, reverse=True))
        out.append(
            f"- **Continuum SSD/D: mid-height {mid:.3f} ({100 * (mid / 0.21 - 1):+.0f} %), foot {foot:.3f} "
            f"({100 * (foot / 0.21 - 1):+.0f} %) against 0.21.** Under refinement (mid-height / foot: "
            f"{by_dx or 'not run'}) the mid-height reading stays at granflow's slip-wall standoff while "
            "the foot reading, larger by the captured jump's upstream half, falls toward it: the foot "
            "reading passes the paper's 0.21 at a grid of about 2 mm and has no grid-independent value "
            "of its own. The paper states neither how it read the shock position nor its grid spacing in "
            "front of the face, so which reading its 0.21 is cannot be decided here. Remaining cause: on "
            "the grid-independent (mid-height) reading the standoff is 30 % shorter than the "
            "experiment's, with the same equations and slip wall as the paper's continuum.")
    if DEM_MEAN_COLUMN in columns:
        d = columns[DEM_MEAN_COLUMN]
        phi_window = d["h1_upstream"] / d["h1_upstream_surface"]
        depth = float(runs["dem"].describe.get("inlet_stream_depth_m", math.nan))
        dem = runs["dem"]
        in_window = (dem.t >= STEADY[0] - 1e-9) & (dem.t <= STEADY[1] + 1e-9)

        def spread(key: str) -> float:
            return float(np.nanstd(dem.diagnostics[key][in_window])) if key in dem.diagnostics else math.nan

        onset = influence_onset(runs, scene)
        face = scene.obstacles[0].center[0] - scene.obstacles[0].radius
        onset_text = ""
        if onset is not None:
            gap = onset[0] - d["x_upstream_end"]
            onset_text = (
                f" Against the obstacle-free DEM (`dem-no-obstacle`), the centre-line speed is more than "
                f"{100 * UPSTREAM_TOLERANCE:g} % lower from x = {onset[0] * 1e3:.0f} mm to the face: the upstream "
                f"influence is {(face - onset[0]) * 1e3:.0f} mm long (the paper's DEM: 'the velocity starts to "
                "decrease around x = 270 mm at the free surface', 16 mm ahead of the face). The upstream window, "
                f"{d['x_upstream_start'] * 1e3:.0f}-{d['x_upstream_end'] * 1e3:.0f} mm, found from the cylinder "
                f"run's profile alone, ends {abs(gap) * 1e3:.0f} mm {'ahead of' if gap >= 0 else 'past'} that "
                f"onset; the foot ({d['x_foot'] * 1e3:.0f} mm) lies well inside it. There the obstacle-free "
                f"stream has {onset[1]:.2f} m/s; at the paper's x = 270 mm it has {onset[2]:.2f} m/s "
                f"({100 * (onset[2] / exp['u1_m_per_s'] - 1):+.0f} % against the experiment): the long influence "
                "puts the reading where the stream has not yet accelerated, and the obstacle-free stream "
                "itself is slower than the experiment's.")
        out.append(
            f"- **Default DEM (4 mm parcels), mean field: u1_upstream {d['u1_upstream']:.2f} m/s "
            f"({100 * (d['u1_upstream'] / exp['u1_m_per_s'] - 1):+.0f} %), free-surface h2 "
            f"{d['h2_surface'] * 1e3:.1f} mm "
            f"({100 * (d['h2_surface'] * 1e3 / exp['h2_mm'] - 1):+.0f} %), free-surface h1_upstream "
            f"{d['h1_upstream_surface'] * 1e3:.1f} mm "
            f"({100 * (d['h1_upstream_surface'] * 1e3 / exp['h1_mm'] - 1):+.0f} %), "
            f"SSD/D mid-height {d['ssd_mid_over_d']:.2f} and foot {d['ssd_foot_over_d']:.2f} against 0.21.** "
            f"The foot reading (u1 {d['u1']:.2f} m/s at x = {d['x_foot'] * 1e3:.0f} mm) lies in the region the "
            "cylinder slows; the upstream average reads the stream ahead of it, and is steadier: from frame "
            f"to frame over {STEADY[0]}-{STEADY[1]} s u1_upstream scatters by {spread('u1_upstream'):.3f} m/s "
            f"(standard deviation), the foot's u1 by {spread('u1'):.3f} m/s." + onset_text
            + f" Over the window the layer's solid fraction is h1_upstream / h1_upstream_surface = "
            f"{phi_window:.2f}: the stream is still the loose one released at the inlet"
            + (f" ({depth * 1e3:.1f} mm deep)" if math.isfinite(depth) else "")
            + ", collapsing down the chute (the free-surface curve of the readings figure), so its free "
            "surface is three times the experiment's; and the spheres carry the whole 2.80 kg/s at "
            "rho_s = 811.54 kg/m3, a bulk density used as a particle density (issue 23's density "
            "convention). Remaining causes: the loose inlet stream and the density convention, each "
            "an option now (`DEMConfig.inlet_solid_fraction`, preset `paper-2022-bulk`; their "
            "readings in docs/density.md and, once run, their columns here); for the standoff, the "
            "diffuse jump of 4 mm parcels"
            + (f" (the particle-resolved run's mid-height SSD/D is {columns[REFERENCE_COLUMN]['ssd_mid_over_d']:.2f})"
               if REFERENCE_COLUMN in columns else "") + ".")
    if reference is not None and REFERENCE_COLUMN in columns:
        r = columns[REFERENCE_COLUMN]
        out.append(
            f"- **Particle-resolved DEM (1 mm), from its summary: free-surface h2 {r['h2_surface'] * 1e3:.1f} mm "
            f"({100 * (r['h2_surface'] * 1e3 / exp['h2_mm'] - 1):+.0f} %), SSD/D mid-height {r['ssd_mid_over_d']:.2f} "
            f"({100 * (r['ssd_mid_over_d'] / 0.21 - 1):+.0f} %).** Its upstream averages and foot standoff cannot "
            "be read from the stored summary (no fields); its foot readings, h1_surface "
            f"{r['h1_surface'] * 1e3:.1f} mm and u1 {r['u1']:.2f} m/s, are taken inside the upstream "
            "influence, as the default DEM's are, and are not the paper's reading.")
    return out


def _against(value: float, target: float, scale: float = 1.0, digits: int = 3) -> str:
    return f"{fmt(value, scale, digits)} ({100 * (value / target - 1):+.0f} %)" if math.isfinite(value) else "-"


def options_against_experiment(runs, scene) -> list[str]:
    """The option columns (Savage-Hutter K, settled inlet, bulk reading) against the experiment,
    with what their own readings say about the difference left."""
    exp = dict(EXPERIMENT_TARGETS)
    columns = granflow_columns(runs, scene)
    out = []
    if EARTH_PRESSURE_COLUMN in columns:
        c = columns[EARTH_PRESSURE_COLUMN]
        k_act, k_pass = earth_pressure_coefficients(runs["continuum-earth-pressure"].scene)
        fr_sq = c["Fr1_upstream"] ** 2
        jump = c["h1_upstream"] * jump_ratio(fr_sq, k_act, k_pass)
        out.append(
            f"- **Continuum with Savage-Hutter's K** (K_act {k_act:.3f}, K_pass {k_pass:.3f}): u1_upstream "
            f"{_against(c['u1_upstream'], exp['u1 (m/s)'])} m/s, h2 {_against(c['h2'], exp['h2 (mm)'], 1e3)} mm, "
            f"SSD/D mid-height {_against(c['ssd_mid_over_d'], 0.21)}, foot {_against(c['ssd_foot_over_d'], 0.21)}. "
            "The jump from the active stream into a passive zone (mass and h u^2 + K g_n h^2 / 2 across it, "
            "`solvers.bounds.jump_ratio`) gives, from this column's own upstream average (h1_upstream "
            f"{c['h1_upstream'] * 1e3:.2f} mm, Fr1_upstream {c['Fr1_upstream']:.2f}), {jump * 1e3:.1f} mm before "
            f"the stagnation head; with K = 1 (Eq. 19) {c['h2_theory_upstream'] * 1e3:.1f} mm: the passive K "
            "over the zone in front of the face is what lowers h2 and pushes the jump upstream.")
    base = columns.get(DEM_MEAN_COLUMN)
    for label in (SETTLED_INLET_COLUMN, BULK_COLUMN):
        if label not in columns:
            continue
        d = columns[label]
        phi = d["h1_upstream"] / d["h1_upstream_surface"]
        vs = ""
        if base is not None:
            vs = (f" Against the default DEM: u1_upstream {d['u1_upstream'] - base['u1_upstream']:+.2f} m/s, "
                  f"free-surface h1_upstream {1e3 * (d['h1_upstream_surface'] - base['h1_upstream_surface']):+.1f} mm, "
                  f"free-surface h2 {1e3 * (d['h2_surface'] - base['h2_surface']):+.1f} mm.")
        out.append(
            f"- **{label}**: u1_upstream {_against(d['u1_upstream'], exp['u1 (m/s)'])} m/s, free-surface "
            f"h1_upstream {_against(d['h1_upstream_surface'], exp['h1 (mm)'], 1e3)} mm, free-surface h2 "
            f"{_against(d['h2_surface'], exp['h2 (mm)'], 1e3)} mm, SSD/D mid-height "
            f"{_against(d['ssd_mid_over_d'], 0.21)}, foot {_against(d['ssd_foot_over_d'], 0.21)}. Over the "
            f"upstream window the depth that carries the mass, h1_upstream "
            f"{_against(d['h1_upstream'], exp['h1 (mm)'], 1e3)} mm, is {phi:.2f} of the free surface (the "
            "layer's solid fraction where rho_s is the spheres' density; under `paper-2022-bulk`, where h is "
            "the depth of a layer at the preset's solid fraction, the layer's over the preset's)." + vs)
    return out


def findings(runs, scene, arrival, deposit, reference: dict | None = None, bulk: dict | None = None) -> list[str]:
    """The measured differences, one line per comparison."""
    t2, cols = PAPER["table_II"], PAPER["table_II"]["columns"]
    keys = (("h1 (mm)", "h1_mm", 1e-3), ("u1 (m/s)", "u1_m_per_s", 1.0), ("Fr1", "Fr1", 1.0),
            ("h2 (mm)", "h2_mm", 1e-3), ("SSD / D, mid-height", "ssd_over_diameter", 1.0),
            ("SSD / D, foot", "ssd_over_diameter", 1.0))
    out = experiment_findings(runs, scene, reference, bulk)
    for label, vals in granflow_columns(runs, scene, reference, bulk).items():
        col = cols.index("dem" if _is_dem(label) else "continuum")
        lfl = like_for_like(label, vals)
        parts = [f"{row} {100 * (lfl[row] / (t2[pk][col] * sc) - 1):+.0f} %" for row, pk, sc in keys
                 if math.isfinite(lfl[row])]
        out.append(f"- {label} against the paper's {cols[col]} column, like for like: " + ", ".join(parts) + ".")
    if "dem" in runs:
        dem = runs["dem"]
        steady = (dem.t >= STEADY[0] - 1e-9) & (dem.t <= STEADY[1] + 1e-9)
        phi = float(np.nanmean(dem.diagnostics["solid_fraction"][steady]))
        m_dot = scene.mass_flow_rate()
        u1_paper, h1_paper = t2["u1_m_per_s"][cols.index("dem")], t2["h1_mm"][cols.index("dem")]
        depth = m_dot / (scene.material.density * scene.chute.width * u1_paper)
        out.append("- **Which DEM thickness is compared with the paper, and why.** Beside the experiment "
                   "and the paper's DEM, granflow's DEM h1 and h2 are its **free-surface** readings "
                   "(`h1_upstream_surface`, `h2_surface`: twice the mean height of the particle centres): the "
                   "experiment's thicknesses are read on the free surface from side views (Fig. 4), and so, "
                   "very likely, are the paper's DEM ones (side views, Figs. 9, 10 and 14). The standoff and "
                   "Eq. 19 are read on the **mass-equivalent h** (mass per area over rho_s, `Observation.h`), "
                   "the continuum's depth: the convention of the paper's Eq. 15 (m_dot = rho_s h0 W u0) and "
                   "the depth of the depth-averaged equations behind the normal-shock relation. In the dense "
                   f"flow the free surface lies 1 / phi_b = {1 / phi:.1f} times higher (solid fraction phi_b = "
                   f"{phi:.2f} over 0.9-1.0 s). (By mass balance a layer carrying the inlet's "
                   f"{m_dot:.2f} kg/s evenly over the {scene.chute.width * 1e3:.0f} mm width at the "
                   f"paper's DEM u1 = {u1_paper} m/s is at least {depth * 1e3:.1f} mm deep in "
                   f"mass-equivalent depth, so the paper's DEM h1 of {h1_paper} mm is not a "
                   "mass-carrying depth of either kind; granflow is not tuned toward it.)")
    timeline = PAPER["timeline_s"]
    for name in arrival:
        paper_dep = timeline["upstream_deposit_at_cylinder_front"][
            "continuum" if name == "continuum" else "dem_and_experiment"]
        out.append(f"- {name}: the front reaches the cylinder at {fmt(arrival[name], 1, 4)} s "
                   f"(paper {timeline['front_reaches_cylinder']} s); the deposit in front of it is at rest "
                   f"at {fmt(deposit[name], 1, 4)} s (paper {paper_dep} s).")
    if "mu-ib" in runs and "tan-21.5" in runs:
        a, b = (runs[n].diagnostics["vacuum_area"][-1] for n in ("mu-ib", "tan-21.5"))
        out.append(f"- mu(I_b) against tan(21.5 deg) at 1.0 s: vacuum area {a * 1e4:.2f} against "
                   f"{b * 1e4:.2f} cm^2 ({100 * (a / b - 1):+.1f} %) on the 2 mm grid: the direction of "
                   "the paper's Fig. 22 (mu(I_b) widens the vacuum), a small effect here because mu "
                   "drops only where I_b = sqrt(2) (d / h) Fr exceeds 1, i.e. in the thin layer at the "
                   "vacuum's edge.")
    return out


DIFFERENCES = [
    "- **DEM is a reduced model.** The paper's DEM has 458 300 particles of 1 mm at 1 s with "
    "E = 5.17 MPa (and CFD-coupled air); granflow's default DEM uses 4 mm parcels at the same mass "
    "flow (64 times fewer) and E / 10 over the whole width, in still air (`fidelity=\"auto\"` keeps "
    "the whole width because the cylinder sits on the mirror line, where the symmetry plane, even of "
    "mirror-image parcels, would thin the layer the shock is read on; see docs/dem-reference.md). "
    "The parcels are four times the paper's particles, so the layer is a few parcels deep and "
    "the jump in front of the cylinder "
    "spreads over several parcels: the foot reading (`h1`, `u1`) lies in a layer already "
    "slowed and thickened ahead of the shock (the paper describes this upstream-influence region "
    "for its DEM, Fig. 11), which is why Table II is read on the upstream average (`*_upstream`), "
    "ahead of that region. The speed-accuracy "
    "study shows how the numbers move with particle_scale, stiffness_scale, dt_fraction and the "
    "half domain, against the particle-resolved run once it has finished (until then against the "
    "finest whole-width DEM of the study).",
    "- **Continuum: same equations, different scheme and grid.** granflow solves the paper's "
    "depth-averaged Eqs. (2)-(6) with its default scheme, one-stage MUSCL-Hancock with HLL face "
    "fluxes (`ContinuumConfig.scheme`; docs/continuum.md), on a Cartesian grid "
    "with the cylinder's slip wall in cut cells (fluid fractions and face apertures of the exact "
    "circle), not the paper's NOC scheme on its body-fitted O-grid. The "
    "shock is captured over two to three cells, and h1, h2 and the standoff distance are read on "
    "that captured profile by the rules of `solvers/diagnostics.py` (above): the upstream "
    "average follows the paper's stated reading of u1; for the shock position the paper states "
    "none, so both the mid-height and the foot standoff are given.",
    "- **The standoff distance is granflow's converged slip-wall value.** With cut cells the "
    "mid-height SSD/D is "
    "0.155, 0.147, 0.145 and 0.1445 at dx = 2, 1, 0.5 and 0.25 mm (docs/speed-accuracy.md, obstacle "
    "representation), and the same cut cells reproduce the exact oblique jump at a wedge within "
    "0.03 % in h2 (`tests/continuum/test_inclined_walls.py`). The paper's continuum gives 0.21 with "
    "the same slip condition, like the experiment's 0.21; the paper's DEM gives 0.14. granflow's "
    "earlier staircase obstacle gave 0.206 at 2 mm and 0.181 at 1 mm, nearer the paper, but only by "
    "the drag of its steps, which shrinks under refinement (0.162 at 0.25 mm). Where the paper's "
    "0.21 comes from (its O-grid's resolution in front of the face, its NOC scheme's smearing of the "
    "jump, its reading of the shock position) is not known here; granflow is not tuned towards it.",
    "- **Inlet and timing.** The continuum inlet imposes (h0, h0 u0) uniformly at x = 150 mm from "
    "t = 0 on an empty chute, and its thin front runs ahead at about u + 2 sqrt(g h cos zeta), so "
    "the 1 mm front reaches the cylinder a little early; granflow's DEM inserts parcels at the "
    "inlet; the paper's experiment starts from a gate. Run-out timings depend on how the flow "
    "stops as much as on the model, and granflow's deposit criterion (speed < 0.05 m/s) is its own.",
    "- **Vacuum and contours** are taken at h = 1 mm on the 2 mm observation grid for both solvers "
    "(the DEM's h from parcels coarse-grained with a Gaussian kernel of half a parcel "
    "diameter, `cg_width`), so the DEM boundary follows single parcels where the layer is one "
    "parcel thick.",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=",".join((*RUNS, "refinement")),
                        help="comma-separated runs to compute (and 'refinement')")
    parser.add_argument("--report-only", action="store_true", help="do not compute missing runs")
    parser.add_argument("--dem-reference", type=Path, default=DEM_REFERENCE_SUMMARY, metavar="PATH",
                        help="the particle-resolved run's summary.json (benchmarks/dem_reference.py); "
                             f"default {_shown(DEM_REFERENCE_SUMMARY)}")
    parser.add_argument("--dem-reference-bulk", type=Path, default=BULK_REFERENCE_SUMMARY, metavar="PATH",
                        help="the particle-resolved run's summary.json under paper-2022-bulk; "
                             f"default {_shown(BULK_REFERENCE_SUMMARY)} (absent: its column says 'not run')")
    args = parser.parse_args()
    if not args.report_only:
        for name in args.only.split(","):
            if name.strip() == "refinement":
                ensure_refinement()
            else:
                ensure_run(name.strip())
    runs, timings = {}, {}
    for name in RUNS:
        path, timing = run_path(name), RESULTS / f"{name}.json"
        if path.exists() and timing.exists():
            runs[name] = read_run(path)
            timings[name] = json.loads(timing.read_text())
    write_report(runs, timings, *load_reference(args.dem_reference), *load_reference(args.dem_reference_bulk))


if __name__ == "__main__":
    main()
