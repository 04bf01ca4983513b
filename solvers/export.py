"""Run files in the formats of the field: xarray / netCDF, XDMF for ParaView, extended XYZ for OVITO.

* :func:`write_netcdf`: the lazy CF dataset of :func:`solvers.cf.run_dataset` (also
  ``Run.to_xarray()``: CF names, units and coordinates, obstacle cells missing, NaN)
  stored as CF-1.8 netCDF-4 (h5netcdf).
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
import math
from pathlib import Path

import numpy as np

from .cf import DIAGNOSTIC_ATTRS, FIELD_ATTRS, run_dataset
from .runfile import Run, read_run

__all__ = ["EXPORT_FORMATS", "DIAGNOSTIC_ATTRS", "export_run", "run_dataset", "write_netcdf",
           "write_particles_vtu", "write_particles_xyz", "write_xdmf"]

EXPORT_FORMATS = {"netcdf": ".nc", "xdmf": ".fields.xdmf"}
"""Field formats of :func:`export_run` and their file suffix."""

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
        names = [name for name in FIELD_ATTRS if name in f]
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
