"""granflow solvers: the scene schema, the continuum and DEM solvers, diagnostics and run files.

Run files (``Run``, ``RunWriter``, ``read_run``) load h5py on first use, so the scene
schema and the solver registry import without it.
"""

import os

# When numba's parallel kernels run on GNU OpenMP (NUMBA_THREADING_LAYER=omp, or no TBB;
# granflow's default is TBB, see use_fork_safe_layer below), its idle threads spin between parallel
# regions; on shared cores that spinning stalls every kernel launch (measured here: 15x
# slower on 2 threads). Threads that sleep when idle cost microseconds per launch
# instead. Set before the OpenMP runtime starts; a value the user set wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from . import kernel_cache
from .base import Solver
from .errors import GranflowError, SceneNotSupportedError, SolverDivergedError, SolverStopped, StabilityLimitError
from .observation import Observation
from .presets import PRESETS, load_scene, preset
from .registry import SOLVER_KINDS, config_model, estimate_cost, make_solver
from .scene import (
    Chute,
    CoulombFriction,
    Inlet,
    InletSwitch,
    Material,
    MaterialBlock,
    MuIbFriction,
    Obstacle,
    Polygon,
    PouliquenFriction,
    Scene,
)
from .threading_layer import use_fork_safe_layer

# numba's cache sees a kernel's own file only (solvers/kernel_cache.py): before any kernel
# loads, drop the cache when any kernel source changed
kernel_cache.refresh()

# TBB instead of GNU OpenMP, so that processes forked after a parallel kernel ran (e.g.
# gymnasium's async vector envs) can run kernels too; see solvers/threading_layer.py.
use_fork_safe_layer()

_RUN_FILES = ("Run", "RunWriter", "read_run")


def __getattr__(name: str):
    if name in _RUN_FILES:
        from . import runfile

        return getattr(runfile, name)
    raise AttributeError(f"module 'solvers' has no attribute {name!r}")


__all__ = [
    "PRESETS",
    "SOLVER_KINDS",
    "Chute",
    "CoulombFriction",
    "GranflowError",
    "Inlet",
    "InletSwitch",
    "Material",
    "MaterialBlock",
    "MuIbFriction",
    "Observation",
    "Obstacle",
    "Polygon",
    "PouliquenFriction",
    "Run",
    "RunWriter",
    "Scene",
    "SceneNotSupportedError",
    "Solver",
    "SolverDivergedError",
    "SolverStopped",
    "StabilityLimitError",
    "config_model",
    "estimate_cost",
    "load_scene",
    "make_solver",
    "preset",
    "read_run",
]
