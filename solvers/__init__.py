"""granflow solvers: the scene schema, the continuum and DEM solvers, diagnostics and run files."""

import os

# When numba's parallel kernels run on GNU OpenMP (NUMBA_THREADING_LAYER=omp, or no TBB;
# granflow's default is TBB, see use_fork_safe_layer below), its idle threads spin between parallel
# regions; on shared cores that spinning stalls every kernel launch (measured here: 15x
# slower on 2 threads). Threads that sleep when idle cost microseconds per launch
# instead. Set before the OpenMP runtime starts; a value the user set wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .base import SOLVER_KINDS, Solver, config_model, make_solver
from .errors import GranflowError, SolverDivergedError, StabilityLimitError
from .observation import Observation
from .presets import PRESETS, preset
from .runfile import Run, RunWriter, read_run
from .scene import (
    Chute,
    CoulombFriction,
    Inlet,
    InletSwitch,
    Material,
    MaterialBlock,
    MuIbFriction,
    Obstacle,
    PouliquenFriction,
    Scene,
    load_scene,
)
from .threading_layer import use_fork_safe_layer

# TBB instead of GNU OpenMP, so that processes forked after a parallel kernel ran (e.g.
# gymnasium's async vector envs) can run kernels too; see solvers/threading_layer.py.
use_fork_safe_layer()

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
    "PouliquenFriction",
    "Run",
    "RunWriter",
    "Scene",
    "Solver",
    "SolverDivergedError",
    "StabilityLimitError",
    "config_model",
    "load_scene",
    "make_solver",
    "preset",
    "read_run",
]
