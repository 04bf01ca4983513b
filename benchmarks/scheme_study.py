"""The continuum's scheme axis of the speed-accuracy study: kp-rk2 against muscl-hancock.

The paper scene (``paper-2022``, 1.3 s: run-up, steady state, run-out), minmod, fidelity
auto, one numba thread, dx = 4, 2, 1, 0.5 mm for each scheme, every case in its own process
with the measurement of the speed-accuracy study (``speed_accuracy_cases.run_case``: diagnostics
every 0.01 s, the steady quantities averaged over 0.9-1.0 s, CPU and wall time of the
solve, cheap cases timed three times). Results are cached under
``benchmarks/results/scheme_study/``; the report replaces the section between its markers
in ``docs/speed-accuracy.md`` (nothing else there) and draws
``docs/figures/scheme_pareto.png``.

    python benchmarks/scheme_study.py                 # run missing cases, write the section
    python benchmarks/scheme_study.py --report-only
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import speed_accuracy_analysis as SAA
import speed_accuracy_cases as SAC
import speed_accuracy_report as SAR

RESULTS = SAC.ROOT / "benchmarks" / "results" / "scheme_study"
SCHEMES = ("kp-rk2", "muscl-hancock")
GRIDS_MM = (4.0, 2.0, 1.0, 0.5)
REFERENCES = ("kp-rk2-dx0.5", "kp-rk2-dx1")
"""The error reference: the finest kp-rk2 run that has finished."""
MARK_START, MARK_END = "<!-- scheme-axis:start -->", "<!-- scheme-axis:end -->"
COMPARED = ("h1", "u1", "Fr1", "h2", "ssd_over_d", "vacuum_length")
CASES = {f"{scheme}-dx{dx:g}": {"solver": "continuum", "config": {
    "dx": dx * 1e-3, "scheme": scheme, "limiter": "minmod", "fidelity": "auto", "threads": SAC.THREADS}}
    for dx in GRIDS_MM for scheme in SCHEMES}


def reference(results: dict[str, dict]) -> str | None:
    return next((c for c in REFERENCES if c in results), None)


def section(results: dict[str, dict]) -> list[str]:
    ref_id = reference(results)
    ref = results.get(ref_id)
    lines = [
        "## Scheme (continuum): kp-rk2 against muscl-hancock",
        "",
        "`python benchmarks/scheme_study.py`: the paper scene, 1.3 s, minmod, fidelity auto, one "
        "thread, each case in its own process (the measurement of the study above). Errors are "
        f"against `{ref_id}` (the finest kp-rk2 run): relative for h1, u1, Fr1, h2 and the vacuum "
        "length (steady means over 0.9-1.0 s), absolute for SSD/D, RMS over the mean for the V_pa "
        "history; 'vs kp-rk2' is the difference to kp-rk2 at the same dx. Load average (1 min) "
        "before / after each case is given: the machine was shared.",
        "",
        "| case | steps | CPU s | wall s | load | h1 mm | u1 m/s | Fr1 | h2 mm | SSD/D | vacuum mm "
        "| err h2 | err SSD/D | err vacuum | err V_pa(t) | vs kp-rk2: h2 | SSD/D | largest of h1, u1, Fr1, h2 |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for case_id, r in results.items():
        s = SAA.steady(r)
        err = SAA.errors_against(r, ref) if ref and case_id != ref_id else {}
        ssd_err = abs(s["ssd_over_d"] - SAA.steady(ref)["ssd_over_d"]) if err else math.nan
        twin = results.get(case_id.replace("muscl-hancock", "kp-rk2"))
        if twin is not None and twin is not r:
            t = SAA.steady(twin)
            vs = (SAA.rel_err(s["h2"], t["h2"]), abs(s["ssd_over_d"] - t["ssd_over_d"]),
                  max(SAA.rel_err(s[q], t[q]) for q in ("h1", "u1", "Fr1", "h2")))
        else:
            vs = (math.nan, math.nan, math.nan)
        load = f"{r['load_average_before'][0]:.1f} / {r['load_average_after'][0]:.1f}"
        lines.append(
            f"| {case_id} | {r['steps']} | {SAR._seconds(r['cpu_s'])} | {SAR._seconds(r['wall_s'])} | {load} "
            f"| {s['h1'] * 1e3:.2f} | {s['u1']:.3f} | {s['Fr1']:.2f} | {s['h2'] * 1e3:.1f} "
            f"| {s['ssd_over_d']:.3f} | {s['vacuum_length'] * 1e3:.1f} | {SAR._pct(err.get('h2', math.nan))} "
            f"| {SAR._fmt(ssd_err, 2)} | {SAR._pct(err.get('vacuum_length', math.nan))} "
            f"| {SAR._pct(err.get('V_pa_history', math.nan))} | {SAR._pct(vs[0])} | {SAR._fmt(vs[1], 2)} "
            f"| {SAR._pct(vs[2])} |")
    figure = pareto_plot(results)
    if figure:
        lines += ["", f"![scheme Pareto front](figures/{figure.name})"]
    return lines


def pareto_plot(results: dict[str, dict]) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref_id = reference(results)
    if ref_id is None:
        return None
    ref = results[ref_id]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for scheme, marker, colour in (("kp-rk2", "o", "tab:blue"), ("muscl-hancock", "s", "tab:green")):
        pts = [(r["cpu_s"], SAA.headline(SAA.errors_against(r, ref)), c) for c, r in results.items()
               if c.startswith(scheme) and c != ref_id]
        ax.plot([p[0] for p in pts], [max(p[1], 1e-4) for p in pts], marker=marker, color=colour,
                label=scheme)
        for cpu, e, name in pts:
            ax.annotate(name.split("-")[-1], (cpu, max(e, 1e-4)), fontsize=7, xytext=(3, 2),
                        textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("CPU time for 1.3 simulated s, one thread, s")
    ax.set_ylabel(f"largest rel. error (h1, u1, Fr1, h2, V_pa) vs {ref_id}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path = SAR.FIGURES / "scheme_pareto.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--timeout", type=float, default=1800.0, help="per case, s")
    parser.add_argument("--notes", default="", help="Markdown file appended to the section")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        SAC.CASES[args.case] = CASES[args.case]
        print(json.dumps(SAC.run_case(args.case)))
        return
    if not args.report_only:
        SAC.run_cases_in_processes(__file__, CASES, RESULTS, timeout_s=args.timeout)
    lines = section(SAC.load_cached(CASES, RESULTS))
    print("\n".join(lines))
    SAR.write_study_block(MARK_START, MARK_END, lines,
                         Path(args.notes).read_text() if args.notes else "")


if __name__ == "__main__":
    main()
