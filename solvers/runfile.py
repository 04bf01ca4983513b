"""Run files: HDF5 (h5py) storage of a run's frames, written incrementally.

Layout (format "granflow-run", version 1)::

    /                attrs: format, format_version, solver, scene (JSON), config (JSON),
                            granflow_version, describe (JSON), hdf5_libver [newer files]
    /x (nx), /y (ny), /solid (ny, nx)
    /t (nt), /inlet (nt), /V_pa (nt)
    /h, /u, /v (nt, ny, nx) float32, chunked by frame, gzip-compressed
    /surface_height, /solid_fraction (nt, ny, nx) float32   [optional, the DEM's extra fields]
    /diagnostics/<name> (nt)
    /particles/positions, /particles/velocities (sum of n_k, 3) float32, /particles/radii
        (sum of n_k) float32, /particles/start (nt + 1)   [optional, DEM]
    /particles/ids (sum of n_k) int64, /particles/angular_velocities (sum of n_k, 3) float32
        [in /particles of newer files]

Each particle dataset carries ``units`` and ``long_name`` attributes (newer files). Files
with ``hdf5_libver = "v110"`` are written in the HDF5 1.10 file format (libver bounds
v110, v110, the lowest that keeps SWMR), which readers built on HDF5 1.10 and later (VTK's,
so ParaView's) decode; older files were written with ``libver="latest"`` (HDF5 2.0's
dataset layout messages, which HDF5 1.14 cannot read) and still read here.

Every appended frame is flushed, so a run killed midway leaves a readable file with
every finished frame; a run restarted from a checkpoint at time t reopens its file
(``resume_at=t``), drops the frames from t on and appends from there (a file whose writer
was killed is first made writable again, :func:`recover_killed_writer`). :func:`read_run`
opens a file as a :class:`Run`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .cf import granflow_version, run_dataset
from .observation import Observation
from .scene import Scene

__all__ = ["FORMAT", "FORMAT_VERSION", "LIBVER", "PARTICLE_ATTRS", "Run", "RunWriter", "file_libver",
           "read_run", "recover_killed_writer", "granflow_version"]

FORMAT = "granflow-run"
FORMAT_VERSION = 1
FIELDS = ("h", "u", "v")
PARTICLE_ARRAYS = {"positions": 3, "velocities": 3, "radii": 0, "ids": 0, "angular_velocities": 3}
"""Per-particle datasets of ``/particles`` and their row width (0: one value per particle);
``ids`` and ``angular_velocities`` are absent from older files."""
PARTICLE_ATTRS = {
    "positions": ("particle centre (x downslope, y cross-slope, z bed normal)", "m"),
    "velocities": ("particle velocity", "m s-1"),
    "radii": ("particle radius", "m"),
    "ids": ("persistent particle id (a particle keeps its id in every frame)", "1"),
    "angular_velocities": ("particle angular velocity (spin) about x, y, z", "rad s-1"),
}
"""(long_name, units) of each ``/particles`` dataset, stored as its attributes."""
LIBVER = ("v110", "v110")
"""HDF5 file-format bounds of new run files: the 1.10 format, SWMR's minimum, which
HDF5 1.10 to 2.0 readers decode (``libver="latest"`` under h5py's HDF5 2.0 writes layout
messages that HDF5 1.14, VTK's, refuses)."""
EXTRA_FIELDS = ("surface_height", "solid_fraction")
"""Optional per-frame fields of Observation (None for solvers without them)."""


def keep_frames(f: h5py.File, frames: int) -> None:
    """Cut every per-frame dataset of the open run file ``f`` to its first ``frames`` frames:
    the series, the fields (the DEM's extra fields too), the diagnostics and the particles."""
    per_frame = [f[name] for name in ("t", "inlet", "V_pa", *FIELDS, *EXTRA_FIELDS) if name in f]
    for ds in (*per_frame, *f["diagnostics"].values()):
        ds.resize((frames, *ds.shape[1:]))
    if "particles" in f:
        start = f["particles/start"]
        for name in PARTICLE_ARRAYS:
            if name in f["particles"]:
                ds = f["particles"][name]
                ds.resize((int(start[frames]), *ds.shape[1:]))
        start.resize((frames + 1,))


class RunWriter:
    """Append frames of one run to an HDF5 file; use as a context manager.

    ``diagnostic_names`` declares the per-frame diagnostics; ``particles`` adds the
    optional ``/particles`` group (frame k's positions are rows start[k]:start[k+1]); ``describe`` is stored as
    JSON in the root attributes (what the solver chose and why). The file is in SWMR
    mode, so readers may open it (``swmr=True``) while frames are being appended.
    """

    def __init__(self, path: str | Path, *, solver_kind: str, scene: Scene, config: Any,
                 x: np.ndarray, y: np.ndarray, solid: np.ndarray,
                 diagnostic_names: list[str], describe: Mapping[str, Any] | None = None,
                 particles: bool = False, extra_fields: tuple[str, ...] = (),
                 resume_at: float | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        unknown = set(extra_fields) - set(EXTRA_FIELDS)
        if unknown:
            raise ValueError(f"extra_fields {sorted(unknown)} must be among {EXTRA_FIELDS}")
        self._fields = FIELDS + tuple(extra_fields)
        if resume_at is not None and self.path.exists():
            self._reopen(solver_kind, float(resume_at), particles)
            return
        self._file = h5py.File(self.path, "w", libver=LIBVER)
        f = self._file
        f.attrs["hdf5_libver"] = LIBVER[1]
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["solver"] = solver_kind
        f.attrs["scene"] = scene.model_dump_json()
        f.attrs["config"] = config.model_dump_json() if hasattr(config, "model_dump_json") else json.dumps(config)
        f.attrs["granflow_version"] = granflow_version()
        f.attrs["describe"] = json.dumps(describe or {}, default=str)
        ny, nx = solid.shape
        f["x"] = np.asarray(x, dtype=np.float64)
        f["y"] = np.asarray(y, dtype=np.float64)
        f["solid"] = np.asarray(solid, dtype=bool)
        for name, dtype in (("t", np.float64), ("inlet", np.bool_), ("V_pa", np.float64)):
            f.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(256,))
        for name in self._fields:
            f.create_dataset(name, shape=(0, ny, nx), maxshape=(None, ny, nx), dtype=np.float32,
                             chunks=(1, ny, nx), compression="gzip", compression_opts=4,
                             shuffle=True)
        group = f.create_group("diagnostics")
        for name in diagnostic_names:
            group.create_dataset(name, shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,))
        if particles:
            part = f.create_group("particles")
            for name, width in PARTICLE_ARRAYS.items():
                shape = (0, width) if width else (0,)
                ds = part.create_dataset(name, shape=shape, maxshape=(None, *shape[1:]),
                                         dtype=np.int64 if name == "ids" else np.float32,
                                         chunks=(16384, *shape[1:]), compression="gzip",
                                         compression_opts=1, shuffle=name == "ids")
                ds.attrs["long_name"], ds.attrs["units"] = PARTICLE_ATTRS[name]
            part.create_dataset("start", data=np.zeros(1, dtype=np.int64), maxshape=(None,),
                                chunks=(256,))
        self._particles = tuple(PARTICLE_ARRAYS) if particles else ()
        self._nt = 0
        self._series = {name: f[name] for name in ("t", "inlet", "V_pa", *self._fields)}
        self._diagnostics = dict(group.items())
        self._file.swmr_mode = True

    def _reopen(self, solver_kind: str, t: float, particles: bool) -> None:
        """Open an existing run file and drop its frames at and after time t (s)."""
        try:
            f = self._file = h5py.File(self.path, "r+", libver=file_libver(self.path))
        except OSError as error:
            if "already open for write" not in str(error):
                raise
            recover_killed_writer(self.path)
            f = self._file = h5py.File(self.path, "r+", libver=file_libver(self.path))
        if f.attrs.get("format") != FORMAT or f.attrs.get("solver") != solver_kind:
            f.close()
            raise ValueError(f"{self.path} is not a granflow {solver_kind} run file to resume")
        missing = [n for n in self._fields if n not in f] + (
            ["particles"] if particles and "particles" not in f else [])
        if missing:
            f.close()
            raise ValueError(f"{self.path} has no {missing} to resume")
        keep = int(np.searchsorted(f["t"][:], t - 1e-9))
        self._particles = tuple(n for n in PARTICLE_ARRAYS if particles and n in f.get("particles", {}))
        self._series = {name: f[name] for name in ("t", "inlet", "V_pa", *self._fields)}
        self._diagnostics = dict(f["diagnostics"].items())
        keep_frames(f, keep)
        self._nt = keep
        f.flush()
        f.swmr_mode = True

    @property
    def frames(self) -> int:
        """Number of frames written."""
        return self._nt

    def append(self, obs: Observation, diagnostics: Mapping[str, float],
               positions: np.ndarray | None = None, velocities: np.ndarray | None = None,
               radii: np.ndarray | None = None, ids: np.ndarray | None = None,
               angular_velocities: np.ndarray | None = None) -> None:
        """Write one frame and flush; a file with particles also takes their positions (n, 3), m,
        velocities (n, 3), m/s, radii (n,), m, persistent ids (n,) and angular velocities
        (n, 3), rad/s (a file resumed from before ids and spin were stored ignores those two)."""
        k, series = self._nt, self._series
        unknown = diagnostics.keys() - self._diagnostics.keys()
        if unknown:
            raise ValueError(f"diagnostics {sorted(unknown)} were not declared when the file was opened")
        for name, value in (("t", obs.t), ("inlet", obs.inlet), ("V_pa", obs.V_pa)):
            series[name].resize((k + 1,))
            series[name][k] = value
        for name in self._fields:
            ds = series[name]
            ds.resize((k + 1, *ds.shape[1:]))
            ds[k] = getattr(obs, name).astype(np.float32)
        for name, ds in self._diagnostics.items():
            ds.resize((k + 1,))
            ds[k] = float(diagnostics.get(name, math.nan))
        if self._particles:
            given = {"positions": positions, "velocities": velocities, "radii": radii, "ids": ids,
                     "angular_velocities": angular_velocities}
            arrays = {name: given[name] for name in self._particles}
            missing = [name for name, a in arrays.items() if a is None]
            if missing:
                raise ValueError(f"this run file stores particles: pass {', '.join(missing)} with every frame")
            if {len(a) for a in arrays.values()} != {len(positions)}:
                raise ValueError(f"{', '.join(arrays)} must hold the same particles")
            start = self._file["particles/start"]
            first = int(start[k])
            for name, a in arrays.items():
                ds = self._file["particles"][name]
                ds.resize((first + len(a), *ds.shape[1:]))
                ds[first:] = np.asarray(a, dtype=ds.dtype)
            start.resize((k + 2,))
            start[k + 1] = first + len(positions)
        self._nt = k + 1
        self._file.flush()

    def close(self) -> None:
        if self._file.id.valid:
            self._file.close()

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def recover_killed_writer(path: str | Path) -> None:
    """Make a run file whose writer was killed writable again.

    A writer killed in SWMR mode leaves the file flagged as open for writing, and HDF5
    refuses to open it again for writing (h5clear's job, not shipped with h5py). SWMR keeps
    the file consistent for readers at every flush, so what a SWMR reader sees (every
    finished frame) is copied, layout and attributes included, into a fresh file that
    replaces it.
    """
    path = Path(path)
    fresh = path.with_name(path.name + ".recovering")
    with h5py.File(path, "r", swmr=True) as src, \
            h5py.File(fresh, "w", libver=file_libver(path)) as dst:
        dst.attrs.update(src.attrs)
        for name in src:
            src.copy(src[name], dst, name=name)
    fresh.replace(path)


