"""Checkpoints of a DEM run: its whole dynamic state in one HDF5 file, for restarts that
continue bit for bit as if the run had never stopped.

Layout (format "granflow-dem-checkpoint", version 2)::

    /                attrs: format, format_version, scene (JSON), config (JSON),
                            granflow_version, run_file, t, inlet_on
    /system          attrs: t, inlet_on, capacity
    /system/particles/<field>   the particle arrays of the slots in use (solvers.dem.fields)
    /system/pairs/<field>       the half Verlet list with its contact history
    /system/counters, /system/floats, /system/rng
    /system/inlet/phase, /system/inlet/owed, /system/inlet/blocked   the inlet conveyor

The state is what :meth:`DEMSolver.state` returns; a checkpoint is written to a temporary
file beside the target and renamed over it, so a run killed while writing leaves the
previous checkpoint intact.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..runfile import granflow_version
from ..scene import Scene
from .config import DEMConfig
from .solver import DEMSolver

__all__ = ["Checkpointer", "FORMAT", "FORMAT_VERSION", "load_checkpoint",
           "read_checkpoint_info", "save_checkpoint"]

FORMAT = "granflow-dem-checkpoint"
FORMAT_VERSION = 2


def _write(group: h5py.Group, state: dict[str, Any]) -> None:
    """Nested dicts as groups, arrays as datasets, scalars as attributes."""
    for name, value in state.items():
        if isinstance(value, dict):
            _write(group.create_group(name), value)
        elif isinstance(value, np.ndarray):
            packed = {"compression": "gzip", "compression_opts": 1, "shuffle": True} if value.size >= 64 else {}
            group.create_dataset(name, data=value, **packed)
        else:
            group.attrs[name] = value


def _read(group: h5py.Group) -> dict[str, Any]:
    """The inverse of :func:`_write`."""
    state: dict[str, Any] = {name: value.item() if hasattr(value, "item") else value
                             for name, value in group.attrs.items()}
    for name, item in group.items():
        state[name] = _read(item) if isinstance(item, h5py.Group) else item[()]
    return state


def save_checkpoint(solver: DEMSolver, path: str | Path, *, run_file: str | Path | None = None) -> Path:
    """Write ``solver``'s state to ``path`` (HDF5); ``run_file`` records the run file whose
    frames the run was writing, so ``granflow run --resume`` continues it. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = solver.state()
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["scene"] = solver.scene.model_dump_json()
        f.attrs["config"] = solver.config.model_dump_json()
        f.attrs["granflow_version"] = granflow_version()
        f.attrs["run_file"] = "" if run_file is None else str(run_file)
        _write(f, state)
    os.replace(tmp, path)
    return path


def _open(path: str | Path) -> h5py.File:
    f = h5py.File(path, "r")
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise ValueError(f"{path} is not a granflow DEM checkpoint (format attribute missing)")
    if int(f.attrs["format_version"]) != FORMAT_VERSION:
        version = int(f.attrs["format_version"])
        f.close()
        raise ValueError(f"{path} is checkpoint format version {version}; this granflow "
                         f"reads version {FORMAT_VERSION}")
    return f


def read_checkpoint_info(path: str | Path) -> dict[str, Any]:
    """Scene, config, time and run file of a checkpoint, without its arrays."""
    with _open(path) as f:
        return {"scene": Scene.model_validate_json(f.attrs["scene"]),
                "config": DEMConfig.model_validate_json(f.attrs["config"]),
                "t": float(f.attrs["t"]), "run_file": str(f.attrs["run_file"]) or None}


def load_checkpoint(path: str | Path) -> DEMSolver:
    """A DEM solver of the checkpoint's scene and config, in the checkpoint's state."""
    with _open(path) as f:
        scene = Scene.model_validate_json(f.attrs["scene"])
        config = DEMConfig.model_validate(json.loads(f.attrs["config"]))
        state = _read(f)
    solver = DEMSolver(scene, config)
    solver.reset()
    solver.restore(state)
    return solver


class Checkpointer:
    """An ``on_frame`` callback for :func:`solvers.run.run_to_file` that saves a checkpoint
    of ``solver`` to ``path`` once ``interval`` simulated seconds have passed since the
    last one (after the frame is on disk, so a resume rewrites no finished frame)."""

    def __init__(self, solver: DEMSolver, path: str | Path, interval: float,
                 run_file: str | Path | None = None):
        if solver.kind != "dem":
            raise ValueError(f"checkpoints are a DEM feature; the {solver.kind} solver has none")
        if not (np.isfinite(interval) and interval > 0):
            raise ValueError(f"checkpoint interval must be a number of seconds > 0, got {interval}")
        self.solver, self.path, self.interval, self.run_file = solver, Path(path), interval, run_file
        self._due = solver.t + interval
        self.saved = 0
        """Checkpoints written so far."""

    def __call__(self, k: int, obs, diagnostics) -> None:
        if obs.t >= self._due - 1e-9:
            save_checkpoint(self.solver, self.path, run_file=self.run_file)
            self._due = obs.t + self.interval
            self.saved += 1
