"""Exports of run files: xarray / netCDF (read back by xarray), XDMF (read back by meshio),
particle snapshots as extended XYZ (read back by OVITO's Python module)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import viz_runs

from clients.cli import main
from clients.view_commands import EXPORT_CHOICES
from solvers import read_run
from solvers.export import DIAGNOSTIC_ATTRS, EXPORT_FORMATS, export_run, write_xdmf
from solvers.geometry import obstacle_mask, solid_area

xr = pytest.importorskip("xarray")


@pytest.fixture(scope="module")
def continuum_path(tmp_path_factory):
    return viz_runs.continuum_run(tmp_path_factory.mktemp("export") / "run.h5")


@pytest.fixture(scope="module")
def polygon_path(tmp_path_factory):
    return viz_runs.polygon_run(tmp_path_factory.mktemp("export-polygons") / "poly.h5")


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    return viz_runs.dem_run(tmp_path_factory.mktemp("export-dem") / "dem.h5")


def _stored(path, name):
    with h5py.File(path, "r") as f:
        return f[name][:]


def _masked(path, name):
    """The stored field with the obstacle cells as NaN (the run file holds 0 there)."""
    values = _stored(path, name)
    with h5py.File(path, "r") as f:
        solid = f["solid"][:].astype(bool)
    assert np.all(values[:, solid] == 0.0), "the run file keeps 0 in obstacle cells (DESIGN contract)"
    return np.where(solid, np.float32(np.nan), values)


def test_to_xarray_has_cf_coordinates_units_and_every_series(continuum_path):
    run = read_run(continuum_path)
    ds = run.to_xarray()
    assert dict(ds.sizes) == {"t": len(run), "y": len(run.y), "x": len(run.x)}
    assert ds.t.attrs["units"] == "seconds"  # CF/UDUNITS time units (VTK reads them as its time axis)
    assert ds.x.attrs["units"] == ds.y.attrs["units"] == "m"
    assert ds.attrs["Conventions"].startswith("CF-")
    for name, units in (("h", "m"), ("u", "m s-1"), ("v", "m s-1"), ("V_pa", "m s-1")):
        assert ds[name].attrs["units"] == units
    for name in ("h", "u", "v"):
        assert ds[name].dims == ("t", "y", "x")
        np.testing.assert_array_equal(ds[name].values, _masked(continuum_path, name))
    assert np.isnan(ds.h.values[:, run.solid]).all() and not np.isnan(ds.h.values[:, ~run.solid]).any()
    np.testing.assert_array_equal(ds.x, run.x)
    np.testing.assert_array_equal(ds.t, run.t)
    np.testing.assert_array_equal(ds.solid, run.solid)
    assert ds.solid.values.any(), "the cylinder's cells are in the mask"
    np.testing.assert_array_equal(ds.inlet, run.inlet)
    for name, meanings in (("solid", "flow_cell obstacle_cell"), ("inlet", "closed open")):
        assert ds[name].dtype == np.int8 and ds[name].attrs["flag_meanings"] == meanings
        np.testing.assert_array_equal(ds[name].attrs["flag_values"], [0, 1])
    # every diagnostic is there (V_pa, which repeats the per-frame series, once)
    for name, series in run.diagnostics.items():
        np.testing.assert_array_equal(ds[name].values, series)
        assert ds[name].attrs["units"] == DIAGNOSTIC_ATTRS[name][1]
    # the scene travels with the data
    assert run.scene.model_validate_json(ds.attrs["granflow_scene"]) == run.scene


def test_to_xarray_is_lazy_and_reads_only_the_frames_used(continuum_path, monkeypatch):
    from solvers.cf import _masked_field_type

    reads = []
    field = _masked_field_type()
    read = field._read
    monkeypatch.setattr(field, "_read", lambda self, key: reads.append((self.name, key)) or read(self, key))
    ds = read_run(continuum_path).to_xarray()
    assert reads == [], "opening the run reads no field"
    h = ds.h.isel(t=3).values
    assert [(name, key[0]) for name, key in reads] == [("h", 3)], "one frame of h read, once"
    np.testing.assert_array_equal(h, _masked(continuum_path, "h")[3])


def test_dem_dataset_keeps_its_fields_and_every_variable_has_units(dem, tmp_path):
    path, _ = dem
    (nc,) = export_run(path, "netcdf", tmp_path / "dem.nc", particles=False)
    with xr.open_dataset(nc, engine="h5netcdf") as ds:
        for name in ("surface_height", "solid_fraction"):
            np.testing.assert_array_equal(ds[name].values, _masked(path, name))
        assert ds.surface_height.attrs["units"] == "m" and ds.solid_fraction.attrs["units"] == "1"
        # the diagnostic solid_fraction (a series) does not shadow the field of that name
        np.testing.assert_array_equal(ds.diagnostics_solid_fraction, read_run(path).diagnostics["solid_fraction"])
        no_units = [name for name, var in ds.variables.items() if "units" not in var.attrs
                    and "flag_values" not in var.attrs]
        assert no_units == []


def test_netcdf_opens_in_xarray_identical_to_to_xarray(continuum_path, tmp_path):
    (path,) = export_run(continuum_path, "netcdf", tmp_path / "run.nc")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        xr.testing.assert_identical(ds.load(), read_run(continuum_path).to_xarray())
        # selecting by coordinates, the way a notebook does
        h = ds.h.sel(t=0.05, method="nearest").sel(x=0.17, y=0.01, method="nearest")
        assert float(h) > 1e-3, "the chute upstream of the cylinder is covered at t = 0.05 s"
        for name in ("t", "x", "y"):
            assert "_FillValue" not in ds[name].encoding, f"coordinate {name} has no fill value (CF 2.5.1)"


@pytest.fixture(params=["continuum", "dem", "polygons"])
def netcdf_export(request, tmp_path):
    path = {"continuum": "continuum_path", "dem": "dem", "polygons": "polygon_path"}[request.param]
    path = request.getfixturevalue(path)
    path = path[0] if isinstance(path, tuple) else path
    return path, export_run(path, "netcdf", tmp_path / f"{request.param}.nc", particles=False)[0]


def test_netcdf_passes_compliance_checker_cf_1_8(netcdf_export, tmp_path):
    pytest.importorskip("compliance_checker", reason="compliance-checker (PyPI, in the dev extra)")
    from compliance_checker.runner import CheckSuite, ComplianceChecker

    CheckSuite().load_all_available_checkers()
    report = tmp_path / "cc.json"
    passed, errors = ComplianceChecker.run_checker(str(netcdf_export[1]), ["cf:1.8"], 0, "strict",
                                                   output_filename=str(report), output_format="json")
    assert not errors
    assert passed, report.read_text()  # strict: no error and no warning


def test_netcdf_passes_cfchecks(netcdf_export, tmp_path):
    """cfchecks (the CF checker of cfconventions.org) with the standard-name table
    compliance-checker ships; the export uses no area types or region names, so their tables
    are empty (cfchecks would download them)."""
    pytest.importorskip("compliance_checker", reason="compliance-checker ships the standard-name table")
    try:
        from cfchecker.cfchecks import CFChecker
    except (ImportError, FileNotFoundError) as error:  # FileNotFoundError: no UDUNITS-2 C library
        pytest.skip(f"cfchecker (PyPI) with UDUNITS-2 (Debian libudunits2-0) is needed: {error}")
    import compliance_checker

    table = Path(compliance_checker.__file__).parent / "data" / "cf-standard-name-table.xml"
    for name, root in (("area.xml", "area_type_table"), ("region.xml", "standardized_region_list")):
        (tmp_path / name).write_text(f'<?xml version="1.0"?>\n<{root}><version_number>0</version_number>'
                                     f"<date>none</date></{root}>\n")
    checker = CFChecker(cfStandardNamesXML=str(table), cfAreaTypesXML=str(tmp_path / "area.xml"),
                        cfRegionNamesXML=str(tmp_path / "region.xml"), silent=True)
    result = checker.checker(str(netcdf_export[1]))
    assert result["global"]["FATAL"] == result["global"]["ERROR"] == []
    problems = {name: v for name, v in result["variables"].items() if v["FATAL"] or v["ERROR"] or v["WARN"]}
    assert problems == {}
    counts = checker.get_total_counts()
    assert counts["FATAL"] == counts["ERROR"] == counts["WARN"] == 0, counts


def test_vtk_netcdf_reader_sees_every_time_step(netcdf_export):
    vtk = pytest.importorskip("vtk", reason="VTK (PyPI 'vtk', in the dev extra): ParaView's netCDF reader")
    from vtk.util.numpy_support import vtk_to_numpy

    path, nc = netcdf_export
    run = read_run(path)
    reader = vtk.vtkNetCDFCFReader()
    reader.SetFileName(str(nc))
    reader.UpdateInformation()
    info = reader.GetExecutive().GetOutputInformation(0)
    steps = info.Get(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    np.testing.assert_allclose(steps, run.t, atol=1e-12)
    h = _masked(path, "h")
    for k in (1, len(run) - 1):
        reader.UpdateTimeStep(run.t[k])
        grid = reader.GetOutput()
        assert grid.GetDimensions()[:2] == (len(run.x), len(run.y))
        values = vtk_to_numpy(grid.GetPointData().GetArray("h")).reshape(h[k].shape)
        np.testing.assert_array_equal(values, h[k])  # obstacle cells NaN, the flow bit for bit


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


def test_dem_xdmf_carries_surface_height_and_solid_fraction(dem, tmp_path):
    meshio = pytest.importorskip("meshio")
    path, _ = dem
    xdmf, _ = export_run(path, "xdmf", tmp_path / "dem.fields.xdmf", particles=False)
    with meshio.xdmf.TimeSeriesReader(xdmf) as reader:
        reader.read_points_cells()
        _, _, cell_data = reader.read_data(reader.num_steps - 1)
    for name in ("surface_height", "solid_fraction"):
        np.testing.assert_array_equal(cell_data[name][0], _stored(path, name)[-1].ravel())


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


def _moved_as_velocities_say(a, b, ia, ib, dt):
    """Fraction of the particles in rows ``ia`` of snapshot ``a`` and ``ib`` of ``b``, dt (s)
    later, whose move is the trapezoidal v dt to within a radius (collisions change v between)."""
    trapezoid = 0.5 * (a["velocities"][ia] + b["velocities"][ib]) * dt
    miss = np.linalg.norm(b["positions"][ib] - a["positions"][ia] - trapezoid, axis=1)
    return np.mean(miss < a["radii"][ia])


def test_run_file_stores_persistent_ids_and_spin_with_units(dem):
    """ids (int64) and angular velocities per frame, with units; the last frame's are the
    solver's; a particle in two successive frames moved as its velocities say (so an id
    names the same particle in every frame), and no id repeats within a frame."""
    path, solver = dem
    run = read_run(path)
    with h5py.File(path, "r") as f:
        units = {name: f["particles"][name].attrs["units"] for name in f["particles"] if name != "start"}
        assert f["particles/ids"].dtype == np.int64
    assert units == {"positions": "m", "velocities": "m s-1", "radii": "m", "ids": "1",
                     "angular_velocities": "rad s-1"}
    expected = solver.particle_positions()
    last = run.particle_snapshot(-1)
    np.testing.assert_array_equal(last["ids"], expected["ids"])
    np.testing.assert_allclose(last["angular_velocities"], expected["angular_velocities"], rtol=1e-6, atol=1e-6)
    assert np.abs(last["angular_velocities"]).max() > 1.0, "the particles spin (rad/s)"
    tracked = 0
    for k in range(len(run) - 1):
        a, b = run.particle_snapshot(k), run.particle_snapshot(k + 1)
        assert len(np.unique(a["ids"])) == len(a["ids"])
        common, ia, ib = np.intersect1d(a["ids"], b["ids"], return_indices=True)
        if not len(common):
            continue  # the chute is still empty
        dt = run.t[k + 1] - run.t[k]
        assert _moved_as_velocities_say(a, b, ia, ib, dt) > 0.75, "most particles moved as their velocities say"
        # the control: ids shifted by one would name another particle (two radii away or more)
        assert _moved_as_velocities_say(a, b, ia, np.roll(ib, 1), dt) < 0.1
        tracked += len(common)
    assert tracked > 100


@pytest.fixture(scope="module")
def particle_exports(dem, tmp_path_factory):
    """The DEM run exported to another directory than the run file's (``--out`` elsewhere)."""
    path, _ = dem
    out = tmp_path_factory.mktemp("elsewhere") / "dem.nc"
    return out, export_run(path, "netcdf", out)


