"""Exports of run files: xarray / netCDF (read back by xarray), XDMF (read back by meshio),
particle snapshots as extended XYZ (read back by OVITO's Python module)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import viz_runs

from clients.cli import main
from clients.view_commands import EXPORT_CHOICES
from solvers import read_run
from solvers.export import DIAGNOSTIC_ATTRS, EXPORT_FORMATS, export_run, write_xdmf

xr = pytest.importorskip("xarray")


@pytest.fixture(scope="module")
def continuum_path(tmp_path_factory):
    return viz_runs.continuum_run(tmp_path_factory.mktemp("export") / "run.h5")


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    return viz_runs.dem_run(tmp_path_factory.mktemp("export-dem") / "dem.h5")


def _stored(path, name):
    with h5py.File(path, "r") as f:
        return f[name][:]


def test_to_xarray_has_cf_coordinates_units_and_every_series(continuum_path):
    run = read_run(continuum_path)
    ds = run.to_xarray()
    assert dict(ds.sizes) == {"t": len(run), "y": len(run.y), "x": len(run.x)}
    assert (ds.x.attrs["axis"], ds.y.attrs["axis"], ds.t.attrs["axis"]) == ("X", "Y", "T")
    assert ds.t.attrs["standard_name"] == "time" and ds.t.attrs["units"] == "s"
    assert ds.x.attrs["units"] == ds.y.attrs["units"] == "m"
    assert ds.attrs["Conventions"].startswith("CF-")
    for name, units in (("h", "m"), ("u", "m s-1"), ("v", "m s-1"), ("V_pa", "m s-1")):
        assert ds[name].attrs["units"] == units
    for name in ("h", "u", "v"):
        assert ds[name].dims == ("t", "y", "x")
        np.testing.assert_array_equal(ds[name].values, _stored(continuum_path, name))
    np.testing.assert_array_equal(ds.x, run.x)
    np.testing.assert_array_equal(ds.t, run.t)
    np.testing.assert_array_equal(ds.solid, run.solid)
    assert ds.solid.values.any(), "the cylinder's cells are in the mask"
    np.testing.assert_array_equal(ds.inlet, run.inlet)
    # every diagnostic is there (V_pa, which repeats the per-frame series, once)
    for name, series in run.diagnostics.items():
        np.testing.assert_array_equal(ds[name].values, series)
        assert ds[name].attrs["units"] == DIAGNOSTIC_ATTRS[name][1]
    # the scene travels with the data
    assert run.scene.model_validate_json(ds.attrs["granflow_scene"]) == run.scene


def test_netcdf_opens_in_xarray_identical_to_to_xarray(continuum_path, tmp_path):
    (path,) = export_run(continuum_path, "netcdf", tmp_path / "run.nc")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        xr.testing.assert_identical(ds.load(), read_run(continuum_path).to_xarray())
        # selecting by coordinates, the way a notebook does
        h = ds.h.sel(t=0.05, method="nearest").sel(x=0.17, y=0.01, method="nearest")
        assert float(h) > 1e-3, "the chute upstream of the cylinder is covered at t = 0.05 s"


def test_xdmf_time_series_reads_back_with_meshio(continuum_path, tmp_path):
    meshio = pytest.importorskip("meshio")
    run = read_run(continuum_path)
    xdmf, heavy = export_run(continuum_path, "xdmf", tmp_path / "out" / "fields.xdmf")
    assert heavy == xdmf.with_suffix(".h5") and heavy.is_file()
    ny, nx = run.solid.shape
    with meshio.xdmf.TimeSeriesReader(xdmf) as reader:
        points, cells = reader.read_points_cells()
        assert reader.num_steps == len(run)
        quads = cells[0].data
        centres = points[quads].mean(axis=1)
        np.testing.assert_allclose(centres[:, 0].reshape(ny, nx), np.broadcast_to(run.x, (ny, nx)), atol=1e-12)
        np.testing.assert_allclose(centres[:, 1].reshape(ny, nx), np.broadcast_to(run.y[:, None], (ny, nx)),
                                   atol=1e-12)
        h = _stored(continuum_path, "h")
        for k in (0, len(run) // 2, len(run) - 1):
            t, _, cell_data = reader.read_data(k)
            assert t == pytest.approx(run.t[k], abs=1e-12)
            np.testing.assert_array_equal(cell_data["h"][0].reshape(ny, nx), h[k])
            np.testing.assert_array_equal(cell_data["solid"][0].reshape(ny, nx), run.solid)


def test_xdmf_never_overwrites_the_run_file(continuum_path):
    with pytest.raises(ValueError, match="overwrite the run file"):
        write_xdmf(read_run(continuum_path), continuum_path.with_suffix(".xdmf"))


def test_cli_export_defaults_beside_the_run_file(continuum_path, capsys):
    assert set(EXPORT_CHOICES) == set(EXPORT_FORMATS)
    assert main(["export", str(continuum_path), "--to", "xdmf"]) == 0
    out = capsys.readouterr().out
    for name in ("run.fields.xdmf", "run.fields.h5"):
        assert (continuum_path.parent / name).is_file() and name in out
    assert read_run(continuum_path).frames  # the run file is untouched and still opens
    assert main(["export", str(continuum_path), "--to", "netcdf", "--particles"]) == 2
    assert "stores no particles" in capsys.readouterr().err


def test_run_file_stores_particle_velocities_and_radii(dem):
    path, solver = dem
    run = read_run(path)
    snapshot = run.particle_snapshot(-1)
    expected = solver.particle_positions()
    assert len(snapshot["positions"]) > 100
    for name in ("positions", "velocities", "radii"):
        np.testing.assert_allclose(snapshot[name], expected[name], rtol=1e-6, atol=1e-9)


def test_particle_snapshots_read_back_with_ovito(dem, tmp_path):
    pytest.importorskip("ovito", reason="OVITO's Python module (PyPI 'ovito', in the dev extra)")
    from ovito.io import import_file

    path, _ = dem
    run = read_run(path)
    written = export_run(path, "netcdf", tmp_path / "dem.nc")
    xyz = path.with_suffix(".particles.xyz")
    assert written[-1] == xyz
    pipeline = import_file(str(xyz))
    assert pipeline.num_frames == len(run)
    for k in range(len(run)):
        data = pipeline.compute(k)
        snapshot = run.particle_snapshot(k)
        assert data.particles.count == len(snapshot["positions"])
        assert data.attributes["Time"] == pytest.approx(run.t[k], rel=1e-8)
        if data.particles.count:
            np.testing.assert_allclose(data.particles.positions[...], snapshot["positions"], rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(data.particles["Radius"][...], snapshot["radii"], rtol=1e-6)
            np.testing.assert_allclose(data.particles["Velocity"][...], snapshot["velocities"], rtol=1e-6, atol=1e-9)
