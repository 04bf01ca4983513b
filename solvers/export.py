"""Run files in the formats of the field: xarray / netCDF, XDMF for ParaView, extended XYZ for OVITO.

* :func:`run_dataset` (also ``Run.to_xarray()``): an :class:`xarray.Dataset` with CF-style
  names, units and coordinates; :func:`write_netcdf` stores it as netCDF-4 (h5netcdf).
* :func:`write_xdmf`: XDMF + HDF5 (meshio's time-series writer) of h, u, v and the solid
  mask on the quadrilateral cells of the observation grid, one time step per frame, which
  ParaView opens with its XDMF readers.
* :func:`write_particles_xyz`: the particle snapshots of a DEM run stored with
  ``--particles``, as one multi-frame extended XYZ file (positions, radius, velocity; OVITO
  and ASE read it, ParaView through OVITO or ASE).

Everything is in SI units in the chute frame (x downslope, y cross-slope, z bed normal).
"""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path

import numpy as np

from .runfile import Run, granflow_version

__all__ = ["EXPORT_FORMATS", "DIAGNOSTIC_ATTRS", "export_run", "run_dataset", "write_netcdf",
           "write_particles_xyz", "write_xdmf"]

EXPORT_FORMATS = {"netcdf": ".nc", "xdmf": ".fields.xdmf"}
"""Field formats of :func:`export_run` and their file suffix."""

_FIELD_ATTRS = {
    "h": {"long_name": "flow thickness (mass per area over particle density)", "units": "m"},
    "u": {"long_name": "depth-averaged downslope velocity", "units": "m s-1"},
    "v": {"long_name": "depth-averaged cross-slope velocity", "units": "m s-1"},
}
DIAGNOSTIC_ATTRS = {
    "h1": ("thickness upstream of the shock", "m"),
    "u1": ("speed upstream of the shock", "m s-1"),
    "Fr1": ("Froude number upstream of the shock", "1"),
    "h2": ("shock height in front of the obstacle", "m"),
    "h2_theory": ("normal-shock prediction of h2 (Eq. 19)", "m"),
    "ssd_over_d": ("shock stand-off distance over obstacle diameter", "1"),
    "x_shock": ("shock position on the centre line", "m"),
    "vacuum_area": ("area of the granular vacuum behind the obstacle", "m2"),
    "vacuum_length": ("length of the granular vacuum behind the obstacle", "m"),
    "vacuum_open": ("1 when the granular vacuum reaches the outflow edge", "1"),
    "front_x": ("downstream edge of the flow front", "m"),
    "V_pa": ("average particle speed over the fluid cells", "m s-1"),
    "V_pa_wet": ("average particle speed over cells with h >= 1 mm", "m s-1"),
    "mass": ("granular mass in the domain", "kg"),
    "mass_in": ("mass that entered through the inlet", "kg"),
    "mass_out": ("mass that left the domain", "kg"),
    "mass_balance": ("mass - mass_in + mass_out (zero to round-off)", "kg"),
}
"""(long_name, units) of the diagnostics granflow's solvers report; others get units '1'
only if their name is listed here, else no units attribute (unknown)."""


