"""The CF view of a run: a lazy :class:`xarray.Dataset` with CF-1.8 names, units and coordinates.

:func:`run_dataset` (also ``Run.to_xarray()``) reads a run file's frames on demand;
:mod:`solvers.export` stores it as netCDF. This module imports neither the run files nor
the exports (both import it), and takes the run by its attributes (``path``, ``t``, ``x``,
``y``, ``solid``, ``inlet``, ``V_pa``, ``diagnostics``, ``scene``, ``solver``, ``config``).
Everything is in SI units in the chute frame (x downslope, y cross-slope, z bed normal).
"""

from __future__ import annotations

import functools
import json
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DIAGNOSTIC_ATTRS", "FIELD_ATTRS", "OBSTACLE_FRACTION_ATTRS", "cell_edges", "granflow_version",
           "obstacle_area_fraction", "run_dataset"]


def granflow_version() -> str:
    """The installed granflow's version ("unknown" when it is not installed)."""
    try:
        return version("granflow")
    except PackageNotFoundError:
        return "unknown"


FIELD_ATTRS = {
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
OBSTACLE_FRACTION_ATTRS = {"long_name": "area fraction of the cell inside the obstacles", "units": "1"}
"""Attributes of :func:`obstacle_area_fraction` in the exports."""
_FLAGS = {
    "solid": ("obstacle cell mask", "flow_cell obstacle_cell"),
    "inlet": ("inlet state", "closed open"),
}
"""(long_name, flag_meanings) of the 0/1 flag variables (CF 3.5 flags)."""


def cell_edges(centres: np.ndarray) -> np.ndarray:
    """Edges of uniform cells around ``centres`` (n,) -> (n + 1,), m."""
    d = centres[1] - centres[0] if len(centres) > 1 else 1.0
    return np.concatenate([centres - d / 2, [centres[-1] + d / 2]])


def obstacle_area_fraction(run: Any) -> np.ndarray:
    """Fraction (ny, nx) of each observation cell's area inside the scene's obstacles, any
    shape (:func:`solvers.geometry.solid_area`: exact for polygons)."""
    from .geometry import solid_area

    xe, ye = cell_edges(run.x), cell_edges(run.y)
    return solid_area(xe, ye, run.scene) / np.outer(np.diff(ye), np.diff(xe))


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


def run_dataset(run: Any):
    """The run as an :class:`xarray.Dataset` (see the module docstring).

    Lazy: the per-frame fields are read from the run file when their values are used, so a
    large run opens without loading it. Obstacle cells of the fields are NaN."""
    import h5py
    import xarray as xr

    with h5py.File(run.path, "r", swmr=True) as f:
        names = [name for name in FIELD_ATTRS if name in f]
    coords = {
        "t": ("t", run.t, {"long_name": "simulated time since the start of the run", "units": "seconds"}),
        "y": ("y", run.y, {"long_name": "cross-slope position (cell centre)", "units": "m"}),
        "x": ("x", run.x, {"long_name": "downslope position (cell centre)", "units": "m"}),
    }
    data = {name: xr.Variable(("t", "y", "x"), _lazy(run.path.resolve(), name, len(run), run.solid),
                              dict(FIELD_ATTRS[name])) for name in names}
    for name, dims, values in (("solid", ("y", "x"), run.solid), ("inlet", ("t",), run.inlet)):
        long_name, meanings = _FLAGS[name]
        data[name] = xr.Variable(dims, values.astype(np.int8), {
            "long_name": long_name, "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": meanings})
    data["obstacle_area_fraction"] = xr.Variable(("y", "x"), obstacle_area_fraction(run), dict(OBSTACLE_FRACTION_ATTRS))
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
