"""Reading the speed-accuracy study's results (``benchmarks/speed_accuracy.py``): steady
diagnostics, errors against a reference and against the paper, orders of convergence, the DEM
reference (a cached case or the particle-resolved run's summary) and the time-averaged field
of a run file.

Imports only ``speed_accuracy_cases`` (and ``solvers``): ``dem_reference.py``,
``validation.py`` and ``speed_accuracy_report`` build on it, never the other way round."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from speed_accuracy_cases import (  # same directory
    COARSE_DEM_REFERENCE,
    ROOT,
    STEADY,
)

if TYPE_CHECKING:
    from solvers import Observation

PAPER = json.loads((ROOT / "tests" / "data" / "paper_2022.json").read_text())
QUANTITIES = ("h1", "u1", "Fr1", "h2", "ssd_over_d", "vacuum_length")
TABLE_II_KEYS = {"h1": ("h1_mm", 1e-3), "u1": ("u1_m_per_s", 1.0), "Fr1": ("Fr1", 1.0),
                 "h2": ("h2_mm", 1e-3), "ssd_over_d": ("ssd_over_diameter", 1.0)}
PARTICLE_RESOLVED = "dem-reference-1mm"
"""Case id of the particle-resolved reference row (read from its summary, not run here)."""
DEM_ALL = (*QUANTITIES, "V_pa_history")
"""The diagnostics the DEM recommendation bounds: h1, u1, Fr1, h2, SSD/D, vacuum, V_pa history."""
DEM_TOLERANCE = 0.15
"""The DEM recommendation's bound on the largest relative error against the reference."""


def steady(result: dict) -> dict[str, float]:
    """Steady diagnostics: for the DEM those of the field averaged over the steady window
    (single DEM frames rarely show a shock foot: parcels of 4 mm on a 2 mm grid), for the
    continuum the mean of the frames' diagnostics (NaN frames left out)."""
    rows = [f for f in result["frames"] if STEADY[0] - 1e-9 <= f["t"] <= STEADY[1] + 1e-9]
    if result["solver"] == "dem" and "mean_field" in result:
        out = {key: float(result["mean_field"].get(key, math.nan)) for key in (*QUANTITIES, "h2_theory")}
        out.update({key: float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan
                    for key in ("mass_balance", "mass_in", "h1_surface", "h2_surface")
                    for vals in [np.array([r.get(key, math.nan) for r in rows], dtype=float)]})
        return out
    out = {}
    for key in (*QUANTITIES, "h2_theory", "mass_balance", "mass_in"):
        vals = np.array([r.get(key, math.nan) for r in rows], dtype=float)
        out[key] = float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan
    return out


def frames_with_foot(result: dict) -> str:
    """How many frames of the steady window had a detectable shock foot (finite h1)."""
    rows = [f for f in result["frames"] if STEADY[0] - 1e-9 <= f["t"] <= STEADY[1] + 1e-9]
    if not all("h1" in r for r in rows):
        return "-"
    return f"{sum(math.isfinite(r['h1']) for r in rows)}/{len(rows)}"


def frame_times(result: dict) -> np.ndarray:
    return np.array([f["t"] for f in result["frames"]])


def v_pa(result: dict) -> np.ndarray:
    return np.array([f["V_pa"] for f in result["frames"]])


def rel_err(a: float, ref: float) -> float:
    """|a - ref| / |ref|; a quantity the reference has but ``a`` misses (no shock found) is 100 %."""
    if math.isfinite(ref) and ref != 0.0 and not math.isfinite(a):
        return 1.0
    if not (math.isfinite(a) and math.isfinite(ref)) or ref == 0.0:
        return math.nan
    return abs(a - ref) / abs(ref)


def errors_against(result: dict, ref: dict) -> dict[str, float]:
    """Relative errors of the steady quantities and of the V_pa history (RMS over the mean)."""
    a, b = steady(result), steady(ref)
    out = {q: rel_err(a[q], b[q]) for q in QUANTITIES}
    out["V_pa_history"] = v_pa_history_error(result, ref)
    return out


def v_pa_history_error(result: dict, ref: dict) -> float:
    """RMS(V_pa - V_pa_ref) / mean(V_pa_ref) at ``result``'s frame times within the reference's
    time span (the reference's V_pa interpolated linearly between its frames)."""
    ta, va, tb, vb = frame_times(result), v_pa(result), frame_times(ref), v_pa(ref)
    inside = (ta >= tb[0] - 1e-9) & (ta <= tb[-1] + 1e-9)
    if not inside.any():
        return math.nan
    at = np.interp(ta[inside], tb, vb)
    return float(np.sqrt(np.mean((va[inside] - at) ** 2)) / np.mean(at))