def file_libver(path: str | Path) -> tuple[str, str] | str:
    """The HDF5 format bounds a run file was written with, for writers that extend or copy it:
    :data:`LIBVER` for files that say so (``hdf5_libver``), ``"latest"`` for older ones."""
    with h5py.File(path, "r", swmr=True) as f:
        return LIBVER if f.attrs.get("hdf5_libver") == LIBVER[1] else "latest"


@dataclass
class Run:
    """A run file read into memory (small runs) or indexed lazily by frame."""

    path: Path
    solver: str
    scene: Scene
    config: dict[str, Any]
    describe: dict[str, Any]
    x: np.ndarray
    y: np.ndarray
    solid: np.ndarray
    t: np.ndarray
    inlet: np.ndarray
    V_pa: np.ndarray
    diagnostics: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.t)

    def frame(self, k: int) -> Observation:
        """Frame ``k`` (negative counts from the end) as an Observation."""
        k = range(len(self))[k]
        with h5py.File(self.path, "r", swmr=True) as f:
            h, u, v = (f[name][k].astype(np.float64) for name in FIELDS)
            extra = {name: f[name][k].astype(np.float64) for name in EXTRA_FIELDS if name in f}
        return Observation(t=float(self.t[k]), h=h, u=u, v=v, V_pa=float(self.V_pa[k]),
                           x=self.x, y=self.y, solid=self.solid, inlet=bool(self.inlet[k]),
                           **extra)

    def frames(self) -> Iterator[Observation]:
        """Every frame in time order."""
        for k in range(len(self)):
            yield self.frame(k)

    def particles(self, k: int) -> np.ndarray | None:
        """Particle positions (n, 3) of frame ``k``, m, or None when the run stored none."""
        snapshot = self.particle_snapshot(k)
        return None if snapshot is None else snapshot["positions"]

    def particle_snapshot(self, k: int) -> dict[str, np.ndarray] | None:
        """Frame ``k``'s particles: positions (n, 3), m, and, in files that store them,
        velocities (n, 3), m/s, radii (n,), m, ids (n,) int64 and angular_velocities (n, 3),
        rad/s; None when the run stored no particles."""
        k = range(len(self))[k]
        with h5py.File(self.path, "r", swmr=True) as f:
            if "particles" not in f or f["particles/start"].shape[0] < k + 2:
                return None
            a, b = f["particles/start"][k:k + 2]
            return {name: f["particles"][name][a:b].astype(np.int64 if name == "ids" else np.float64)
                    for name in PARTICLE_ARRAYS if name in f["particles"]}

    @property
    def has_particles(self) -> bool:
        """Whether the run stored particles (``granflow run --particles``)."""
        with h5py.File(self.path, "r", swmr=True) as f:
            return "particles" in f

    def to_xarray(self):
        """The run as an :class:`xarray.Dataset` with CF names, units and coordinates.

        Coordinates x, y (m, cell centres) and t (seconds); variables h, u, v (t, y, x; the
        DEM's surface_height and solid_fraction too), obstacle cells NaN; V_pa and inlet (t),
        every diagnostic (t), the solid flag and the obstacle area fraction (y, x); the scene,
        solver and config in the attributes. Lazy: the fields are read from the file when used. See :mod:`solvers.cf`.
        """
        return run_dataset(self)

    def index_at(self, t: float) -> int:
        """Index of the frame nearest to time t (s)."""
        return int(np.argmin(np.abs(self.t - t)))

    def diagnostics_at(self, k: int) -> dict[str, float]:
        return {name: float(series[k]) for name, series in self.diagnostics.items()}


def read_run(path: str | Path) -> Run:
    """Open a granflow run file; raises ValueError if it is not one."""
    path = Path(path)
    with h5py.File(path, "r", swmr=True) as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is not a granflow run file (format attribute missing)")
        nt = f["t"].shape[0]
        return Run(
            path=path,
            solver=str(f.attrs["solver"]),
            scene=Scene.model_validate_json(f.attrs["scene"]),
            config=json.loads(f.attrs["config"]),
            describe=json.loads(f.attrs.get("describe", "{}")),
            x=f["x"][:], y=f["y"][:], solid=f["solid"][:].astype(bool),
            t=f["t"][:nt], inlet=f["inlet"][:nt].astype(bool), V_pa=f["V_pa"][:nt],
            diagnostics={name: ds[:nt] for name, ds in f["diagnostics"].items()},
        )
