"""The DEM reference of the speed-accuracy study (benchmarks/speed_accuracy.py and its
cases, analysis and report modules).

The study takes its DEM reference row from the particle-resolved run's summary
(benchmarks/dem_reference.py) when it exists and otherwise from its own coarse reference,
naming the one it used; these tests run the selection and the report on fake results.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import speed_accuracy_analysis as sa_analysis  # noqa: E402
import speed_accuracy_cases as sa_cases  # noqa: E402
import speed_accuracy_report as sa_report  # noqa: E402

STEADY_VALUES = {"h1": 0.020, "u1": 1.0, "Fr1": 2.5, "h2": 0.060, "ssd_over_d": 0.4,
                 "vacuum_length": 0.030, "h2_theory": 0.065}


def v_pa_history(t: np.ndarray) -> np.ndarray:
    """A run-up to 1.3 m/s, a plateau and a run-out after the inlet stops at 1.0 s."""
    return np.where(t < 1.0, 1.3 * np.minimum(t / 0.3, 1.0), 1.3 * np.exp(-(t - 1.0) / 0.1))


def fake_case(case_id: str, cpu_s: float, scale: float = 1.0, fidelity: str = "full") -> dict:
    """A DEM case in the study's result format whose steady values and V_pa are ``scale`` x the base."""
    t = np.round(np.arange(1, 131) * sa_cases.FRAME, 6)
    frames = [{"t": float(tk), "V_pa": float(scale * v), "h1": 0.02, "n_particles": 1000.0,
               "n_simulated": 1000.0, "mass_balance": 0.0, "mass_in": 1.0}
              for tk, v in zip(t, v_pa_history(t), strict=True)]
    return {"case": case_id, "solver": "dem", "config": {**sa_cases.DEM_BASELINE, "fidelity": fidelity},
            "wall_s": 2 * cpu_s, "cpu_s": cpu_s, "simulated_s": sa_cases.T_END, "peak_rss_mb": 100.0,
            "particle_steps": 1e8, "frames": frames,
            "mean_field": {k: scale * v for k, v in STEADY_VALUES.items()},
            "load_average_before": [2.0, 2.0, 2.0], "load_average_after": [3.0, 3.0, 3.0],
            "finished_utc": "2026-12-16T18:00:00+00:00", "commit": "abc1234"}


def fake_summary(scale: float = 1.0, t_end: float = 1.3) -> dict:
    """A summary.json as ``dem_reference.summarise`` writes it (frames from t = 0, every 0.01 s)."""
    t = np.round(np.arange(0, round(t_end / sa_cases.FRAME) + 1) * sa_cases.FRAME, 6)
    frames = [{"t": float(tk), "V_pa": float(scale * v), "h1": 0.02, "n_particles": 460000.0}
              for tk, v in zip(t, v_pa_history(t), strict=True)]
    return {"summary_version": 2, "solver": "dem", "t": t.tolist(),
            "V_pa": [f["V_pa"] for f in frames], "steady_window_s": [0.9, 1.0],
            "steady": {k: scale * v for k, v in STEADY_VALUES.items()},
            "mean_field": {k: scale * v for k, v in STEADY_VALUES.items()}, "frames": frames,
            "simulated_s": t_end, "particle_steps": 5e11,
            "config": {"particle_scale": 1.0, "stiffness_scale": 0.1, "fidelity": "full"},
            "describe": {}, "wall_s": 36000.0, "cpu_s": 70000.0, "sessions": []}


def v_pa_error(scale: float, ref_scale: float) -> float:
    """RMS(V_pa - V_pa_ref) / mean(V_pa_ref) of two scaled copies of the history, over 0.01-1.3 s."""
    v = v_pa_history(np.arange(1, 131) * sa_cases.FRAME)
    return abs(scale - ref_scale) * float(np.sqrt(np.mean(v ** 2))) / (ref_scale * float(np.mean(v)))


@pytest.fixture
def cases() -> dict[str, dict]:
    """The coarse reference and two reduced settings: one 10 % off (cheap), one 30 % off (cheaper)."""
    return {sa_cases.COARSE_DEM_REFERENCE: fake_case(sa_cases.COARSE_DEM_REFERENCE, 300.0),
            "dem-full-baseline": fake_case("dem-full-baseline", 90.0, scale=1.1),
            "dem-full-particle_scale-6": fake_case("dem-full-particle_scale-6", 15.0, scale=1.3),
            "dem-half-baseline": fake_case("dem-half-baseline", 45.0, scale=0.8, fidelity="half")}


