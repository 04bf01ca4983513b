"""Speed against accuracy of both granflow solvers on the paper scene (``paper-2022``).

Every case runs the paper's 1.3 s (run-up, steady state, inlet off at 1.0 s, run-out)
in its own process (clean peak memory, kernels compiled by a warm-up run first) and
caches its result as JSON under ``benchmarks/results/speed_accuracy/``, so an
interrupted study resumes where it stopped. The report, ``docs/speed-accuracy.md``,
and its figures under ``docs/figures/`` are written from whatever is cached.

    python benchmarks/speed_accuracy.py                      # run missing cases, write the report
    python benchmarks/speed_accuracy.py --cases 'continuum-*' # only the matching cases
    python benchmarks/speed_accuracy.py --report-only        # rewrite the report from the cache

Continuum: dx in {4, 2, 1, 0.5} mm x limiter {minmod, mc} x fidelity {auto, full},
all on one numba thread (see ``THREADS``). DEM: particle_scale, stiffness_scale and
dt_fraction varied one at a time from the DEM defaults, on the whole width (what the default
fidelity="auto" runs on this scene) and on the half domain, and the whole-width baseline with
two more inlet seeds. The 1D reduction: ``paper-2022-no-obstacle`` at dx = 2 mm with fidelity
auto (one row) and full.

The DEM reference row is the particle-resolved run's summary (``benchmarks/dem_reference.py
--publish`` writes ``docs/dem-reference-summary.json``; ``--dem-reference PATH``) when it exists, else
the finest DEM case here (``COARSE_DEM_REFERENCE``); the report says which.

The steady diagnostics (h1, u1, Fr1, h2, SSD/D, vacuum length) are the mean over the
frames in [0.9, 1.0] s (every 0.01 s; the DEM is noisy, the continuum steady); the
V_pa history is compared frame by frame over the whole 1.3 s.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from speed_accuracy_analysis import (  # same directory
    _shown,
    paper_scene_cases,
)
from speed_accuracy_cases import (  # same directory
    COARSE_DEM_REFERENCE,
    ORDER,
    load_results,
    run_case,
    run_missing,
)
from speed_accuracy_report import (  # same directory
    DEM_REFERENCE_SUMMARY,
    print_table,
    select_dem_reference,
    write_report,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="*", help="glob of case ids to run (default all)")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the report")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds allowed per case")
    parser.add_argument("--list", action="store_true", help="list the case ids and exit")
    parser.add_argument("--dem-reference", type=Path, default=DEM_REFERENCE_SUMMARY, metavar="PATH",
                        help="the particle-resolved run's summary.json (benchmarks/dem_reference.py); "
                             f"default {_shown(DEM_REFERENCE_SUMMARY)}; absent: the coarse reference "
                             f"{COARSE_DEM_REFERENCE}, said so in the report")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(args.case)))
        return
    if args.list:
        print("\n".join(ORDER))
        return
    if not args.report_only:
        run_missing(args.cases, args.timeout)
    results = load_results()
    scene_cases = paper_scene_cases(results)
    print_table(scene_cases, select_dem_reference(
        {k: v for k, v in scene_cases.items() if v["solver"] == "dem"}, args.dem_reference))
    write_report(results, args.dem_reference)


if __name__ == "__main__":
    main()
