"""The speed-accuracy study's report (``benchmarks/speed_accuracy.py``): the tables and
Markdown of ``docs/speed-accuracy.md`` and its figures under ``docs/figures/``."""

from __future__ import annotations

import json
import math
import os
import platform
import re
from pathlib import Path

import dem_reference  # same directory
from speed_accuracy_analysis import (  # same directory
    DEM_ALL,
    DEM_TOLERANCE,
    PAPER,
    PARTICLE_RESOLVED,
    QUANTITIES,
    TABLE_II_KEYS,
    DemReference,
    _shown,
    cheapest_within,
    coarse_dem_reference,
    continuum_reference,
    dem_errors,
    errors_against,
    frame_times,
    frames_with_foot,
    headline,
    observed_order,
    paper_errors,
    paper_scene_cases,
    pareto_points,
    reference_from_summary,
    rel_err,
    scored_dem,
    side_by_side,
    steady,
    v_pa,
    v_pa_history_error,
)
from speed_accuracy_cases import (  # same directory
    CHEAP_DX,
    CHEAP_REPEATS,
    COARSE_DEM_REFERENCE,
    DEM_BASELINE,
    DEM_FINE,
    DEM_FINE_REPEATED,
    ORDER,
    PAIR_REPEATS,
    ROOT,
)

DOC = ROOT / "docs" / "speed-accuracy.md"
FIGURES = ROOT / "docs" / "figures"
DEM_REFERENCE_SUMMARY = dem_reference.PUBLISHED_SUMMARY
"""The particle-resolved run's summary as published in git by ``benchmarks/dem_reference.py
--publish`` (``--dem-reference PATH`` reads another)."""