def test_a_summary_json_is_the_reference_and_is_named(tmp_path, cases):
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(fake_summary(scale=1.1)))
    ref = sa_report.select_dem_reference(cases, path)
    assert ref.case_id == sa_analysis.PARTICLE_RESOLVED and ref.particle_resolved
    assert "particle-resolved run" in ref.source and str(path) in ref.source
    assert ref.result["steady_from"] == "mean field"
    # the summary's 1.1 x values: the 1.1 x case is exact, the coarse 1.0 x case 1/11 off
    errors = sa_analysis.dem_errors(cases["dem-full-baseline"], ref)
    assert max(errors[q] for q in sa_analysis.DEM_ALL) == pytest.approx(0.0, abs=1e-12)
    errors = sa_analysis.dem_errors(cases[sa_cases.COARSE_DEM_REFERENCE], ref)
    assert errors["h2"] == pytest.approx(0.1 / 1.1)
    assert errors["V_pa_history"] == pytest.approx(v_pa_error(1.0, 1.1), rel=1e-9)


def test_without_a_summary_the_coarse_reference_is_used_and_said_so(tmp_path, cases):
    ref = sa_report.select_dem_reference(cases, tmp_path / "summary.json")
    assert ref.case_id == sa_cases.COARSE_DEM_REFERENCE and not ref.particle_resolved
    assert "not the particle-resolved run" in ref.source
    assert "does not exist yet" in ref.source and str(tmp_path / "summary.json") in ref.source
    assert sa_analysis.dem_errors(cases["dem-full-baseline"], ref)["h1"] == pytest.approx(0.1)
    none = sa_report.select_dem_reference({"dem-half-baseline": cases["dem-half-baseline"]}, tmp_path / "x.json")
    assert none.case_id is None and "No DEM reference" in none.source


def test_without_the_coarse_reference_the_finest_whole_width_case_is_used_and_named(tmp_path, cases):
    del cases[sa_cases.COARSE_DEM_REFERENCE]
    ref = sa_report.select_dem_reference(cases, tmp_path / "summary.json")
    assert ref.case_id == "dem-full-baseline"  # 4 mm parcels: finer than particle_scale 6
    assert f"`{sa_cases.COARSE_DEM_REFERENCE}` has not run" in ref.source and "not the particle-resolved" in ref.source


def test_an_early_summary_gives_the_frames_mean_and_v_pa(tmp_path, cases):
    """A summary from before ``mean_field`` and ``frames`` (t, V_pa, steady only) still serves."""
    old = {k: v for k, v in fake_summary().items() if k not in ("mean_field", "frames", "summary_version")}
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(old))
    ref = sa_report.select_dem_reference(cases, path)
    assert ref.result["steady_from"] == "frames" and "mean of its frames' diagnostics" in ref.source
    assert sa_analysis.dem_errors(cases["dem-full-baseline"], ref)["V_pa_history"] == pytest.approx(
        v_pa_error(1.1, 1.0), rel=1e-9)


@pytest.mark.parametrize("summary", [{"V_pa": [1.0]}, fake_summary(t_end=0.5)])
def test_a_summary_that_cannot_serve_is_an_error_naming_the_file(tmp_path, cases, summary):
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(summary))
    with pytest.raises(ValueError, match="summary.json"):
        sa_report.select_dem_reference(cases, path)


def test_recommendation_is_the_cheapest_within_tolerance_against_the_named_reference(tmp_path, cases):
    ref = sa_report.select_dem_reference(cases, tmp_path / "absent.json")
    row = next(line for line in sa_report.dem_recommendations(cases, ref) if "within 15 %" in line)
    # 10 % off at 90 s beats the half domain (20 % off, 45 s) and particle_scale 6 (30 % off, 15 s)
    assert "`dem-full-baseline` (90 s CPU" in row
    assert f"`{sa_cases.COARSE_DEM_REFERENCE}` (particle-resolved run pending)" in row
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(fake_summary(scale=1.3)))
    ref = sa_report.select_dem_reference(cases, path)
    row = next(line for line in sa_report.dem_recommendations(cases, ref) if "within 15 %" in line)
    assert "`dem-full-particle_scale-6` (15 s CPU" in row and "particle-resolved run" in row


