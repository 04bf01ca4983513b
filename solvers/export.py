"""Run files in the formats of the field: xarray / netCDF, XDMF for ParaView, extended XYZ for OVITO.

* :func:`run_dataset` (also ``Run.to_xarray()``): a lazy :class:`xarray.Dataset` with CF
  names, units and coordinates, obstacle cells missing (NaN); :func:`write_netcdf` stores
  it as CF-1.8 netCDF-4 (h5netcdf).
* :func:`write_xdmf`: XDMF + HDF5 (meshio's time-series writer) of h, u, v and the solid
  mask on the quadrilateral cells of the observation grid, one time step per frame, which
  ParaView opens with its XDMF readers.
* :func:`write_particles_xyz`: the particle snapshots of a DEM run stored with
  ``--particles``, as one multi-frame extended XYZ file (positions, radius, velocity; OVITO
  and ASE read it); :func:`write_particles_vtu`: the same as a ParaView time series (a
  compressed VTU file per frame and a ``.pvd`` collection) with the chute and obstacles as
  a geometry file.

Everything is in SI units in the chute frame (x downslope, y cross-slope, z bed normal).
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
from pathlib import Path

import numpy as np

from .runfile import Run, granflow_version

__all__ = ["EXPORT_FORMATS", "DIAGNOSTIC_ATTRS", "export_run", "run_dataset", "write_netcdf",
           "write_particles_vtu", "write_particles_xyz", "write_xdmf"]

EXPORT_FORMATS = {"netcdf": ".nc", "xdmf": ".fields.xdmf"}
"""Field formats of :func:`export_run` and their file suffix."""

_FIELD_ATTRS = {
    "h": {"long_name": "flow thickness (mass per area over particle density)", "units": "m"},
    "u": {"long_name": "depth-averaged downslope velocity", "units": "m s-1"},
    "v": {"long_name": "depth-averaged cross-slope velocity", "units": "m s-1"},
    "surface_height": {"long_name": "free-surface height above the bed (DEM)", "units": "m"},
    "solid_fraction": {"long_name": "depth-averaged solid volume fraction (DEM)", "units": "1"},
}
"""Per-frame fields (t, y, x): h, u, v of every run, the DEM's surface_height and solid_fraction
when the run file has them."""
DIAGNOSTIC_ATTRS = {
    "h1": ("thickness upstream of the shock", "m"),
    "u1": ("speed upstream of the shock", "m s-1"),
    "Fr1": ("Froude number upstream of the shock", "1"),
    "h2": ("shock height in front of the obstacle", "m"),
    "h2_theory": ("normal-shock prediction of h2 (Eq. 19)", "m"),
    "ssd_over_d": ("shock stand-off distance over obstacle diameter", "1"),
    "x_shock": ("shock position on the centre line", "m"),
    "ssd_mid_over_d": ("shock stand-off distance over obstacle width, mid-height reading", "1"),
    "ssd_foot_over_d": ("shock stand-off distance over obstacle width, foot reading", "1"),
    "x_foot": ("shock foot position on the centre line", "m"),
    "h1_upstream": ("thickness averaged over the upstream window", "m"),
    "u1_upstream": ("speed averaged over the upstream window", "m s-1"),
    "Fr1_upstream": ("Froude number of the upstream window's averages", "1"),
    "h2_theory_upstream": ("normal-shock prediction of h2 (Eq. 19) from the upstream window", "m"),
    "x_upstream_start": ("upstream edge of the upstream window", "m"),
    "x_upstream_end": ("downstream edge of the upstream window", "m"),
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
    "h1_surface": ("free-surface height upstream of the shock (DEM)", "m"),
    "h2_surface": ("free-surface shock height in front of the obstacle (DEM)", "m"),
    "h1_upstream_surface": ("free-surface height averaged over the upstream window (DEM)", "m"),
    "Fr1_upstream_surface": ("Froude number of the upstream window on the free surface (DEM)", "1"),
    "solid_fraction": ("bulk solid volume fraction of the flowing layer (DEM)", "1"),
    "n_particles": ("particles (parcels) in the domain (DEM)", "1"),
    "n_simulated": ("particles (parcels) simulated, mirror and inlet reservoir included (DEM)", "1"),
    "n_inserted": ("particles inserted at the inlet since the start (DEM)", "1"),
    "n_removed": ("particles removed at the outflow since the start (DEM)", "1"),
    "n_entered": ("particles that entered the domain since the start (DEM)", "1"),
    "n_left": ("particles that left the domain since the start (DEM)", "1"),
}
"""(long_name, units) of the diagnostics granflow's solvers report; a diagnostic not listed
here gets no units attribute (unknown)."""
_FLAGS = {
    "solid": ("obstacle cell mask", "flow_cell obstacle_cell"),
    "inlet": ("inlet state", "closed open"),
}
"""(long_name, flag_meanings) of the 0/1 flag variables (CF 3.5 flags)."""


@functools.cache
def _masked_field_type() -> type:
    """The xarray backend array of one per-frame field (a class made on first use, since
    xarray is an optional dependency)."""
    from xarray.backends import BackendArray
    from xarray.core import indexing

    class MaskedField(BackendArray):
        """One per-frame field of a run file, read on demand (h5py) with the obstacle cells NaN.

        The run file holds 0 in solid cells (the Observation contract); the dataset masks
        them, so the obstacle is missing data rather than an empty (vacuum) cell."""

        def __init__(self, path: Path, name: str, frames: int, solid: np.ndarray):
            self.path, self.name, self.solid = path, name, solid
            self.shape = (frames, *solid.shape)
            self.dtype = np.dtype(np.float32)

        def __getitem__(self, key):
            return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC,
                                                      self._read)

        def _read(self, key: tuple) -> np.ndarray:
            import h5py

            with h5py.File(self.path, "r", swmr=True) as f:
                values = f[self.name][key]
            return np.where(self.solid[key[1:]], np.float32(np.nan), values)

    return MaskedField


def _lazy(path: Path, name: str, frames: int, solid: np.ndarray):
    """Field ``name`` of the run file as an xarray lazily indexed array (read when used)."""
    from xarray.core import indexing

    return indexing.LazilyIndexedArray(_masked_field_type()(path, name, frames, solid))


def run_dataset(run: Run):
    """The run as an :class:`xarray.Dataset` (see the module docstring).

    Lazy: the per-frame fields are read from the run file when their values are used, so a
    large run opens without loading it. Obstacle cells of the fields are NaN."""
    import h5py
    import xarray as xr

    with h5py.File(run.path, "r", swmr=True) as f:
        names = [name for name in _FIELD_ATTRS if name in f]
    coords = {
        "t": ("t", run.t, {"long_name": "simulated time since the start of the run", "units": "seconds"}),
        "y": ("y", run.y, {"long_name": "cross-slope position (cell centre)", "units": "m"}),
        "x": ("x", run.x, {"long_name": "downslope position (cell centre)", "units": "m"}),
    }
    data = {name: xr.Variable(("t", "y", "x"), _lazy(run.path.resolve(), name, len(run), run.solid),
                              dict(_FIELD_ATTRS[name])) for name in names}
    for name, dims, values in (("solid", ("y", "x"), run.solid), ("inlet", ("t",), run.inlet)):
        long_name, meanings = _FLAGS[name]
        data[name] = xr.Variable(dims, values.astype(np.int8), {
            "long_name": long_name, "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": meanings})
    data["V_pa"] = xr.Variable("t", run.V_pa, {"long_name": DIAGNOSTIC_ATTRS["V_pa"][0], "units": "m s-1"})
    for name, series in run.diagnostics.items():
        long_name, units = DIAGNOSTIC_ATTRS.get(name, (f"diagnostic {name}", None))
        if name in data:
            if name == "V_pa" and np.array_equal(series, run.V_pa, equal_nan=True):
                continue  # the diagnostic V_pa repeats the per-frame series: stored once
            name, long_name = f"diagnostics_{name}", f"{long_name} (diagnostic)"
        attrs = {"long_name": long_name} | ({"units": units} if units else {})
        data[name] = xr.Variable("t", series, attrs)
    attrs = {
        "Conventions": "CF-1.8",
        "title": f"granflow run of scene {run.scene.name} ({run.solver} solver)",
        "source": f"granflow {granflow_version()}",
        "history": f"granflow {granflow_version()}: exported from the run file {run.path.name}",
        "granflow_solver": run.solver,
        "granflow_scene": run.scene.model_dump_json(),
        "granflow_config": json.dumps(run.config),
        "granflow_run_file": str(run.path),
        "comment": "chute frame: x downslope, y cross-slope, z normal to the bed; "
        f"inclination {run.scene.chute.inclination_deg} degrees; time t is simulated seconds "
        "from the start of the run (no calendar); obstacle cells of the fields are missing data",
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _char(attrs: dict) -> dict:
    """ASCII string attributes as fixed-length bytes: netCDF NC_CHAR, which every netCDF-C
    reader (VTK's among them) reads; h5netcdf writes str as NC_STRING, which VTK ignores
    (it then sees no time axis)."""
    return {k: np.bytes_(v.encode()) if isinstance(v, str) and v.isascii() else v for k, v in attrs.items()}


def write_netcdf(run: Run, path: str | Path) -> Path:
    """Write :func:`run_dataset` as netCDF-4 (h5netcdf engine, fields compressed per frame):
    CF-1.8 (no fill value on coordinates, NaN fill in obstacle cells, 0/1 flags)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = run_dataset(run)
    ny, nx = run.solid.shape
    encoding = {name: {"_FillValue": None} for name in ("t", "y", "x")}
    for name in ds.data_vars:
        if ds[name].dims == ("t", "y", "x"):
            encoding[name] = {"zlib": True, "complevel": 4, "chunksizes": (1, ny, nx),
                              "_FillValue": np.float32(np.nan)}
        elif ds[name].dtype.kind == "f" and not np.isnan(ds[name].values).any():
            encoding[name] = {"_FillValue": None}
    ds.attrs = _char(ds.attrs)
    for variable in ds.variables.values():
        variable.attrs = _char(variable.attrs)
    ds.to_netcdf(path, engine="h5netcdf", encoding=encoding)
    return path


def _cell_corners(centres: np.ndarray) -> np.ndarray:
    """Edges of uniform cells around ``centres`` (n,) -> (n + 1,)."""
    d = centres[1] - centres[0] if len(centres) > 1 else 1.0
    return np.concatenate([centres - d / 2, [centres[-1] + d / 2]])


def write_xdmf(run: Run, path: str | Path) -> Path:
    """Write h, u, v (m, m/s), the DEM's surface_height (m) and solid_fraction where the run
    has them, and the solid mask as cell data on the observation grid, one XDMF time step per
    frame; the heavy data go to an HDF5 file beside ``path`` (same stem)."""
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
        names = [name for name in _FIELD_ATTRS if name in f]
        for k, t in enumerate(run.t):
            cell_data = {name: [f[name][k].ravel()] for name in names}
            cell_data["solid"] = [solid]
            writer.write_data(float(t), cell_data=cell_data)
    return path


def _particle_frames(run: Run):
    """(k, snapshot) of every frame, each with positions, velocities and radii; ValueError
    when the run stored no particles, or a frame lacks them (a run cut short, an old file)."""
    if not run.has_particles:
        raise ValueError(f"{run.path} stores no particles (run the DEM with granflow run --particles)")
    for k in range(len(run)):
        snap = run.particle_snapshot(k)
        if snap is None:
            raise ValueError(f"{run.path} holds frame {k} but not its particles (a run cut short?)")
        if not {"velocities", "radii"} <= snap.keys():
            raise ValueError(f"{run.path} frame {k} has no particle velocities and radii "
                             "(written before they were stored): re-run with --particles")
        yield k, snap


def _top(positions: np.ndarray, floor: float) -> float:
    """The box top (m): the highest particle centre or ``floor``, rounded up to the mm."""
    return math.ceil(max(float(positions[:, 2].max()) if len(positions) else 0.0, floor) * 1e3) / 1e3


def write_particles_xyz(run: Run, path: str | Path) -> Path:
    """Write every stored particle snapshot into one extended XYZ file (a frame per run frame).

    Columns: species (``X``, ASE's symbol for a non-atom), position (m), radius (m), velocity
    (m/s); the comment line carries the time (s) and the domain as an open (non-periodic)
    cell from (x_min, y_min, 0) to (x_max, y_max, top). Raises ValueError when the run
    stored no particles, or no velocities and radii (older run files).
    """
    c = run.scene.chute
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as out:
        for k, snap in _particle_frames(run):
            pos = snap["positions"]
            lattice = np.diag([c.x_max - c.x_min, c.y_max - c.y_min, _top(pos, c.y_max - c.y_min)])
            origin = (c.x_min, c.y_min, 0.0)
            comment = (f'Lattice="{" ".join(f"{v:.9g}" for v in lattice.ravel())}" '
                       f'Origin="{" ".join(f"{v:.9g}" for v in origin)}" '
                       "Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3 "
                       f'Time={run.t[k]:.9g} pbc="F F F"')
            out.write(f"{len(pos)}\n{comment}\n")
            table = np.column_stack([pos, snap["radii"], snap["velocities"]])
            np.savetxt(out, table, fmt="X %.7e %.7e %.7e %.6e %.6e %.6e %.6e")
    return path


def write_particles_vtu(run: Run, pvd: str | Path) -> list[Path]:
    """The particles as a ParaView time series: one zlib-compressed VTU file per frame in the
    directory beside ``pvd`` of its stem (points with radius, m, and velocity, m/s), the
    ``.pvd`` collection naming each file with its time (s), and the chute bed, its side walls
    and the obstacles as surfaces in ``<stem>.geometry.vtu``. Returns [pvd, geometry]."""
    import meshio

    pvd = Path(pvd)
    frames = pvd.with_suffix("")
    frames.mkdir(parents=True, exist_ok=True)
    entries, top = [], 0.0
    for k, snap in _particle_frames(run):
        pos = snap["positions"]
        top = _top(pos, top)
        name = f"frame_{k:05d}.vtu"
        meshio.vtu.write(frames / name, meshio.Mesh(
            pos, [("vertex", np.arange(len(pos)).reshape(-1, 1))],
            point_data={"radius": snap["radii"], "velocity": snap["velocities"]}), compression="zlib")
        entries.append(f'    <DataSet timestep="{run.t[k]:.9g}" part="0" file="{frames.name}/{name}"/>')
    pvd.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                   "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    geometry = pvd.with_name(f"{pvd.stem.removesuffix('.particles')}.geometry.vtu")
    meshio.vtu.write(geometry, _geometry_mesh(run.scene, max(top, 0.01)), compression="zlib")
    return [pvd, geometry]


def _geometry_mesh(scene, height: float, segments: int = 64):
    """The bed (z = 0), the side walls (lateral "wall") and each obstacle (a cylinder of
    ``height`` m, ``segments`` facets, capped) as quads and triangles; cell data ``part``:
    0 bed, 1 walls, 2 + i obstacle i."""
    import meshio

    c = scene.chute
    points: list[list[float]] = []
    quads: list[list[int]] = []
    tris: list[list[int]] = []
    quad_part: list[int] = []
    tri_part: list[int] = []

    def quad(corners: list[tuple[float, float, float]], part: int) -> None:
        quads.append(list(range(len(points), len(points) + 4)))
        points.extend(corners)
        quad_part.append(part)

    quad([(c.x_min, c.y_min, 0.0), (c.x_max, c.y_min, 0.0), (c.x_max, c.y_max, 0.0), (c.x_min, c.y_max, 0.0)], 0)
    if c.lateral == "wall":
        for y in (c.y_min, c.y_max):
            quad([(c.x_min, y, 0.0), (c.x_max, y, 0.0), (c.x_max, y, height), (c.x_min, y, height)], 1)
    angle = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    for i, obstacle in enumerate(scene.obstacles):
        (cx, cy), r = obstacle.center, obstacle.radius
        ring = [(cx + r * math.cos(a), cy + r * math.sin(a)) for a in angle]
        for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True):
            quad([(x0, y0, 0.0), (x1, y1, 0.0), (x1, y1, height), (x0, y0, height)], 2 + i)
        centre = len(points)
        points.append((cx, cy, height))
        for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True):
            tris.append([centre, len(points), len(points) + 1])
            points.extend([(x0, y0, height), (x1, y1, height)])
            tri_part.append(2 + i)
    cells = [("quad", np.array(quads))] + ([("triangle", np.array(tris))] if tris else [])
    parts = [np.array(quad_part)] + ([np.array(tri_part)] if tris else [])
    return meshio.Mesh(np.array(points), cells, cell_data={"part": parts})