def _fmt(x: float, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def _count(x: float) -> str:
    """A whole number, or '-' when unknown."""
    return f"{x:.0f}" if math.isfinite(x) else "-"


def _seconds(x: float) -> str:
    """A duration in s: two significant digits below 10 s, whole seconds above."""
    return f"{x:.2g}" if x < 10.0 else f"{x:.0f}"


def _pct(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{100 * x:.0f} %" if x >= 0.1 else f"{100 * x:.2g} %"


def _speed(result: dict) -> str:
    if result["solver"] == "continuum":
        return f"{result['cell_updates'] / result['wall_s'] / 1e6:.2f} M cell-updates/s"
    return f"{result['particle_steps'] / result['wall_s'] / 1e6:.2f} M particle-steps/s"


def continuum_section(results: dict[str, dict]) -> list[str]:
    cont = {k: v for k, v in results.items() if k.startswith("continuum")}
    if not cont:
        return ["No continuum case has finished yet."]
    ref_id = continuum_reference(results)
    ref = results[ref_id]
    lines = [
        f"Reference: `{ref_id}` (the finest run). Errors are relative: |q - q_ref| / |q_ref| for "
        "the steady quantities (mean over 0.9-1.0 s), RMS(V_pa - V_pa_ref) / mean(V_pa_ref) "
        "over the 131 frames of 0-1.3 s for the V_pa history. Cell updates count the cells "
        "actually computed (auto computes the half domain, skips dry cells and computes the "
        "uniform inflow on one row).", "",
        "| case | mode | wall s | CPU s | M cell-updates/s | peak RSS MB | h1 mm | u1 m/s | Fr1 | h2 mm "
        "| SSD/D | vacuum mm | err h1 | err u1 | err Fr1 | err h2 | err SSD | err vacuum | err V_pa(t) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for case_id, r in cont.items():
        s, e = steady(r), errors_against(r, ref)
        lines.append(
            f"| {case_id} | {r['describe']['mode']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
            f"{r['cell_updates'] / r['wall_s'] / 1e6:.2f} | {r['peak_rss_mb']:.0f} | "
            f"{s['h1'] * 1e3:.2f} | {s['u1']:.3f} | {s['Fr1']:.2f} | {s['h2'] * 1e3:.1f} | "
            f"{s['ssd_over_d']:.3f} | {s['vacuum_length'] * 1e3:.1f} | "
            + " | ".join("ref" if case_id == ref_id else _pct(e[q])
                         for q in (*QUANTITIES, "V_pa_history")) + " |")
    lines += ["", "### Observed order of convergence", "",
              "p = log2(|q(2 dx) - q(dx)| / |q(dx) - q(dx/2)|) from three grids (fidelity auto). "
              "A jump captured on a grid converges at first order at best; values far from "
              "1-2 or negative mean the differences are not yet in the asymptotic range "
              "(or are at the round-off of a diagnostic read on cell centres).", "",
              "| limiter | grids (mm) | " + " | ".join(QUANTITIES) + " |",
              "|---|---|" + "---:|" * len(QUANTITIES)]
    for limiter in ("minmod", "mc"):
        for grids in (("4", "2", "1"), ("2", "1", "0.5")):
            ids = [f"continuum-dx{g}-{limiter}-auto" for g in grids]
            if not all(i in results for i in ids):
                continue
            vals = [steady(results[i]) for i in ids]
            lines.append(f"| {limiter} | {', '.join(grids)} | " + " | ".join(
                _fmt(observed_order(*(v[q] for v in vals)), 2) for q in QUANTITIES) + " |")
    lines += ["", "h1, u1 and Fr1 are read at the foot of the jump, where the incoming flow is smooth and "
              "nearly grid-independent (their differences between grids are fractions of a percent, so "
              "their observed orders are noise); h2, the standoff distance and the vacuum length carry "
              "the grid error, each read to about one cell.", ""]
    lines += ["", "### Against the paper's Table II (continuum column)", "",
              "| case | h1 | u1 | Fr1 | h2 | SSD/D |", "|---|---:|---:|---:|---:|---:|"]
    for case_id, r in cont.items():
        e = paper_errors(r)
        lines.append(f"| {case_id} | " + " | ".join(_pct(e[q]) for q in TABLE_II_KEYS) + " |")
    return lines


def fidelity_section(results: dict[str, dict], all_results: dict[str, dict]) -> list[str]:
    lines = ["| dx mm | limiter | CPU s auto | CPU s full | speed-up (CPU) | speed-up (wall) "
             "| speed-up side by side (CPU) | cell updates auto / full | largest diagnostic difference | which |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    pairs = 0
    for dx in ("4", "2", "1", "0.5"):
        for limiter in ("minmod", "mc"):
            a, f = (results.get(f"continuum-dx{dx}-{limiter}-{fid}") for fid in ("auto", "full"))
            if not (a and f):
                continue
            pairs += 1
            diffs = errors_against(a, f)
            worst = max((k for k in diffs if math.isfinite(diffs[k])), key=lambda k: diffs[k])
            paired = side_by_side(all_results, dx, limiter)
            lines.append(f"| {dx} | {limiter} | {a['cpu_s']:.1f} | {f['cpu_s']:.1f} | "
                         f"{f['cpu_s'] / a['cpu_s']:.2f}x | {f['wall_s'] / a['wall_s']:.2f}x | "
                         f"{f'{paired:.2f}x' if paired else '-'} | "
                         f"{a['cell_updates'] / f['cell_updates']:.2f} | "
                         f"{_pct(diffs[worst])} | {worst if diffs[worst] > 0 else 'all identical'} |")
    return lines if pairs else ["No auto/full pair has finished yet."]


def _sessions_text(ref: dict) -> str:
    """``, run in N sessions on ... numba threads`` from the summary's sessions (or nothing)."""
    sessions = ref.get("sessions") or []
    if not sessions:
        return ""
    spans = ", ".join(f"to {s['t_reached']:.3g} s on {s['threads']} thread{'s' if s['threads'] != 1 else ''}"
                      for s in sessions if "t_reached" in s and s.get("threads"))
    return f", in {len(sessions)} session{'s' if len(sessions) > 1 else ''}" + (f" ({spans})" if spans else "")


def _reference_threads(ref: dict) -> str:
    """The numba thread counts of the reference's sessions, e.g. ``2`` or ``2 and 1``."""
    counts = list(dict.fromkeys(s["threads"] for s in ref.get("sessions") or [] if s.get("threads")))
    return " and ".join(str(c) for c in counts) or "?"


def select_dem_reference(dem_results: dict[str, dict], summary_path: Path = DEM_REFERENCE_SUMMARY
                         ) -> DemReference:
    """The particle-resolved run when its summary exists, else the study's coarse reference."""
    shown = _shown(summary_path)
    if summary_path.exists():
        ref = reference_from_summary(json.loads(summary_path.read_text()), summary_path)
        cfg = ref["config"]
        steady_how = ("the diagnostics of its 0.9-1.0 s mean field, as for every row" if ref["steady_from"] ==
                      "mean field" else "the mean of its frames' diagnostics over 0.9-1.0 s (the summary "
                      "predates the mean-field diagnostics; the other rows read their mean field)")
        return DemReference(PARTICLE_RESOLVED, ref, (
            f"**Reference: the particle-resolved run** (`{PARTICLE_RESOLVED}`, read from `{shown}`: "
            f"particle_scale {cfg.get('particle_scale', '?')}, stiffness_scale "
            f"{cfg.get('stiffness_scale', '?')}, dt_fraction {cfg.get('dt_fraction', '?')}, "
            f"fidelity {cfg.get('fidelity', '?')}, to "
            f"t = {ref['frames'][-1]['t']:.3g} s{_sessions_text(ref)}; steady values are {steady_how})."))
    coarse = coarse_dem_reference(dem_results)
    if coarse is not None:
        scale = dem_results[coarse]["config"]["particle_scale"]
        instead = "" if coarse == COARSE_DEM_REFERENCE else f" (`{COARSE_DEM_REFERENCE}` has not run)"
        return DemReference(coarse, dem_results[coarse], (
            f"**Reference: the coarse reference `{coarse}`** ({scale:g} mm parcels on the whole width, "
            f"the finest whole-width DEM of this study{instead}), **not the particle-resolved run**: its summary "
            f"`{shown}` does not exist yet. The particle-resolved run (`benchmarks/dem_reference.py`: "
            "`paper-2022`, particle_scale 1, whole width, stiffness_scale "
            f"{dem_reference.STIFFNESS_SCALE:g}, dt_fraction {dem_reference.DT_FRACTION:g}, to at least "
            "1.0 s, hours of CPU on this machine, resumable from its checkpoints) is pending; once it has "
            "published its summary (`--publish`), `python benchmarks/speed_accuracy.py --report-only` "
            "(`--dem-reference PATH` for a summary elsewhere) makes it the reference row of this section "
            "and of the DEM recommendation."))
    return DemReference(None, None, (
        f"**No DEM reference**: neither the particle-resolved run's summary `{shown}` nor a whole-width "
        "DEM case exists, so no DEM errors are given."))


def dem_section(dem: dict[str, dict], ref: DemReference) -> list[str]:
    if not dem:
        return ["## DEM", "", "No DEM case has finished yet."]
    rows = ({ref.case_id: ref.result} if ref.particle_resolved else {}) | dem
    lines = [
        "## DEM", "", ref.source, "",
        f"Baseline: {DEM_BASELINE} (the DEM defaults); particle_scale, stiffness_scale and dt_fraction "
        "are varied one at a time from it, on the whole width (`dem-full-*`, `fidelity=\"full\"`, what "
        "the default `\"auto\"` runs on this scene) and on the half domain (`dem-half-*`, "
        "`fidelity=\"half\"`, the lower half with a symmetry plane at y = 100 mm); the finer parcels "
        f"({', '.join(f'`dem-full-{name}`' for name in DEM_FINE)}) run on the whole width only, and "
        "a name with two knobs changes both. Steady quantities "
        "are the diagnostics of the field (h, h u, h v) averaged over the 11 frames of 0.9-1.0 s (the "
        "paper averaged 10 DEM solutions at 1.0 s); 'frames with a shock foot' says how often a single "
        "frame has one. h is the solid-equivalent depth (mass per area over rho_s), as in the continuum. "
        "Errors are |q - q_ref| / |q_ref| against the reference named above, RMS(V_pa - V_pa_ref) / "
        "mean(V_pa_ref) over the frames of 0-1.3 s that lie within the reference's run for the V_pa "
        "history; 'largest' is the largest of the "
        "seven. The paper columns compare h1, u1 and h2 with the paper's Table II DEM column on the "
        "mass-equivalent h, and h2 on the free-surface height (`surface_height`, the mean of the frames' "
        "diagnostics), the comparison `docs/validation.md` argues is like for like. Cost: CPU s of the "
        "process (one numba thread) for the 1.3 s run, construction and "
        "stepping, not the compile. The stiffness convergence study behind stiffness_scale = 0.1 and "
        "the coarse-graining measurement behind the default `cg_width` are in `docs/dem-reference.md`.", "",
        machine_line(dem), "",
        "| case | fidelity | frames with a shock foot | particles at 1 s | CPU s | CPU s per simulated s "
        "| wall s | M particle-steps per CPU s | peak RSS MB | h1 mm | u1 m/s | Fr1 | h2 mm | SSD/D "
        "| vacuum mm | err h1 | err u1 | err Fr1 | err h2 | err SSD | err vacuum | err V_pa(t) | largest "
        "| paper err h1 | paper err u1 | paper err h2 | h2 free surface mm | paper err h2 free surface |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:"
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    dem_col = PAPER["table_II"]["columns"].index("dem")
    for case_id, r in rows.items():
        s, e, p = steady(r), dem_errors(r, ref), paper_errors(r)
        n1 = next((f.get("n_particles", math.nan) for f in r["frames"] if abs(f["t"] - 1.0) < 1e-6), math.nan)
        errs = (["ref"] * (len(DEM_ALL) + 1) if case_id == ref.case_id
                else [_pct(e.get(q, math.nan)) for q in DEM_ALL] + [_pct(headline(e, keys=DEM_ALL))])
        lines.append(
            f"| {case_id} | {r['config'].get('fidelity', 'auto')} | {frames_with_foot(r)} | {_count(n1)} | "
            f"{r['cpu_s']:.0f} | {r['cpu_s'] / r['simulated_s']:.1f} | {r['wall_s']:.0f} | "
            f"{_fmt(r['particle_steps'] / r['cpu_s'] / 1e6)} | {_count(r['peak_rss_mb'])} | "
            f"{_fmt(s['h1'] * 1e3)} | {_fmt(s['u1'])} | {_fmt(s['Fr1'])} | {_fmt(s['h2'] * 1e3)} | "
            f"{_fmt(s['ssd_over_d'])} | {_fmt(s['vacuum_length'] * 1e3)} | " + " | ".join(errs)
            + f" | {_pct(p['h1'])} | {_pct(p['u1'])} | {_pct(p['h2'])} | {_fmt(s['h2_surface'] * 1e3)} | "
            f"{_pct(rel_err(s['h2_surface'], PAPER['table_II']['h2_mm'][dem_col] * 1e-3))} |")
    missing = [c for c in ORDER if c.startswith("dem-") and c not in dem]
    if missing:
        lines += ["", "Not in this report (not run): " + ", ".join(f"`{c}`" for c in missing) + "; "
                  "`python benchmarks/speed_accuracy.py --cases 'dem-*'` runs them and rewrites it."]
    reading = dem_reading(dem, ref)
    if reading:
        lines += ["", *reading]
    pareto, vpa = dem_pareto_plot(dem, ref), dem_v_pa_plot(dem, ref)
    if pareto:
        lines += ["", "### DEM cost against error", "", f"![DEM Pareto](figures/{pareto.name})", "",
                  "Left: the largest of the seven errors against the reference named above. Right: the "
                  "largest of h1, u1, Fr1 and h2 against the paper's Table II DEM column. A diagnostic "
                  "the case misses (no shock foot found) counts as a 100 % error."]
    if vpa:
        lines += ["", f"![DEM V_pa history](figures/{vpa.name})"]
    lines += ["", "### Recommendations (DEM)", "", *dem_recommendations(dem, ref), "",
              "### Headline figures (DEM)", "", *dem_headlines(dem, ref)]
    return lines


def dem_reading(dem: dict[str, dict], ref: DemReference) -> list[str]:
    """Computed remarks: the half domain against the whole width, the spread between seeds."""
    out = []
    full, half = dem.get("dem-full-baseline"), dem.get("dem-half-baseline")
    t2 = PAPER["table_II"]
    col = t2["columns"].index("dem")
    if full and half:
        d_half, d_full = steady(half), steady(full)
        out.append(
            f"Half domain against whole width at the baseline: {half['cpu_s'] / full['cpu_s']:.2f} of the CPU "
            f"time, V_pa(t) within {_pct(v_pa_history_error(half, full))}, h2 = {d_half['h2'] * 1e3:.1f} mm "
            f"and h1 = {d_half['h1'] * 1e3:.1f} mm against {d_full['h2'] * 1e3:.1f} and "
            f"{d_full['h1'] * 1e3:.1f} mm (paper DEM {t2['h2_mm'][col]:g} and {t2['h1_mm'][col]:g} mm). The "
            "half domain's symmetry plane is made of mirror-image parcels (`solvers/dem/mirror.py`): the "
            "exact mirror symmetry. A parcel cannot come closer to the plane than its radius without "
            "overlapping its own image, so the centre-line layer, on which the shock in front of the "
            "cylinder is read, still differs from the whole width's, where parcels cross the line "
            "(docs/dem-reference.md, `benchmarks/dem_symmetry.py`); its errors against the whole-width "
            "reference include that.")
    ladder = [dem[k] for k in dem if k == "dem-full-baseline" or re.fullmatch(r"dem-full-particle_scale-[\d.]+", k)]
    ladder.sort(key=lambda r: -r["config"]["particle_scale"])
    if ref.particle_resolved:
        ladder.append(ref.result)
    if len(ladder) >= 3:
        scales = " -> ".join(f"{r['config']['particle_scale']:g}" for r in ladder)
        moves = "; ".join(f"{q} " + " -> ".join(_fmt(steady(r)[q] * scale) for r in ladder) + unit
                          for q, scale, unit in (("h1", 1e3, " mm"), ("h2", 1e3, " mm"), ("u1", 1.0, " m/s"),
                                                 ("ssd_over_d", 1.0, "")))
        out += ["" if out else None, f"Under refinement on the whole width (particle_scale {scales}): {moves}."
                + ("" if ref.particle_resolved else " The steady values still move between the two finest "
                   "settings, so if the trend goes on to 1 mm the errors against the coarse reference "
                   "understate those against the particle-resolved run.")]
        out = [line for line in out if line is not None]
    for case_id, what in (("dem-full-baseline", "the whole-width baseline"),
                          (f"dem-full-{DEM_FINE_REPEATED}", f"`dem-full-{DEM_FINE_REPEATED}`")):
        seeds = [r for k, r in dem.items() if k == case_id or re.fullmatch(rf"{re.escape(case_id)}-seed\d+", k)]
        if len(seeds) < 2:
            continue
        spread = {q: max(rel_err(steady(a)[q], steady(b)[q]) for a in seeds for b in seeds if a is not b)
                  for q in QUANTITIES}
        spread["V_pa_history"] = max(v_pa_history_error(a, b) for a in seeds for b in seeds if a is not b)
        errs = [headline(dem_errors(r, ref), keys=DEM_ALL) for r in seeds] if ref.result is not None else []
        out.append("")
        out.append(
            f"Run-to-run spread: {what} with {len(seeds)} inlet seeds differs between "
            "seeds by up to " + ", ".join(f"{_pct(v)} in {q}" for q, v in spread.items()) + " (largest "
            "pairwise relative difference)"
            + (f"; its largest errors against the reference are {', '.join(_pct(e) for e in errs)}" if errs else "")
            + (": a reduced setting's error of that size against the reference is within the seed noise, not "
               "a measured effect of its knob." if case_id == "dem-full-baseline" else "."))
    return out


def cheapest_dem(dem: dict[str, dict], ref: DemReference, limit: float, keys: tuple[str, ...],
                 paper: bool = False) -> str:
    """The cheapest DEM case (CPU s) whose largest error over ``keys`` is within ``limit``."""
    if not paper and ref.result is None:
        return "no reference"
    scored = scored_dem(dem, ref, keys, paper)
    if not scored:
        return "none measured"
    best = cheapest_within(scored, limit)
    if best:
        cpu, case_id, err = best
        return f"`{case_id}` ({_seconds(cpu)} s CPU, largest error {_pct(err)})"
    err, case_id, cpu = min((s[2], s[1], s[0]) for s in scored)
    return f"none measured within it (closest: `{case_id}`, {_pct(err)}, {_seconds(cpu)} s CPU)"


def _reference_label(ref: DemReference) -> str:
    if ref.case_id is None:
        return "no reference"
    if ref.particle_resolved:
        return f"the particle-resolved run `{PARTICLE_RESOLVED}`"
    return f"the coarse reference `{ref.case_id}` (particle-resolved run pending)"


def dem_recommendations(dem: dict[str, dict], ref: DemReference) -> list[str]:
    """The cheapest DEM setting within each tolerance, computed from the rows above."""
    label = _reference_label(ref)
    missing = [] if ref.result is None else [q for q in QUANTITIES if not math.isfinite(steady(ref.result)[q])]
    note = f" ({', '.join(missing)} not found in the reference, so not bounded)" if missing else ""
    tol = f"{100 * DEM_TOLERANCE:.0f} %"
    return [
        "| question | tolerance (largest relative error) | reference | use |", "|---|---|---|---|",
        f"| DEM within {tol} of the reference | {tol} (h1, u1, Fr1, h2, SSD/D, vacuum, V_pa history){note} "
        f"| {label} | {cheapest_dem(dem, ref, DEM_TOLERANCE, DEM_ALL)} |",
        f"| DEM shock only | {tol} (h1, u1, Fr1, h2) | {label} | "
        f"{cheapest_dem(dem, ref, DEM_TOLERANCE, ('h1', 'u1', 'Fr1', 'h2'))} |",
        f"| DEM next to the paper's DEM column | 25 % (h1, u1, Fr1, h2 on the mass-equivalent h) | paper Table II | "
        f"{cheapest_dem(dem, ref, 0.25, ('h1', 'u1', 'Fr1', 'h2'), paper=True)} |",
        "", "'Use' is the case with the least CPU time among those within the tolerance; cases and the "
        "reference are the rows of the table above.",
    ]


def dem_headlines(dem: dict[str, dict], ref: DemReference) -> list[str]:
    out = []
    for case_id, what in (("dem-full-baseline", "DEM defaults on this scene (whole width, 4 mm parcels, E / 10)"),
                          ("dem-half-baseline", "DEM half domain (4 mm parcels, E / 10)")):
        r = dem.get(case_id)
        if r is None:
            continue
        own = (f"largest error {_pct(headline(dem_errors(r, ref), keys=DEM_ALL))} against "
               f"{_reference_label(ref)}" if case_id != ref.case_id else "the study's coarse reference")
        paper = headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))
        out.append(f"- {what}: {r['cpu_s'] / r['simulated_s']:.0f} s CPU per simulated s; {own}, "
                   f"{_pct(paper)} against the paper's DEM column (h1, u1, Fr1, h2 on the mass-equivalent h).")
    if ref.particle_resolved:
        r = ref.result
        out.append(f"- The particle-resolved reference: {r['cpu_s'] / 3600:.1f} h CPU ({r['wall_s'] / 3600:.1f} h "
                   f"wall) for {r['simulated_s']:.2f} simulated s.")
        best = cheapest_within(scored_dem(dem, ref, DEM_ALL), DEM_TOLERANCE)
        if best:
            cpu, case_id, err = best
            per_s, ref_per_s = cpu / dem[case_id]["simulated_s"], r["cpu_s"] / r["simulated_s"]
            out.append(f"- The cheapest setting within {100 * DEM_TOLERANCE:.0f} % of it, `{case_id}`: "
                       f"{per_s:.0f} s CPU per simulated s on one thread against the reference's "
                       f"{ref_per_s:.0f} on {_reference_threads(r)} threads ({ref_per_s / per_s:.1f}x less "
                       f"CPU, {r['particle_steps'] / dem[case_id]['particle_steps']:.1f}x fewer particle-steps); "
                       f"largest error {_pct(err)}.")
    return out or ["No DEM case has finished yet."]


def dem_pareto_plot(dem: dict[str, dict], ref: DemReference) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = [(k, r["config"].get("fidelity", "auto"), r["cpu_s"], headline(dem_errors(r, ref), keys=DEM_ALL),
               headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))) for k, r in dem.items()]
    if not points:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, col, title in ((axes[0], 3, f"against {_reference_label(ref).replace('`', '')}"),
                           (axes[1], 4, "against the paper's Table II DEM column")):
        for fidelity, marker, colour in (("full", "s", "tab:red"), ("half", "^", "tab:orange")):
            pts = [p for p in points if p[1] == fidelity and math.isfinite(p[col])]
            if not pts:
                continue
            ax.scatter([p[2] for p in pts], [max(p[col], 1e-3) for p in pts], marker=marker, color=colour,
                       label=f"fidelity {fidelity}")
            for p in pts:
                ax.annotate(p[0].replace(f"dem-{fidelity}-", ""), (p[2], max(p[col], 1e-3)), fontsize=6,
                            xytext=(3, 2), textcoords="offset points")
        ax.axhline(DEM_TOLERANCE if col == 3 else 0.25, color="k", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU s for 1.3 simulated s (one thread, shared 2-core machine)")
        ax.set_ylabel("largest relative error" + (" (7 diagnostics)" if col == 3 else " of h1, u1, Fr1, h2"))
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / "speed_accuracy_dem_pareto.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def dem_v_pa_plot(dem: dict[str, dict], ref: DemReference) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = {k: r for k, r in dem.items() if k in ("dem-full-baseline", "dem-half-baseline",
                                                     "dem-full-particle_scale-6", "dem-full-particle_scale-3",
                                                     COARSE_DEM_REFERENCE)}
    if ref.particle_resolved:
        chosen[ref.case_id] = ref.result
    if not chosen:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for case_id, r in chosen.items():
        ax.plot(frame_times(r), v_pa(r), label=case_id + (" (reference)" if case_id == ref.case_id else ""),
                lw=1.8 if case_id == ref.case_id else 1.1, ls="-" if "half" not in case_id else "--")
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("t, s")
    ax.set_ylabel("V_pa, m/s")
    ax.set_title("DEM: mean particle speed in the domain", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / "speed_accuracy_dem_v_pa.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def pareto_plot(results: dict[str, dict]) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = pareto_points(results)
    if not points:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, col, title in ((axes[0], 2, "against the finest continuum run"),
                           (axes[1], 3, "against the paper's Table II continuum column")):
        pts = [p for p in points if math.isfinite(p[col])]
        ax.scatter([p[1] for p in pts], [max(p[col], 1e-4) for p in pts], marker="o", color="tab:blue",
                   label="continuum")
        for p in pts:
            ax.annotate(p[0].replace("continuum-", ""), (p[1], max(p[col], 1e-4)), fontsize=6,
                        xytext=(3, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time for 1.3 simulated s (shared 2-core machine), s")
        ax.set_ylabel("largest relative error of h1, u1, Fr1, h2" + (", V_pa(t)" if col == 2 else ""))
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / "speed_accuracy_pareto.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def v_pa_plot(results: dict[str, dict]) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = [k for k in results if k.endswith("-minmod-auto")]
    if not chosen:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for case_id in chosen:
        r = results[case_id]
        ax.plot(frame_times(r), v_pa(r), label=case_id, lw=1.2)
    ax.axvline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("t, s")
    ax.set_ylabel("V_pa, m/s")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = FIGURES / "speed_accuracy_v_pa.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def recommendations(results: dict[str, dict]) -> list[str]:
    """Pick, per question, the cheapest measured continuum case within the stated error."""
    ref_id = continuum_reference(results)
    shock = ("h1", "u1", "Fr1", "h2")
    everything = (*QUANTITIES, "V_pa_history")

    def cheapest(limit: float, keys: tuple[str, ...], paper: bool) -> str:
        ok = []
        for case_id, r in results.items():
            if r["solver"] != "continuum":
                continue
            if paper:
                err = headline(paper_errors(r), keys=keys)
            elif ref_id is None or r["config"]["dx"] == results[ref_id]["config"]["dx"]:
                continue  # a twin of the reference at its resolution says nothing about its error
            else:
                err = headline(errors_against(r, results[ref_id]), keys=keys)
            if math.isfinite(err) and err <= limit:
                ok.append((r["wall_s"], case_id, err))
        if not ok:
            return "none measured within it"
        wall, case_id, err = min(ok)
        return f"`{case_id}` ({_seconds(wall)} s wall, error {_pct(err)})"

    return [
        "| question | tolerance (largest relative error) | use |", "|---|---|---|",
        f"| shock height, speed and Froude number, quick look | 5 % of the finest continuum (h1, u1, Fr1, h2) "
        f"| {cheapest(0.05, shock, False)} |",
        f"| shock, standoff, vacuum and V_pa history | 15 % of the finest continuum (all) "
        f"| {cheapest(0.15, everything, False)} |",
        f"| the same, converged | 1 % of the finest continuum (all) "
        f"| {cheapest(0.01, everything, False)} |",
        f"| continuum next to the paper's continuum column | 10 % (h1, u1, Fr1, h2) "
        f"| {cheapest(0.10, shock, True)} |",
        "", "The DEM's recommendations are in the DEM section.",
    ]


def headlines(results: dict[str, dict], all_results: dict[str, dict]) -> list[str]:
    """The closing note of the continuum: cost and error per grid, the fidelity verdict."""
    out = []
    ref_c = continuum_reference(results)
    for dx in ("4", "2", "1", "0.5"):
        r = results.get(f"continuum-dx{dx}-minmod-auto")
        if r is None:
            continue
        own = headline(errors_against(r, results[ref_c])) if ref_c and ref_c != r["case"] else math.nan
        paper = headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))
        out.append(f"- Continuum dx = {dx} mm (minmod, auto): {_seconds(r['wall_s'])} s wall / "
                   f"{_seconds(r['cpu_s'])} s CPU "
                   "for the 1.3 s paper run; "
                   + (f"largest error {_pct(own)} against `{ref_c}`" if ref_c != r["case"] else "the study's reference")
                   + f", {_pct(paper)} against the paper's continuum column.")
    missing = [c for c in ORDER if c.startswith("continuum") and c not in results]
    if missing:
        out.append(f"- Not run yet: {', '.join(f'`{c}`' for c in missing)} (a 0.5 mm run costs about 8x "
                   "the 1 mm one); `python benchmarks/speed_accuracy.py` adds them to this report.")
    pairs = []
    for dx in ("4", "2", "1", "0.5"):
        for limiter in ("minmod", "mc"):
            a, f = (results.get(f"continuum-dx{dx}-{limiter}-{fid}") for fid in ("auto", "full"))
            if a and f:
                diffs = [v for v in errors_against(a, f).values() if math.isfinite(v)]
                speedup = side_by_side(all_results, dx, limiter) or f["cpu_s"] / a["cpu_s"]
                pairs.append((dx, limiter, speedup, max(diffs)))
    if pairs:
        speedups = [p[2] for p in pairs]
        worst = max(p[3] for p in pairs)
        failing = [name for name, bad in (("speed-up >= 2x", min(speedups) < 2.0),
                                          ("difference <= 1 %", worst > 0.01)) if bad]
        verdict = "met" if not failing else "not met on every pair: " + ", ".join(failing)
        out.append(f"- Fidelity auto against full: {min(speedups):.2f}x to {max(speedups):.2f}x faster in CPU "
                   f"time (side by side where timed, else the single runs) over {len(pairs)} pairs, "
                   f"largest diagnostic difference {_pct(worst)}; the issue's "
                   f"targets (>= 2x, <= 1 %): {verdict}.")
    return out or ["No continuum case has finished yet."]


def machine_description() -> str:
    """CPU model, core count, Python and numba versions of this machine."""
    import numba

    cpu = platform.processor() or "cpu"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{platform.machine()} {cpu}, {os.cpu_count()} logical cores, CPython {platform.python_version()}, "
            f"numba {numba.__version__}")