@pytest.mark.parametrize("with_summary", [True, False])
def test_report_says_which_reference_it_used(tmp_path, monkeypatch, cases, with_summary):
    monkeypatch.setattr(sa_report, "DOC", tmp_path / "speed-accuracy.md")
    monkeypatch.setattr(sa_report, "FIGURES", tmp_path / "figures")
    monkeypatch.setattr(sa_report, "ROOT", tmp_path)
    monkeypatch.setattr(sa_analysis, "ROOT", tmp_path)
    summary = tmp_path / "summary.json"
    if with_summary:
        summary.write_text(json.dumps(fake_summary()))
    kept = "\n".join(sa_report._marked("continuum", ["earlier continuum table"]))
    sa_report.DOC.write_text(f"# old\n{kept}\n<!-- scheme-axis:start -->\nscheme\n<!-- scheme-axis:end -->\n"
                      "<!-- obstacle-axis:start -->\nobstacles\n<!-- obstacle-axis:end -->\n")
    sa_report.write_report(cases, summary)
    text = sa_report.DOC.read_text()
    dem = text.split("<!-- speed-accuracy:dem:start -->")[1].split("<!-- speed-accuracy:dem:end -->")[0]
    assert "earlier continuum table" in text  # kept, not dropped, and so are the other studies' blocks
    assert 0 < text.index("\nscheme\n") < text.index("\nobstacles\n")
    if with_summary:
        assert "**Reference: the particle-resolved run**" in dem and "pending" not in dem
        assert f"| {sa_analysis.PARTICLE_RESOLVED} | full |" in dem
    else:
        assert f"**Reference: the coarse reference `{sa_cases.COARSE_DEM_REFERENCE}`**" in dem
        assert "is pending" in dem and "--report-only" in dem
    assert (tmp_path / "figures" / "speed_accuracy_dem_pareto.png").exists()


def test_the_reference_scripts_summary_fits_the_study(tmp_path):
    """dem_reference.summarise on a real (small, continuum) run file is read by the study."""
    import dem_reference

    from solvers import make_solver
    from solvers.run import run_to_file

    run = tmp_path / "reference.h5"
    run_to_file(make_solver("continuum", "paper-2022", {"dx": 8e-3, "threads": 1}), run, t_end=1.0,
                output_interval=0.05, progress=False)
    summary = dem_reference.summarise(run, [{"wall_s": 1.0, "cpu_s": 2.0}])
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(summary, default=str))
    ref = sa_analysis.reference_from_summary(json.loads(path.read_text()), path)
    assert ref["steady_from"] == "mean field" and ref["cpu_s"] == 2.0
    assert set(sa_analysis.QUANTITIES) <= set(ref["mean_field"])
    assert math.isfinite(sa_analysis.steady(ref)["h2"]) and math.isfinite(sa_analysis.steady(ref)["vacuum_length"])
    assert [f["t"] for f in ref["frames"]] == pytest.approx(np.arange(21) * 0.05)
    assert "vacuum_length" in ref["frames"][-1] and ref["frames"][-1]["V_pa"] > 0.0


def test_a_summary_over_another_window_reports_its_steadiness(tmp_path):
    """A run stopped before 1.0 s is read over its own window, with the readings of the window
    of as many frames before it: alike once the flow has settled, apart in the run-up."""
    import dem_reference

    from solvers import make_solver
    from solvers.run import run_to_file

    run = tmp_path / "reference.h5"
    run_to_file(make_solver("continuum", "paper-2022", {"dx": 8e-3, "threads": 1}), run, t_end=0.7,
                output_interval=dem_reference.FRAME, progress=False)
    summary = dem_reference.summarise(run, [{"wall_s": 1.0, "cpu_s": 2.0}], (0.6, 0.7))
    assert summary["steady_window_s"] == (0.6, 0.7)
    check = summary["steadiness"]
    assert check["before_s"] == pytest.approx((0.49, 0.59))
    assert set(check["relative_change"]) == set(dem_reference.STEADINESS)
    assert abs(check["relative_change"]["mass"]) < 0.01
    assert abs(check["relative_change"]["u1_upstream"]) < 0.02
    run_up = dem_reference.summarise(run, [{"wall_s": 1.0, "cpu_s": 2.0}], (0.11, 0.16))
    assert run_up["steadiness"]["relative_change"]["mass"] > 0.1


def test_validation_page_names_the_particle_resolved_column_or_says_it_is_pending(tmp_path):
    import validation

    reference, where = validation.load_reference(tmp_path / "summary.json")
    assert reference is None and "is pending" in validation.reference_note(reference, where)
    assert where in validation.reference_note(reference, where)
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(fake_summary()))
    reference, where = validation.load_reference(path)
    columns = validation.granflow_columns({}, None, reference)
    assert list(columns) == [validation.REFERENCE_COLUMN]
    assert columns[validation.REFERENCE_COLUMN]["h2"] == pytest.approx(STEADY_VALUES["h2"])
    assert "pending" not in validation.reference_note(reference, where)


