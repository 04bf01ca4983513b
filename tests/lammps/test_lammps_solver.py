"""The lammps kind behind the Solver interface on a tiny scene, on 1 and 2 ranks."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from solvers import SolverDivergedError, make_solver
from solvers.lammps.batch import export_run, import_run
from solvers.run import run_to_file
from solvers.scene import Scene

TINY = Scene.model_validate({
    "name": "tiny", "chute": {"x_min": 0.15, "x_max": 0.21, "y_min": 0.0, "y_max": 0.03},
    "obstacles": [{"center": [0.185, 0.015], "diameter": 0.008}],
    "inlet_schedule": [{"t": 0.03, "on": False}], "t_end": 0.05, "output_interval": 0.01})


def _frames(solver, n=5):
    rows = []
    for _ in range(n):
        obs = solver.step(0.01)
        rows.append((obs, solver.diagnostics()))
    return rows


@pytest.mark.parametrize("ranks", [1, 2])
def test_lammps_kind_feeds_the_dem_kinds_particles_and_closes_its_ledger(ranks):
    dem = make_solver("dem", TINY)
    lam = make_solver("lammps", TINY, {"ranks": ranks})
    try:
        for (o_d, d_d), (o_l, d_l) in zip(_frames(dem), _frames(lam), strict=True):
            assert o_l.h.shape == o_d.h.shape and o_l.inlet == o_d.inlet
            assert set(d_l) == set(d_d)
            # the same seeded inlet particles at the same steps
            assert d_l["n_inserted"] == d_d["n_inserted"]
            assert abs(d_l["mass_balance"]) < 1e-12 * max(d_l["mass_in"], 1e-9)
            assert np.isfinite(o_l.h).all() and (o_l.h[o_l.solid] == 0).all()
        assert d_l["n_inserted"] > 200 and d_l["mass_in"] > 0.0
        # inlet off at 0.03 s deleted the zone: everything left is in or past the domain
        assert d_l["n_simulated"] == d_l["n_particles"]
        # the first particles have reached the obstacle before the chaos sets in: V_pa agrees
        first = _frames(make_solver("dem", TINY), 2)[-1][0].V_pa
        assert first == pytest.approx(_frames(make_solver("lammps", TINY, {"ranks": ranks}), 2)[-1][0].V_pa,
                                      rel=0.01)
        info = lam.describe()
        assert info["ranks"] == ranks and "LAMMPS" in info["engine"]
        assert info["parcel_diameter_m"] == dem.describe()["parcel_diameter_m"]
        assert set(info["model_differences"]) == {"wall_lever_arm", "contact_velocity_arm",
                                                  "slip_displacement", "rolling_resistance"}
    finally:
        lam.close()


def test_run_file_layout_is_the_dem_kinds(tmp_path):
    for kind in ("dem", "lammps"):
        run_to_file(make_solver(kind, TINY), tmp_path / f"{kind}.h5", t_end=0.02, progress=False)
    with h5py.File(tmp_path / "dem.h5") as a, h5py.File(tmp_path / "lammps.h5") as b:
        assert set(a) == set(b) and set(a["diagnostics"]) == set(b["diagnostics"])
        assert b.attrs["solver"] == "lammps" and a["h"].shape == b["h"].shape


def test_export_run_with_two_ranks_and_import_reproduce_the_driven_run(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = export_run(TINY, tmp_path / "export", {"ranks": 2}, seed=3)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    done = subprocess.run([str(script)], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert import_run(tmp_path / "export", tmp_path / "batch.h5") == 6
    driven = make_solver("lammps", TINY, {"ranks": 2})
    driven.reset(seed=3)
    run_to_file(driven, tmp_path / "driven.h5", progress=False)
    driven.close()
    with h5py.File(tmp_path / "batch.h5") as a, h5py.File(tmp_path / "driven.h5") as b:
        np.testing.assert_array_equal(a["t"][:], b["t"][:])
        np.testing.assert_allclose(a["V_pa"][:], b["V_pa"][:], rtol=1e-12)
        np.testing.assert_allclose(a["h"][:], b["h"][:], rtol=1e-6)
        for name in ("mass", "mass_in", "mass_out", "n_inserted", "n_removed"):
            np.testing.assert_allclose(a["diagnostics"][name][:], b["diagnostics"][name][:])


def test_import_names_the_missing_dump(tmp_path):
    export_run(TINY, tmp_path / "export", {"ranks": 1})
    with pytest.raises(FileNotFoundError, match="frame.000000"):
        import_run(tmp_path / "export", tmp_path / "x.h5")


@pytest.mark.parametrize("config, match", [({"air_drag": True}, "air_drag"),
                                           ({"threads": 2}, "threads"),
                                           ({"launcher": "srun -n 4"}, "ranks")])
def test_untranslatable_config_is_refused_by_name(config, match):
    with pytest.raises(ValueError, match=match):
        make_solver("lammps", TINY, config)


def test_unequal_spheres_are_refused_by_name():
    scene = TINY.model_copy(update={"material": TINY.material.model_copy(
        update={"size_dispersity": 0.1})})
    with pytest.raises(ValueError, match="size_dispersity"):
        make_solver("lammps", scene)


def test_outflow_on_two_ranks_removes_particles_and_keeps_the_ledger():
    """Particles leaving past x_max are deleted between rebalancings (LAMMPS's balance
    refuses to lose atoms), and the ledger counts them as left."""
    scene = TINY.model_copy(update={"inlet_schedule": [], "t_end": 0.1})
    lam = make_solver("lammps", scene, {"ranks": 2})
    try:
        d = _frames(lam, 10)[-1][1]
    finally:
        lam.close()
    assert d["mass_out"] > 0.0 and d["n_removed"] > 0
    assert abs(d["mass_balance"]) < 1e-12
    assert d["n_inserted"] - d["n_removed"] == d["n_simulated"]


def test_too_soft_contacts_stop_the_run_naming_time_and_particle():
    lam = make_solver("lammps", TINY, {"max_overlap_fraction": 0.001})
    try:
        with pytest.raises(SolverDivergedError, match=r"overlap of .* radii exceeds.*at t=.*particle id"):
            _frames(lam, 3)
    finally:
        lam.close()


def test_worst_overlap_of_two_spheres_and_a_wall():
    from solvers.dem import PlaneWall
    from solvers.lammps.overlap import worst_overlap

    pos = np.array([[0.0, 0.0, 0.01], [0.0019, 0.0, 0.01], [0.1, 0.0, 0.0008]])
    rad = np.full(3, 0.001)
    worst, k = worst_overlap(pos, rad, [PlaneWall((0, 0, 0), (0, 0, 1))], 0.0)
    assert (worst, k) == (pytest.approx(0.2), 2)
    worst, k = worst_overlap(pos[:2], rad[:2], [], 0.0)
    assert worst == pytest.approx(0.1) and k in (0, 1)


def test_initial_blocks_reach_lammps_as_the_dem_packs_them():
    scene = Scene.model_validate(TINY.model_dump() | {
        "initial": [{"x_range": [0.155, 0.175], "h": 0.003, "u": 0.5}]})
    dem = make_solver("dem", scene)
    lam = make_solver("lammps", scene)
    try:
        assert dem.diagnostics()["mass"] > 0.0
        assert lam.diagnostics()["mass"] == pytest.approx(dem.diagnostics()["mass"], rel=1e-9)
        dem_start = dem.observe().h
        assert np.allclose(lam.observe().h, dem_start, rtol=1e-6, atol=1e-9)
        obs, diag = _frames(lam, 1)[0]
        assert abs(diag["mass_balance"]) < 1e-12 * diag["mass"] and obs.V_pa > 0.0
        # 10 ms later the block has moved alike in both engines
        h_dem = dem.step(0.01).h
        assert not np.allclose(h_dem, dem_start)
        assert np.abs(obs.h - h_dem).sum() < 0.05 * h_dem.sum()
    finally:
        lam.close()