def machine_line(results: dict[str, dict]) -> str:
    loads = [r["load_average_before"][0] for r in results.values()] + [
        r["load_average_after"][0] for r in results.values()]
    dates = sorted(r["finished_utc"] for r in results.values())
    return (f"Measured on {machine_description()}, between {dates[0]} and "
            f"{dates[-1]} UTC. **The machine was shared** (cases ran one or two at a time, niced, "
            f"beside other work): the 1-minute load average ranged from {min(loads):.1f} to {max(loads):.1f} "
            "on 2 cores, so wall times are inflated and noisy (CPU time is the process's own, all "
            "threads, and still rises when the other hardware thread of the core is busy); compare "
            "cases with each other rather than with another machine. Solver commits (git HEAD when "
            "each case ran; the solvers keep getting faster, so rerun a case after deleting its JSON "
            "to time the current code): " + commits_line(results) + ".")


def commits_line(results: dict[str, dict]) -> str:
    by_commit: dict[str, list[str]] = {}
    for case_id, r in results.items():
        by_commit.setdefault(r.get("commit", "not recorded"), []).append(case_id)
    return "; ".join(f"`{c}`: {len(ids)} case{'s' if len(ids) > 1 else ''}" for c, ids in by_commit.items())


def reduction_section(reductions: dict[str, dict]) -> list[str]:
    auto, full = reductions.get("reduction-1d-auto"), reductions.get("reduction-1d-full")
    if not (auto and full):
        return ["Not run yet."]
    worst = max((v for v in errors_against(auto, full).values() if math.isfinite(v)), default=0.0)
    return [
        "`paper-2022-no-obstacle` (the paper chute without the cylinder, full-width inlet), dx = 2 mm, "
        "minmod, 1.3 s: `auto` solves one row (the paper's 1D solution, Eq. 14), `full` the whole grid.", "",
        "| fidelity | mode | CPU s | wall s | cell updates |", "|---|---|---:|---:|---:|",
        *(f"| {r['config']['fidelity']} | {r['describe']['mode']} | {r['cpu_s']:.2f} | {r['wall_s']:.2f} | "
          f"{r['cell_updates']:.3g} |" for r in (auto, full)), "",
        f"Speed-up {full['cpu_s'] / auto['cpu_s']:.0f}x in CPU time; the largest difference in V_pa(t) "
        f"and the diagnostics is {_pct(worst)}.",
    ]