def export_run(run_path: str | Path, to: str, out: str | Path | None = None,
               particles: bool | None = None) -> list[Path]:
    """Export a run file to ``to`` (``netcdf`` or ``xdmf``); returns the files written.

    ``out`` defaults to the run file's path with the format's suffix (``RUN.nc``,
    ``RUN.fields.xdmf`` with its data in ``RUN.fields.h5``). ``particles`` also writes the
    particle snapshots beside ``out``, under its stem OUT: ``OUT.particles.xyz`` (extended
    XYZ) and the ParaView series ``OUT.particles.pvd`` (frames in ``OUT.particles/``) with
    ``OUT.geometry.vtu``; None writes them when the run has them.
    """
    from .runfile import read_run

    if to not in EXPORT_FORMATS:
        raise ValueError(f"to must be one of {sorted(EXPORT_FORMATS)}, got {to!r}")
    run = read_run(run_path)
    suffix = EXPORT_FORMATS[to]
    out = Path(out) if out else Path(run_path).with_suffix(suffix)
    if (particles or (particles is None and run.has_particles)) and not run.has_particles:
        raise ValueError(f"{run.path} stores no particles (run the DEM with granflow run --particles)")
    written = [write_netcdf(run, out) if to == "netcdf" else write_xdmf(run, out)]
    if to == "xdmf":
        written.append(written[0].with_suffix(".h5"))
    if particles or (particles is None and run.has_particles):
        stem = out.name.removesuffix(suffix) if out.name.endswith(suffix) else out.stem
        written.append(write_particles_xyz(run, out.with_name(f"{stem}.particles.xyz")))
        written += write_particles_vtu(run, out.with_name(f"{stem}.particles.pvd"))
    return written