def test_particles_are_written_where_out_points(dem, particle_exports):
    path, _ = dem
    out, written = particle_exports
    assert written == [out, out.with_name("dem.particles.xyz"), out.with_name("dem.particles.pvd"),
                       out.with_name("dem.geometry.vtu")]
    assert all(p.is_file() for p in written)
    assert not path.with_suffix(".particles.xyz").exists(), "nothing written beside the run file"


def test_particle_snapshots_read_back_with_ovito_in_the_chutes_box(dem, particle_exports):
    pytest.importorskip("ovito", reason="OVITO's Python module (PyPI 'ovito', in the dev extra)")
    from ovito.io import import_file

    path, _ = dem
    run = read_run(path)
    c = run.scene.chute
    pipeline = import_file(str(particle_exports[1][1]))
    assert pipeline.num_frames == len(run)
    for k in range(len(run)):
        data = pipeline.compute(k)
        snapshot = run.particle_snapshot(k)
        assert data.particles.count == len(snapshot["positions"])
        assert data.attributes["Time"] == pytest.approx(run.t[k], rel=1e-8)
        cell = np.asarray(data.cell[...])
        np.testing.assert_allclose(cell[:, 3], [c.x_min, c.y_min, 0.0], atol=1e-12)  # the origin
        np.testing.assert_allclose(np.diag(cell[:, :3])[:2], [c.x_max - c.x_min, c.y_max - c.y_min], atol=1e-12)
        if data.particles.count:
            pos = data.particles.positions[...]
            assert np.all((pos >= cell[:, 3] - 1e-9) & (pos <= cell[:, 3] + np.diag(cell[:, :3]) + 1e-9))
            np.testing.assert_allclose(pos, snapshot["positions"], rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(data.particles["Radius"][...], snapshot["radii"], rtol=1e-6)
            np.testing.assert_allclose(data.particles["Velocity"][...], snapshot["velocities"], rtol=1e-6, atol=1e-9)
            np.testing.assert_array_equal(data.particles.identifiers[...], snapshot["ids"])
            np.testing.assert_allclose(data.particles["Angular Velocity"][...], snapshot["angular_velocities"],
                                       rtol=1e-6, atol=1e-6)


def test_particle_snapshots_read_back_with_ase(dem, particle_exports):
    ase_io = pytest.importorskip("ase.io", reason="ASE (PyPI 'ase', in the dev extra)")
    path, _ = dem
    run = read_run(path)
    c = run.scene.chute
    frames = ase_io.read(particle_exports[1][1], index=":")
    assert len(frames) == len(run)
    for k, atoms in enumerate(frames):
        snapshot = run.particle_snapshot(k)
        assert len(atoms) == len(snapshot["positions"]) and atoms.info["Time"] == pytest.approx(run.t[k])
        np.testing.assert_allclose(atoms.cell.lengths()[:2], [c.x_max - c.x_min, c.y_max - c.y_min])
        np.testing.assert_allclose(atoms.info["Origin"], [c.x_min, c.y_min, 0.0])
        np.testing.assert_allclose(atoms.positions, snapshot["positions"], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(atoms.arrays["radius"], snapshot["radii"], rtol=1e-6)
        np.testing.assert_allclose(atoms.arrays["velo"], snapshot["velocities"], rtol=1e-6, atol=1e-9)
        np.testing.assert_array_equal(atoms.arrays["id"], snapshot["ids"])
        np.testing.assert_allclose(atoms.arrays["omega"], snapshot["angular_velocities"], rtol=1e-6, atol=1e-6)


def test_paraview_particle_series_reads_back_with_vtk(dem, particle_exports):
    """The .pvd collection names one compressed VTU file per frame with its time; VTK's XML
    reader (ParaView's) reads every frame's particles, radius and velocity; the geometry file
    holds the bed, the two side walls and the capped cylinder."""
    vtk = pytest.importorskip("vtk", reason="VTK (PyPI 'vtk', in the dev extra): ParaView's readers")
    import xml.etree.ElementTree as ET

    from vtk.util.numpy_support import vtk_to_numpy

    path, _ = dem
    run = read_run(path)
    pvd = particle_exports[1][2]
    datasets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    np.testing.assert_allclose([float(d.get("timestep")) for d in datasets], run.t, atol=1e-12)
    for k, entry in enumerate(datasets):
        file = pvd.parent / entry.get("file")
        assert 'compressor="vtkZLibDataCompressor"' in file.read_text(errors="replace")[:2000]
        reader = vtk.vtkXMLUnstructuredGridReader()
        reader.SetFileName(str(file))
        reader.Update()
        grid = reader.GetOutput()
        snapshot = run.particle_snapshot(k)
        assert grid.GetNumberOfPoints() == grid.GetNumberOfCells() == len(snapshot["positions"])
        if len(snapshot["positions"]):
            np.testing.assert_allclose(vtk_to_numpy(grid.GetPoints().GetData()), snapshot["positions"], rtol=1e-6)
            for name, stored in (("radius", "radii"), ("velocity", "velocities")):
                np.testing.assert_allclose(vtk_to_numpy(grid.GetPointData().GetArray(name)), snapshot[stored],
                                           rtol=1e-6, atol=1e-9)
            np.testing.assert_array_equal(vtk_to_numpy(grid.GetPointData().GetArray("id")), snapshot["ids"])
            np.testing.assert_allclose(vtk_to_numpy(grid.GetPointData().GetArray("angular_velocity")),
                                       snapshot["angular_velocities"], rtol=1e-6, atol=1e-6)
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(particle_exports[1][3]))
    reader.Update()
    geometry = reader.GetOutput()
    c, (obstacle,) = run.scene.chute, run.scene.obstacles
    bounds = geometry.GetBounds()
    np.testing.assert_allclose(bounds[:5], [c.x_min, c.x_max, c.y_min, c.y_max, 0.0], atol=1e-12)
    part = vtk_to_numpy(geometry.GetCellData().GetArray("part"))
    assert sorted(set(part.tolist())) == [0, 1, 2] and (part == 1).sum() == 2
    points = vtk_to_numpy(geometry.GetPoints().GetData())
    ids = vtk_to_numpy(geometry.GetCells().GetConnectivityArray())
    on_cylinder = np.unique(ids[np.repeat(part, [geometry.GetCell(i).GetNumberOfPoints()
                                                 for i in range(geometry.GetNumberOfCells())]) == 2])
    r = np.hypot(points[on_cylinder, 0] - obstacle.center[0], points[on_cylinder, 1] - obstacle.center[1])
    assert np.all((np.abs(r - obstacle.radius) < 1e-12) | (r < 1e-12))  # on its circle, or the cap's centre


# -- obstacles of any shape in the exports ---------------------------------------------

def _area_fractions(run):
    """solvers.geometry's exact obstacle area of each observation cell over the cell's area."""
    dx, dy = run.x[1] - run.x[0], run.y[1] - run.y[0]
    x_edges = np.append(run.x - dx / 2, run.x[-1] + dx / 2)
    y_edges = np.append(run.y - dy / 2, run.y[-1] + dy / 2)
    return solid_area(x_edges, y_edges, run.scene) / (dx * dy)


def test_netcdf_of_polygons_carries_their_mask_and_exact_area_fractions(polygon_path, tmp_path):
    run = read_run(polygon_path)
    assert {ob.shape for ob in run.scene.obstacles} == {"polygon"}
    (nc,) = export_run(polygon_path, "netcdf", tmp_path / "poly.nc")
    fraction = _area_fractions(run)
    assert ((fraction > 0.05) & (fraction < 0.95)).sum() > 20, "cut cells along the polygons' faces"
    with xr.open_dataset(nc, engine="h5netcdf") as ds:
        np.testing.assert_array_equal(ds.solid.values.astype(bool), obstacle_mask(run.x, run.y, run.scene))
        np.testing.assert_allclose(ds.obstacle_area_fraction.values, fraction, rtol=0, atol=1e-12)
        assert ds.obstacle_area_fraction.attrs["units"] == "1"
        for i in range(len(run.scene.obstacles)):
            assert np.isnan(ds.h.values[:, obstacle_mask(run.x, run.y, run.scene, only=i)]).all()
        assert not np.isnan(ds.h.values[:, ~ds.solid.values.astype(bool)]).any()
    total = (fraction * (run.x[1] - run.x[0]) * (run.y[1] - run.y[0])).sum()
    exact = sum(0.5 * abs((v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]).sum())
                for v in (np.asarray(ob.vertices) for ob in run.scene.obstacles))  # shoelace
    assert total == pytest.approx(exact, rel=1e-12), "the fractions add up to the polygons' areas"