def _marked(name: str, lines: list[str]) -> list[str]:
    return [f"<!-- speed-accuracy:{name}:start -->", *lines, f"<!-- speed-accuracy:{name}:end -->"]


def kept_block(text: str, start: str, end: str) -> list[str] | None:
    """The lines of ``text`` from the marker ``start`` to ``end`` (both kept), or None."""
    if start not in text or end not in text.split(start, 1)[1]:
        return None
    return (start + text.split(start, 1)[1].split(end, 1)[0] + end).split("\n")


def write_study_block(start: str, end: str, lines: list[str], extra: str) -> None:
    """Write another study's block (``lines``, then the hand-written ``extra`` Markdown if
    any) between the markers ``start`` and ``end`` of the report, replacing the block there
    or, the first time, putting it before the continuum summary."""
    text = DOC.read_text()
    block = "\n".join([start, *lines, *(["", extra.strip()] if extra.strip() else []), end])
    if start in text:
        head, rest = text.split(start, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.replace("\n## Pareto front", f"\n{block}\n\n## Pareto front", 1)
    DOC.write_text(text)


def other_studies(text: str) -> list[str]:
    """Names of the marked blocks other scripts write into the report (``<!-- NAME:start -->``,
    e.g. ``scheme-axis`` from ``scheme_study.py``), in document order."""
    return [name for name in re.findall(r"<!-- ([\w-]+):start -->", text)
            if f"<!-- {name}:end -->" in text]


def write_report(all_results: dict[str, dict], dem_summary: Path = DEM_REFERENCE_SUMMARY) -> None:
    """Write docs/speed-accuracy.md from the cached cases.

    Each solver's sections are marked in the document; a solver with no case in the cache (a
    fresh checkout runs ``--cases 'dem-*'`` only) keeps its sections from the existing document,
    and the blocks of other studies (``scheme_study.py``, ``obstacle_convergence.py``) are kept as
    they are, in their order, before the continuum summary."""
    previous = DOC.read_text() if DOC.exists() else ""
    results = paper_scene_cases(all_results)
    reductions = {k: v for k, v in all_results.items() if k not in results}
    continuum = {k: v for k, v in all_results.items() if v["solver"] == "continuum"}
    dem = {k: v for k, v in results.items() if v["solver"] == "dem"}
    ref = select_dem_reference(dem, dem_summary)

    def section(name: str, has_cases: bool, make) -> list[str]:
        if has_cases:
            return _marked(name, make())
        kept = kept_block(previous, f"<!-- speed-accuracy:{name}:start -->", f"<!-- speed-accuracy:{name}:end -->")
        if kept is not None:
            print(f"no {name} case cached: kept the {name} sections of {DOC.relative_to(ROOT)}")
            return kept
        return _marked(name, [f"No {name} case has run yet."])

    def continuum_lines() -> list[str]:
        return [
            machine_line(continuum), "",
            "## Continuum", "", *continuum_section(results), "",
            "## Fidelity auto against full (continuum, paper scene)", "",
            "`fidelity=\"auto\"` (the default) computes the half domain of this mirror-symmetric "
            "scene, skips the cells further than four cells from material at least h_dry thick and "
            "computes the columns where every row holds the same inflow on one row (copied to the "
            "others); `full` computes every cell of the whole width. The issue asks for at most 1 % difference "
            "in the diagnostics and at least 2x speed-up; the speed-up is judged on CPU (process) time, "
            "which other processes on the shared machine disturb far less than wall time. With cut cells "
            "(the default obstacles) the whole width's wake breaks the mirror symmetry from round-off, "
            "which the half domain cannot, so the vacuum length read in the wake differs "
            "(docs/continuum.md, reductions).", "",
            *fidelity_section(results, all_results), "",
            f"'Side by side': auto and full alternately in one process, {PAIR_REPEATS} times each, stepping frame "
            "by frame as the study does (ratio of the fastest runs); the single runs of the other columns "
            "ran in separate processes, minutes apart, where the host's own load varies by 10-20 %.", "",
            "### The 1D reduction", "", *reduction_section(reductions)]

    def continuum_summary_lines() -> list[str]:
        lines = ["## Pareto front", ""]
        pareto, vpa = pareto_plot(results), v_pa_plot(results)
        if pareto:
            lines += [f"![Pareto](figures/{pareto.name})", "",
                      "Left: error against the finest continuum run. Right: against the paper's Table II "
                      "continuum column. A diagnostic the case misses (no shock foot found) counts as a "
                      "100 % error. The DEM's cost against its error is in the DEM section.", ""]
        if vpa:
            lines += [f"![V_pa history](figures/{vpa.name})", ""]
        return [*lines, "## Recommendations", "", *recommendations(results), "",
                "## Headline figures", "", *headlines(results, all_results)]

    lines = [
        "# granflow: speed against accuracy", "",
        "Generated by `python benchmarks/speed_accuracy.py` (resumable; raw results in the "
        "git-ignored `benchmarks/results/speed_accuracy/`). Every case but the 1D-reduction pair is "
        "the `paper-2022` preset run for 1.3 simulated s (inlet off at 1.0 s); wall and CPU time cover the "
        "solver's construction and stepping, not the diagnostics or the numba compile; continuum cases "
        f"with dx >= {CHEAP_DX * 1e3:g} mm are timed {CHEAP_REPEATS} times and report the fastest run. "
        "The continuum and the DEM sections are written from the cases in the cache; a solver without "
        "cached cases keeps its sections from the previous report (their measurement line says when).", "",
        *section("continuum", bool(continuum), continuum_lines), "",
        *section("dem", bool(dem), lambda: dem_section(dem, ref)), "",
    ]
    for name in other_studies(previous):
        lines += [*kept_block(previous, f"<!-- {name}:start -->", f"<!-- {name}:end -->"), ""]
    lines += section("continuum-summary", bool(continuum), continuum_summary_lines)
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC.relative_to(ROOT)}; DEM reference: {ref.case_id or 'none'}")


def print_table(results: dict[str, dict], ref: DemReference) -> None:
    for case_id, wall, own, paper in pareto_points(results):
        print(f"{case_id:36s} {wall:9.1f} s wall  err(own ref) {_pct(own):>8s}  err(paper) {_pct(paper):>8s}")
    for case_id, r in results.items():
        if r["solver"] == "dem":
            own = headline(dem_errors(r, ref), keys=DEM_ALL)
            paper = headline(paper_errors(r), keys=("h1", "u1", "Fr1", "h2"))
            print(f"{case_id:36s} {r['cpu_s']:9.1f} s CPU   err({ref.case_id}) {_pct(own):>8s}  "
                  f"err(paper) {_pct(paper):>8s}")