def paper_errors(result: dict) -> dict[str, float]:
    column = "continuum" if result["solver"] == "continuum" else "dem"
    col = PAPER["table_II"]["columns"].index(column)
    a = steady(result)
    return {q: rel_err(a[q], PAPER["table_II"][key][col] * scale)
            for q, (key, scale) in TABLE_II_KEYS.items()}


def headline(errors: dict[str, float], keys=("h1", "u1", "Fr1", "h2", "V_pa_history")) -> float:
    """The largest relative error over the given quantities (the Pareto ordinate)."""
    vals = [errors[k] for k in keys if k in errors and math.isfinite(errors[k])]
    return max(vals) if vals else math.nan


def observed_order(coarse: float, mid: float, fine: float) -> float:
    """p = log2(|q_coarse - q_mid| / |q_mid - q_fine|) for a grid ratio of 2."""
    d1, d2 = abs(coarse - mid), abs(mid - fine)
    if not (math.isfinite(d1) and math.isfinite(d2)) or d1 == 0.0 or d2 == 0.0:
        return math.nan
    return math.log2(d1 / d2)


def continuum_reference(results: dict[str, dict]) -> str | None:
    for dx in ("0.5", "1", "2", "4"):
        if f"continuum-dx{dx}-minmod-auto" in results:
            return f"continuum-dx{dx}-minmod-auto"
    return None


@dataclass(frozen=True)
class DemReference:
    """The DEM study's reference row and the sentence of the report that names it."""

    case_id: str | None
    """``PARTICLE_RESOLVED``, a whole-width case id (``coarse_dem_reference``) or None."""
    result: dict | None
    """The reference as a study result (a cached case, or the summary converted)."""
    source: str
    """Which reference the DEM errors are against and where it came from (for the report)."""

    @property
    def particle_resolved(self) -> bool:
        return self.case_id == PARTICLE_RESOLVED


def _shown(path: Path) -> str:
    """``path`` relative to the repository when it lies inside it, else absolute (a clone's
    parent directory is nothing the report can name)."""
    path = Path(path).resolve()
    if path.is_relative_to(ROOT):
        return str(path.relative_to(ROOT))
    return str(path)


def reference_from_summary(summary: dict, path: Path) -> dict:
    """The particle-resolved run's ``summary.json`` (``dem_reference.summarise``) as a study result.

    A summary without ``mean_field`` and ``frames`` (written before they were added) gives the
    mean of the frames' diagnostics and the V_pa history only; ``steady_from`` says which.
    Raises ValueError naming the file if it is not a reference summary or its run stopped before
    the end of the steady window."""
    try:
        frames = summary.get("frames") or [{"t": float(t), "V_pa": float(v)}
                                           for t, v in zip(summary["t"], summary["V_pa"], strict=True)]
        steady_from = "mean field" if summary.get("mean_field") else "frames"
        mean_field = summary.get("mean_field") or summary["steady"]
        cost = {key: float(summary[key]) for key in ("wall_s", "cpu_s")}
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"{path} is not a DEM reference summary (benchmarks/dem_reference.py): "
                         f"{err!r}") from err
    t_last = frames[-1]["t"] if frames else -math.inf
    if t_last < STEADY[1] - 1e-9:
        raise ValueError(f"{path}: the reference run reached only t = {t_last} s; the study needs its "
                         f"steady window {STEADY[0]}-{STEADY[1]} s")
    return {"case": PARTICLE_RESOLVED, "solver": "dem", "config": summary.get("config", {}),
            "describe": summary.get("describe", {}), "frames": frames, "mean_field": mean_field,
            "steady_from": steady_from, "simulated_s": float(summary.get("simulated_s", t_last)),
            "particle_steps": float(summary.get("particle_steps", math.nan)), "peak_rss_mb": math.nan,
            "finished_utc": summary.get("finished_utc", ""), "summary_path": str(path),
            "sessions": summary.get("sessions", []), **cost}


def coarse_dem_reference(dem_results: dict[str, dict]) -> str | None:
    """``COARSE_DEM_REFERENCE`` when cached, else the cached whole-width case with the smallest
    particle_scale (the baseline's other knobs and seed preferred), else None."""
    if COARSE_DEM_REFERENCE in dem_results:
        return COARSE_DEM_REFERENCE
    full = [(r["config"]["particle_scale"], case_id != "dem-full-baseline", case_id)
            for case_id, r in dem_results.items() if r["config"].get("fidelity") == "full"]
    return min(full)[2] if full else None