def run_dataset(run: Run):
    """The run as an :class:`xarray.Dataset` (see the module docstring); loads every frame."""
    import h5py
    import xarray as xr

    with h5py.File(run.path, "r", swmr=True) as f:
        fields = {name: f[name][: len(run)] for name in _FIELD_ATTRS}
    coords = {
        "t": ("t", run.t, {"standard_name": "time", "long_name": "simulated time", "units": "s", "axis": "T"}),
        "y": ("y", run.y, {"long_name": "cross-slope position (cell centre)", "units": "m", "axis": "Y"}),
        "x": ("x", run.x, {"long_name": "downslope position (cell centre)", "units": "m", "axis": "X"}),
    }
    data = {name: (("t", "y", "x"), values, dict(_FIELD_ATTRS[name])) for name, values in fields.items()}
    data["solid"] = (("y", "x"), run.solid, {"long_name": "obstacle cell mask (fields hold 0 there)"})
    data["inlet"] = ("t", run.inlet, {"long_name": "inlet open"})
    data["V_pa"] = ("t", run.V_pa, {"long_name": DIAGNOSTIC_ATTRS["V_pa"][0], "units": "m s-1"})
    for name, series in run.diagnostics.items():
        if name in data:
            if np.array_equal(series, data[name][1], equal_nan=True):
                continue  # a diagnostic that repeats a per-frame series (V_pa) is stored once
            name = f"diagnostics_{name}"
        long_name, units = DIAGNOSTIC_ATTRS.get(name, (f"diagnostic {name}", None))
        attrs = {"long_name": long_name} | ({"units": units} if units else {})
        data[name] = ("t", series, attrs)
    attrs = {
        "Conventions": "CF-1.11",
        "title": f"granflow run of scene {run.scene.name} ({run.solver} solver)",
        "source": f"granflow {granflow_version()}",
        "granflow_solver": run.solver,
        "granflow_scene": run.scene.model_dump_json(),
        "granflow_config": json.dumps(run.config),
        "granflow_run_file": str(run.path),
        "comment": "chute frame: x downslope, y cross-slope, z normal to the bed; "
        f"inclination {run.scene.chute.inclination_deg} degrees",
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def write_netcdf(run: Run, path: str | Path) -> Path:
    """Write :func:`run_dataset` as netCDF-4 (h5netcdf engine, fields compressed per frame)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = run_dataset(run)
    ny, nx = run.solid.shape
    encoding = {name: {"zlib": True, "complevel": 4, "chunksizes": (1, ny, nx)} for name in _FIELD_ATTRS}
    ds.to_netcdf(path, engine="h5netcdf", encoding=encoding)
    return path


def _cell_corners(centres: np.ndarray) -> np.ndarray:
    """Edges of uniform cells around ``centres`` (n,) -> (n + 1,)."""
    d = centres[1] - centres[0] if len(centres) > 1 else 1.0
    return np.concatenate([centres - d / 2, [centres[-1] + d / 2]])


def write_xdmf(run: Run, path: str | Path) -> Path:
    """Write h, u, v (m, m/s) and the solid mask as cell data on the observation grid, one
    XDMF time step per frame; the heavy data go to an HDF5 file beside ``path`` (same stem)."""
    import h5py
    import meshio

    path = Path(path).resolve()
    heavy = path.with_suffix(".h5")
    if heavy == run.path.resolve():
        raise ValueError(f"the XDMF data file {heavy} would overwrite the run file: choose another name")
    path.parent.mkdir(parents=True, exist_ok=True)
    xe, ye = _cell_corners(run.x), _cell_corners(run.y)
    ny, nx = run.solid.shape
    gx, gy = np.meshgrid(xe, ye)
    points = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    corner = (np.arange(ny)[:, None] * (nx + 1) + np.arange(nx)[None, :]).ravel()
    quads = np.column_stack([corner, corner + 1, corner + nx + 2, corner + nx + 1])
    solid = run.solid.ravel().astype(np.int8)
    # meshio puts the HDF5 file in the working directory under the XDMF file's stem
    with (h5py.File(run.path.resolve(), "r", swmr=True) as f, contextlib.chdir(path.parent),
          meshio.xdmf.TimeSeriesWriter(path.name) as writer):
        writer.write_points_cells(points, [("quad", quads)])
        for k, t in enumerate(run.t):
            cell_data = {name: [f[name][k].ravel()] for name in _FIELD_ATTRS}
            cell_data["solid"] = [solid]
            writer.write_data(float(t), cell_data=cell_data)
    return path


def write_particles_xyz(run: Run, path: str | Path) -> Path:
    """Write every stored particle snapshot into one extended XYZ file (a frame per run frame).

    Columns: species (``G``), position (m), radius (m), velocity (m/s); the comment line
    carries the time (s) and the domain as an open (non-periodic) cell. Raises ValueError
    when the run stored no particles, or no velocities and radii (older run files).
    """
    if not run.has_particles:
        raise ValueError(f"{run.path} stores no particles (run the DEM with granflow run --particles)")
    c = run.scene.chute
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as out:
        for k in range(len(run)):
            snap = run.particle_snapshot(k)
            if snap is None:
                raise ValueError(f"{run.path} holds frame {k} but not its particles (a run cut short?)")
            if not {"velocities", "radii"} <= snap.keys():
                raise ValueError(f"{run.path} frame {k} has no particle velocities and radii "
                                 "(written before they were stored): re-run with --particles")
            pos = snap["positions"]
            top = max(float(pos[:, 2].max()) if len(pos) else 0.0, c.width)
            lattice = np.diag([c.x_max, c.y_max, math.ceil(top * 1e3) / 1e3])
            origin = (0.0, c.y_min, 0.0)
            comment = (f'Lattice="{" ".join(f"{v:.9g}" for v in lattice.ravel())}" '
                       f'Origin="{" ".join(f"{v:.9g}" for v in origin)}" '
                       "Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3 "
                       f'Time={run.t[k]:.9g} pbc="F F F"')
            out.write(f"{len(pos)}\n{comment}\n")
            table = np.column_stack([pos, snap["radii"], snap["velocities"]])
            np.savetxt(out, table, fmt="G %.7e %.7e %.7e %.6e %.6e %.6e %.6e")
    return path


def export_run(run_path: str | Path, to: str, out: str | Path | None = None,
               particles: bool | None = None) -> list[Path]:
    """Export a run file to ``to`` (``netcdf`` or ``xdmf``); returns the files written.

    ``out`` defaults to the run file's path with the format's suffix (``RUN.nc``,
    ``RUN.fields.xdmf`` with its data in ``RUN.fields.h5``). ``particles`` also writes the
    particle snapshots to ``RUN.particles.xyz``; None writes them when the run has them.
    """
    from .runfile import read_run

    if to not in EXPORT_FORMATS:
        raise ValueError(f"to must be one of {sorted(EXPORT_FORMATS)}, got {to!r}")
    run = read_run(run_path)
    run_path = Path(run_path)
    out = Path(out) if out else run_path.with_suffix(EXPORT_FORMATS[to])
    written = [write_netcdf(run, out) if to == "netcdf" else write_xdmf(run, out)]
    if to == "xdmf":
        written.append(written[0].with_suffix(".h5"))
    if particles or (particles is None and run.has_particles):
        written.append(write_particles_xyz(run, run_path.with_suffix(".particles.xyz")))
    return written