def _xdmf_steps(xdmf):
    """(times, reader) of VTK's vtkXdmfReader (ParaView's) on ``xdmf``."""
    vtk = pytest.importorskip("vtk", reason="VTK (PyPI 'vtk', in the dev extra): ParaView's XDMF reader")
    reader = vtk.vtkXdmfReader()
    reader.SetFileName(str(xdmf))
    reader.UpdateInformation()
    return reader.GetOutputInformation(0).Get(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS()), reader


@pytest.mark.parametrize("layout", ["v110", "latest"])
def test_xdmf_points_into_the_run_file_and_vtk_reads_every_step(polygon_path, tmp_path, layout):
    """New run files (HDF5 1.10 format): the XDMF's data file holds virtual datasets into the
    run file, not copies, and VTK's XDMF reader reads every step equal to h5py's values; a
    run file of the older format (libver latest, no hdf5_libver) is copied instead."""
    pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    source = polygon_path
    if layout == "latest":
        source = tmp_path / "old" / "poly.h5"
        source.parent.mkdir()
        with h5py.File(polygon_path, "r") as src, h5py.File(source, "w", libver="latest") as dst:
            dst.attrs.update({k: v for k, v in src.attrs.items() if k != "hdf5_libver"})
            for name in src:
                src.copy(src[name], dst, name=name)
    run = read_run(source)
    xdmf, heavy = export_run(source, "xdmf", tmp_path / "elsewhere" / "poly.fields.xdmf")
    with h5py.File(heavy, "r") as f:
        assert all(f["h"][str(k)].is_virtual == (layout == "v110") for k in range(len(run)))
    steps, reader = _xdmf_steps(xdmf)
    np.testing.assert_allclose(steps, run.t, atol=1e-12)
    ny, nx = run.solid.shape
    fraction = _area_fractions(run)
    with h5py.File(source, "r") as f:
        for k, t in enumerate(steps):
            reader.UpdateTimeStep(t)
            cells = reader.GetOutputDataObject(0).GetCellData()
            for name in ("h", "u", "v"):
                np.testing.assert_array_equal(vtk_to_numpy(cells.GetArray(name)).reshape(ny, nx), f[name][k])
            np.testing.assert_array_equal(vtk_to_numpy(cells.GetArray("solid")).reshape(ny, nx), run.solid)
            np.testing.assert_allclose(vtk_to_numpy(cells.GetArray("obstacle_area_fraction")).reshape(ny, nx),
                                       fraction, rtol=0, atol=1e-12)