def test_the_published_summary_is_a_finished_particle_resolved_run_the_studies_read():
    """docs/dem-reference-summary.json (dem_reference.py --publish), the studies' default DEM
    reference: the reference settings, frames every 0.01 s through the steady window, a
    mass-conserving supercritical run with a jump in front of the cylinder."""
    import dem_reference

    assert sa_report.DEM_REFERENCE_SUMMARY == dem_reference.PUBLISHED_SUMMARY
    ref = sa_report.select_dem_reference({}, sa_report.DEM_REFERENCE_SUMMARY)
    assert ref.particle_resolved and "docs/dem-reference-summary.json" in ref.source
    cfg = ref.result["config"]
    assert (cfg["particle_scale"], cfg["fidelity"]) == (1.0, "full")
    assert (cfg["stiffness_scale"], cfg["dt_fraction"]) == (dem_reference.STIFFNESS_SCALE, dem_reference.DT_FRACTION)
    t = np.array([f["t"] for f in ref.result["frames"]])
    np.testing.assert_allclose(np.diff(t), sa_cases.FRAME, atol=1e-9)
    assert t[0] == 0.0 and t[-1] >= sa_cases.STEADY[1] - 1e-9
    steady = sa_analysis.steady(ref.result)
    assert steady["Fr1"] > 1.0 and steady["h2"] > 1.5 * steady["h1"] > 0.0
    assert 0.0 < steady["ssd_over_d"] < 1.0 and steady["vacuum_length"] > 0.0
    balance = [abs(f["mass_balance"]) / max(f["mass_in"], 1e-12) for f in ref.result["frames"][1:]]
    assert max(balance) < 1e-6


def test_the_bulk_reading_summary_is_a_finished_settled_inlet_run_steady_over_its_window():
    """docs/dem-reference-bulk-summary.json: the reference's settings under ``paper-2022-bulk``
    with the settled inlet, to 1.0 s, mass-conserving, its Table II readings within 2 % of
    those of the 0.1 s before its steady window."""
    import dem_reference
    import validation

    summary = json.loads(validation.BULK_REFERENCE_SUMMARY.read_text())
    cfg = summary["config"]
    assert summary["preset"] == "paper-2022-bulk" and cfg["inlet_solid_fraction"] == 0.46
    assert (cfg["particle_scale"], cfg["fidelity"]) == (1.0, "full")
    assert (cfg["stiffness_scale"], cfg["dt_fraction"]) == (dem_reference.STIFFNESS_SCALE, dem_reference.DT_FRACTION)
    assert tuple(summary["steady_window_s"]) == dem_reference.STEADY
    assert summary["t"][-1] >= dem_reference.STEADY[1] - 1e-9
    change = summary["steadiness"]["relative_change"]
    assert set(change) == set(dem_reference.STEADINESS)
    assert max(abs(c) for c in change.values()) < 0.02
    balance = [abs(f["mass_balance"]) / max(f["mass_in"], 1e-12) for f in summary["frames"][1:]]
    assert max(balance) < 1e-6


def test_validation_page_has_a_bulk_reading_column_that_says_not_run_until_its_summary_exists(tmp_path):
    import validation

    bulk, where = validation.load_reference(tmp_path / "dem-reference-bulk-summary.json")
    assert bulk is None and "**not run**" in validation.bulk_note(bulk, where)
    table = validation.table_ii({}, None, None, bulk)
    header = next(line for line in table if line.startswith("| quantity |"))
    assert header.rstrip(" |").endswith(validation.BULK_REFERENCE_COLUMN)
    h2_row = next(line for line in table if line.startswith("| h2 (mm) |"))
    assert h2_row.endswith("| not run |")
    path = tmp_path / "dem-reference-bulk-summary.json"
    path.write_text(json.dumps(fake_summary(scale=0.9)))
    bulk, where = validation.load_reference(path)
    columns = validation.granflow_columns({}, None, None, bulk)
    assert list(columns) == [validation.BULK_REFERENCE_COLUMN]
    assert columns[validation.BULK_REFERENCE_COLUMN]["h2"] == pytest.approx(0.9 * STEADY_VALUES["h2"])
    assert "| not run |" not in "\n".join(validation.table_ii({}, None, None, bulk))
    assert where in validation.bulk_note(bulk, where)


def test_validation_option_runs_change_only_their_option():
    import validation

    from solvers import preset

    earth = validation.run_scene("continuum-earth-pressure")
    assert earth.friction.earth_pressure.internal_deg == 26.0
    assert earth.model_copy(update={"friction": preset("paper-2022").friction}) == preset("paper-2022")
    assert validation.run_scene("dem-settled-inlet") == preset("paper-2022")
    assert validation.RUNS["dem-settled-inlet"][2]["inlet_solid_fraction"] == 0.46
    assert validation.run_scene("dem-bulk") == preset("paper-2022-bulk")