def dem_errors(result: dict, ref: DemReference) -> dict[str, float]:
    """Errors of a DEM case against the reference (empty for the reference itself or none)."""
    if ref.result is None or result["case"] == ref.case_id:
        return {}
    return errors_against(result, ref.result)


def scored_dem(dem: dict[str, dict], ref: DemReference, keys: tuple[str, ...],
               paper: bool = False) -> list[tuple[float, str, float]]:
    """(CPU s, case id, largest error over ``keys``) of every DEM case with a finite error
    against the reference (or the paper), the reference itself left out."""
    scored = []
    for case_id, r in dem.items():
        if case_id == ref.case_id and not paper:
            continue
        err = headline(paper_errors(r) if paper else dem_errors(r, ref), keys=keys)
        if math.isfinite(err):
            scored.append((r["cpu_s"], case_id, err))
    return scored


def cheapest_within(scored: list[tuple[float, str, float]], limit: float) -> tuple[float, str, float] | None:
    """The least-CPU entry of ``scored_dem`` whose error is within ``limit``, else None."""
    return min((entry for entry in scored if entry[2] <= limit), default=None)


def pareto_points(results: dict[str, dict]) -> list[tuple[str, float, float, float]]:
    """Continuum cases: (case, wall s, error against the finest run, error against the paper)."""
    ref_c = continuum_reference(results)
    points = []
    for case_id, r in results.items():
        if r["solver"] != "continuum":
            continue
        # twins of the reference at its resolution have no discretisation error estimate
        known = ref_c is not None and r["config"]["dx"] != results[ref_c]["config"]["dx"]
        own = headline(errors_against(r, results[ref_c])) if known else math.nan
        points.append((case_id, r["wall_s"], own, headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))))
    return points


def paper_scene_cases(all_results: dict[str, dict]) -> dict[str, dict]:
    """The single runs on the paper scene (not the 1D-reduction pair, not the side-by-side timings)."""
    return {k: v for k, v in all_results.items() if not k.startswith(("reduction-", "pair-"))}


def side_by_side(all_results: dict[str, dict], dx: str, limiter: str) -> float | None:
    """Speed-up of auto over full from the interleaved timings of one process (ratio of the
    fastest runs), or None when that pair was not timed."""
    r = all_results.get(f"pair-dx{dx}-{limiter}")
    return min(r["cpu_full"]) / min(r["cpu_auto"]) if r else None


def mean_frame(run, t0: float, t1: float) -> Observation:
    """Thickness and mass-weighted velocities averaged over the frames in [t0, t1] s.

    The DEM's 4 mm parcels on the 2 mm observation grid leave most cells empty or full in
    any one frame; like the paper's average of ten DEM solutions, a time average shows
    the mean flow. For a steady continuum run it changes nothing."""
    from solvers import Observation

    ks = np.nonzero((run.t >= t0 - 1e-9) & (run.t <= t1 + 1e-9))[0]
    h = m = n = surface = 0.0
    for k in ks:
        obs = run.frame(int(k))
        h, m, n = h + obs.h, m + obs.h * obs.u, n + obs.h * obs.v
        surface = None if obs.surface_height is None else surface + obs.surface_height
    h, m, n = h / len(ks), m / len(ks), n / len(ks)
    safe = np.where(h > 0.0, h, 1.0)
    return Observation(t=float(run.t[ks].mean()), h=h, u=np.where(h > 0.0, m / safe, 0.0),
                       v=np.where(h > 0.0, n / safe, 0.0), V_pa=float(run.V_pa[ks].mean()),
                       x=run.x, y=run.y, solid=run.solid, inlet=bool(run.inlet[ks[-1]]),
                       surface_height=None if surface is None else surface / len(ks))


def mean_field_diagnostics(run, scene, window: tuple[float, float] = STEADY) -> dict[str, float]:
    """Shock and vacuum diagnostics of the field averaged over ``window`` (s; default the
    study's 0.9-1.0 s; see ``mean_frame``)."""
    from solvers.diagnostics import flow_diagnostics

    f = mean_frame(run, *window)
    return flow_diagnostics(f.h, f.u, f.v, f.x, f.y, f.solid, scene, surface=f.surface_height)