def test_geometry_file_draws_the_polygons_at_their_vertices(polygon_path, tmp_path):
    vtk = pytest.importorskip("vtk", reason="VTK (PyPI 'vtk', in the dev extra): ParaView's readers")
    from vtk.util.numpy_support import vtk_to_numpy

    from solvers.export import _geometry_mesh

    run = read_run(polygon_path)
    path = tmp_path / "poly.geometry.vtu"
    meshio = pytest.importorskip("meshio")
    meshio.vtu.write(path, _geometry_mesh(run.scene, 0.02), compression="zlib")
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    geometry = reader.GetOutput()
    part = vtk_to_numpy(geometry.GetCellData().GetArray("part"))
    points = vtk_to_numpy(geometry.GetPoints().GetData())
    for i, ob in enumerate(run.scene.obstacles):
        vertices = np.asarray(ob.vertices)
        cells = []  # (VTK cell type, corner points) of the obstacle's cells
        for j in np.flatnonzero(part == 2 + i):
            ids = geometry.GetCell(j).GetPointIds()  # GetCell reuses one cell object: copy now
            cells.append((geometry.GetCellType(j), points[[ids.GetId(n) for n in range(ids.GetNumberOfIds())]]))
        caps = [c for kind, c in cells if kind == vtk.VTK_POLYGON]
        sides = [c for kind, c in cells if kind == vtk.VTK_QUAD]
        assert len(caps) == 1 and len(sides) == len(vertices), "a cap and a side face per polygon edge"
        cap = caps[0]
        np.testing.assert_allclose(cap[:, :2], vertices, atol=1e-15)
        np.testing.assert_allclose(cap[:, 2], 0.02)
        faces = set()
        for corners in sides:  # each face spans an edge (v_m, v_m+1) from the bed to the top
            np.testing.assert_allclose(corners[:, 2], [0.0, 0.0, 0.02, 0.02])
            np.testing.assert_array_equal(corners[[3, 2], :2], corners[[0, 1], :2])
            faces.add(tuple(map(tuple, corners[:2, :2])))
        assert faces == {(tuple(vertices[m]), tuple(vertices[(m + 1) % len(vertices)])) for m in range(len(vertices))}
