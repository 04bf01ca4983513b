"""Run files in the formats of the field: xarray / netCDF, XDMF for ParaView, extended XYZ for OVITO.

* :func:`write_netcdf`: the lazy CF dataset of :func:`solvers.cf.run_dataset` (also
  ``Run.to_xarray()``: CF names, units and coordinates, obstacle cells missing, NaN)
  stored as CF-1.8 netCDF-4 (h5netcdf).
* :func:`write_xdmf`: XDMF 3 + HDF5 of h, u, v, the solid mask and the obstacle area
  fraction on the quadrilateral cells of the observation grid, one time step per frame
  (the fields as virtual datasets into the run file where its format allows), which
  ParaView opens with its XDMF readers and meshio with its time-series reader.
* :func:`write_particles_xyz`: the particle snapshots of a DEM run stored with
  ``--particles``, as one multi-frame extended XYZ file (positions, ids, radius, velocity,
  spin; OVITO and ASE read it); :func:`write_particles_vtu`: the same as a ParaView time
  series (a compressed VTU file per frame and a ``.pvd`` collection) with the chute and
  the obstacles (any shape) as a geometry file.

Everything is in SI units in the chute frame (x downslope, y cross-slope, z bed normal).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .cf import DIAGNOSTIC_ATTRS, FIELD_ATTRS, cell_edges, obstacle_area_fraction, run_dataset
from .runfile import LIBVER, Run, file_libver, read_run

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


def _xdmf_item(ref: str, dims: tuple[int, ...], kind: str, precision: int) -> str:
    return (f'<DataItem DataType="{kind}" Dimensions="{" ".join(map(str, dims))}" Format="HDF" '
            f'Precision="{precision}">{ref}</DataItem>')


def write_xdmf(run: Run, path: str | Path) -> Path:
    """Write h, u, v (m, m/s), the DEM's surface_height (m) and solid_fraction where the run
    has them, the solid mask and the obstacle area fraction as cell data on the quadrilateral
    cells of the observation grid (z = 0), one XDMF time step per frame.

    The XDMF's HDF5 file beside ``path`` (same stem) holds the mesh and the two static
    fields; the per-frame fields are HDF5 virtual datasets pointing into the run file's
    ``/h[k]``, ``/u[k]``... (the source named relative to the data file, so the three files
    move together) for run files in the HDF5 1.10 format (``hdf5_libver``); older run files,
    which HDF5 1.14 readers cannot decode, have their fields copied (compressed)."""
    import h5py

    path = Path(path).resolve()
    heavy = path.with_suffix(".h5")
    source = run.path.resolve()
    if heavy == source:
        raise ValueError(f"the XDMF data file {heavy} would overwrite the run file: choose another name")
    path.parent.mkdir(parents=True, exist_ok=True)
    xe, ye = cell_edges(run.x), cell_edges(run.y)
    ny, nx = run.solid.shape
    gx, gy = np.meshgrid(xe, ye)
    points = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    corner = (np.arange(ny)[:, None] * (nx + 1) + np.arange(nx)[None, :]).ravel()
    quads = np.column_stack([corner, corner + 1, corner + nx + 2, corner + nx + 1])
    linked = file_libver(source) == LIBVER
    with h5py.File(source, "r", swmr=True) as src, h5py.File(heavy, "w", libver=LIBVER) as dst:
        names = [name for name in FIELD_ATTRS if name in src]
        for name, data in (("points", points), ("quads", quads.astype(np.int64)),
                           ("solid", run.solid.astype(np.int8).ravel()),
                           ("obstacle_area_fraction", obstacle_area_fraction(run).ravel())):
            dst.create_dataset(name, data=data, compression="gzip", compression_opts=4, shuffle=True)
        for name in names:
            group = dst.create_group(name)
            for k in range(len(run)):
                if linked:
                    layout = h5py.VirtualLayout(shape=(ny * nx,), dtype=np.float32)
                    layout[:] = h5py.VirtualSource(os.path.relpath(source, heavy.parent), name,
                                                   shape=src[name].shape)[k, :, :]
                    group.create_virtual_dataset(str(k), layout)
                else:
                    group.create_dataset(str(k), data=src[name][k].ravel(), compression="gzip",
                                         compression_opts=4, shuffle=True)
    ref = heavy.name
    static = (_xdmf_attribute("solid", _xdmf_item(f"{ref}:/solid", (ny * nx,), "Int", 1))
              + _xdmf_attribute("obstacle_area_fraction",
                                _xdmf_item(f"{ref}:/obstacle_area_fraction", (ny * nx,), "Float", 8)))
    mesh = (f'<Geometry GeometryType="XYZ">{_xdmf_item(f"{ref}:/points", points.shape, "Float", 8)}</Geometry>'
            f'<Topology TopologyType="Quadrilateral" NumberOfElements="{len(quads)}">'
            f'{_xdmf_item(f"{ref}:/quads", quads.shape, "Int", 8)}</Topology>')
    shared = ('<xi:include xpointer="xpointer(//Grid[@Name=&quot;frame_0&quot;]'
              '/*[self::Topology or self::Geometry])"/>')
    steps = "".join(
        f'<Grid Name="frame_{k}" GridType="Uniform">{mesh if k == 0 else shared}<Time Value="{float(t)!r}"/>'
        + "".join(_xdmf_attribute(name, _xdmf_item(f"{ref}:/{name}/{k}", (ny * nx,), "Float", 4))
                  for name in names) + static + "</Grid>"
        for k, t in enumerate(run.t))
    path.write_text(
        '<?xml version="1.0"?>\n<Xdmf xmlns:xi="http://www.w3.org/2001/XInclude" Version="3.0"><Domain>'
        f'<Grid Name="frames" GridType="Collection" CollectionType="Temporal">{steps}</Grid>'
        "</Domain></Xdmf>\n")
    return path


def _xdmf_attribute(name: str, item: str) -> str:
    return f'<Attribute Name="{name}" AttributeType="Scalar" Center="Cell">{item}</Attribute>'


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


_XYZ_COLUMNS = (("ids", "id:I:1", "%d"), ("radii", "radius:R:1", "%.6e"), ("velocities", "velo:R:3", "%.6e %.6e %.6e"),
                ("angular_velocities", "omega:R:3", "%.6e %.6e %.6e"))
"""Extended XYZ columns after species and position: snapshot key, property and format
(``id`` and ``omega`` only for run files that store ids and spin)."""


def write_particles_xyz(run: Run, path: str | Path) -> Path:
    """Write every stored particle snapshot into one extended XYZ file (a frame per run frame).

    Columns: species (``X``, ASE's symbol for a non-atom), position (m), the persistent id
    (``id``), radius (m), velocity (m/s) and angular velocity (``omega``, rad/s), id and
    omega where the run file stores them; the comment line carries the time (s) and the
    domain as an open (non-periodic) cell from (x_min, y_min, 0) to (x_max, y_max, top).
    Raises ValueError when the run stored no particles, or no velocities and radii (older
    run files).
    """
    c = run.scene.chute
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as out:
        for k, snap in _particle_frames(run):
            pos = snap["positions"]
            columns = [col for col in _XYZ_COLUMNS if col[0] in snap]
            lattice = np.diag([c.x_max - c.x_min, c.y_max - c.y_min, _top(pos, c.y_max - c.y_min)])
            origin = (c.x_min, c.y_min, 0.0)
            comment = (f'Lattice="{" ".join(f"{v:.9g}" for v in lattice.ravel())}" '
                       f'Origin="{" ".join(f"{v:.9g}" for v in origin)}" '
                       f"Properties=species:S:1:pos:R:3:{':'.join(prop for _, prop, _ in columns)} "
                       f'Time={run.t[k]:.9g} pbc="F F F"')
            out.write(f"{len(pos)}\n{comment}\n")
            table = np.column_stack([pos] + [snap[key] for key, _, _ in columns])
            np.savetxt(out, table, fmt=" ".join(["X %.7e %.7e %.7e"] + [fmt for _, _, fmt in columns]))
    return path


_VTU_ARRAYS = {"ids": "id", "radii": "radius", "velocities": "velocity", "angular_velocities": "angular_velocity"}
"""Snapshot key -> point-data name in the ParaView particle files."""


def write_particles_vtu(run: Run, pvd: str | Path) -> list[Path]:
    """The particles as a ParaView time series: one zlib-compressed VTU file per frame in the
    directory beside ``pvd`` of its stem (points with ``id``, ``radius``, m, ``velocity``,
    m/s, and ``angular_velocity``, rad/s; id and spin where the run file stores them), the
    ``.pvd`` collection naming each file with its time (s), and the chute bed, its side walls
    and the obstacles (any shape) as surfaces in ``<stem>.geometry.vtu``. Returns [pvd, geometry]."""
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
            point_data={label: snap[key] for key, label in _VTU_ARRAYS.items() if key in snap}),
            compression="zlib")
        entries.append(f'    <DataSet timestep="{run.t[k]:.9g}" part="0" file="{frames.name}/{name}"/>')
    pvd.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                   "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    geometry = pvd.with_name(f"{pvd.stem.removesuffix('.particles')}.geometry.vtu")
    meshio.vtu.write(geometry, _geometry_mesh(run.scene, max(top, 0.01)), compression="zlib")
    return [pvd, geometry]


def _geometry_mesh(scene, height: float, segments: int = 64):
    """The bed (z = 0), the side walls (lateral "wall") and each obstacle as a prism of
    ``height`` m over its cross-section (:func:`solvers.geometry.outline`: a polygon's
    vertices, a cylinder's circle at ``segments`` points): a quad per side face and the top
    cap as one polygon cell; cell data ``part``: 0 bed, 1 walls, 2 + i obstacle i."""
    import meshio

    from .geometry import outline

    c = scene.chute
    points: list[tuple[float, float, float]] = []
    quads: list[list[int]] = []
    quad_part: list[int] = []
    caps: list[tuple[list[int], int]] = []

    def quad(corners: list[tuple[float, float, float]], part: int) -> None:
        quads.append(list(range(len(points), len(points) + 4)))
        points.extend(corners)
        quad_part.append(part)

    quad([(c.x_min, c.y_min, 0.0), (c.x_max, c.y_min, 0.0), (c.x_max, c.y_max, 0.0), (c.x_min, c.y_max, 0.0)], 0)
    if c.lateral == "wall":
        for y in (c.y_min, c.y_max):
            quad([(c.x_min, y, 0.0), (c.x_max, y, 0.0), (c.x_max, y, height), (c.x_min, y, height)], 1)
    for i, obstacle in enumerate(scene.obstacles):
        ring = [(float(x), float(y)) for x, y in outline(obstacle, segments)]
        for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True):
            quad([(x0, y0, 0.0), (x1, y1, 0.0), (x1, y1, height), (x0, y0, height)], 2 + i)
        caps.append((list(range(len(points), len(points) + len(ring) - 1)), 2 + i))
        points.extend((x, y, height) for x, y in ring[:-1])
    cells = [("quad", np.array(quads))] + [("polygon", np.array([cap])) for cap, _ in caps]
    parts = [np.array(quad_part)] + [np.array([part]) for _, part in caps]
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
