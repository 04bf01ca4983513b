"""The ``lammps`` solver kind: granflow's DEM scene run by LAMMPS over MPI ranks.

:mod:`.config` (knobs), :mod:`.translate` (the model as LAMMPS commands), :mod:`.process`
(LAMMPS driven through a pipe), :mod:`.feed` (granflow's inlet feeding LAMMPS),
:mod:`.particles` (gathered per-atom arrays for granflow's coarse-graining),
:mod:`.solver` (the Solver), :mod:`.batch` (export for clusters, import of dumps).
"""

from .config import LammpsConfig

__all__ = ["LammpsConfig"]
