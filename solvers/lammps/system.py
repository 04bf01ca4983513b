"""``LammpsSystem``: explicit particles, walls and gravity advanced by LAMMPS.

The LAMMPS counterpart of :class:`solvers.dem.ParticleSystem`: a
:class:`~solvers.lammps.translate.LammpsModel` (contact law, walls, box, gravity, inlet
zone) in a :class:`~solvers.lammps.process.LammpsProcess`, particles added by id, runs of
whole steps, state gathered back as arrays. The scene solver (:mod:`solvers.lammps.solver`)
builds on it, and so do the single-contact checks.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .process import LammpsError, LammpsProcess
from .translate import ZONE_GROUP, LammpsModel, atoms_data

__all__ = ["LammpsSystem"]


class LammpsSystem:
    """One LAMMPS run of ``model`` with time step ``dt`` (s), started with ``argv``, or
    written as a script by ``process`` (a :class:`~solvers.lammps.batch.ScriptRecorder`)."""

    def __init__(self, model: LammpsModel, dt: float, argv: Sequence[str] = (), process=None):
        self.model = model
        self.dt = float(dt)
        self.process = process if process is not None else LammpsProcess(argv)
        self.step = 0
        self.n_added = 0
        self.process.run(model.setup_commands(self.dt))
        self._batches = 0

    def add(self, ids, pos, vel, omg, rad) -> None:
        """Insert particles (ids >= 1, unique); all must lie inside the box."""
        n = len(ids)
        if n == 0:
            return
        self._batches += 1
        path = self.process.write_file(f"add{self._batches % 2}.data",
                                       atoms_data(ids, pos, vel, omg, rad,
                                                  self.model.material.density, self.model.box))
        self.process.run([f"read_data {path} add merge"])
        self.n_added += n

    def count(self) -> int:
        """Atoms LAMMPS holds now."""
        out = self.process.run(["print 'granflow count $(count(all))'"])
        return int(float(next(ln.split()[-1] for ln in out if ln.startswith("granflow count"))))

    def run(self, steps: int, dt: float | None = None, balance: bool = False) -> None:
        """Take ``steps`` steps of ``dt`` (default the system's dt)."""
        if steps <= 0:
            return
        cmds = []
        if dt is not None and dt != self.dt:
            self.dt = float(dt)
            cmds.append(f"timestep {self.dt:.17g}")
        if balance and self.model.ranks > 1:
            # reneighbour first: atoms past the outflow are dropped (lost ignore) before
            # balance migrates atoms, which refuses to lose any
            cmds += ["run 0 post no", "balance 1.05 shift xy 10 1.02"]
        cmds.append(f"run {int(steps)} post no")
        self.process.run(cmds)
        self.step += int(steps)

    def trace(self, steps: int, expressions: Sequence[str]) -> np.ndarray:
        """Run ``steps`` steps printing the equal-style ``expressions`` after each; (steps, k)."""
        names = []
        cmds = []
        for k, expr in enumerate(expressions):
            names.append(f"granflow_trace{k}")
            cmds.append(f"variable {names[-1]} equal {expr}")
        fields = " ".join(f"${{{n}}}" for n in names)
        cmds += [f'fix granflow_trace all print 1 "granflow_trace {fields}" screen yes',
                 f"run {int(steps)} post no", "unfix granflow_trace"]
        out = self.process.run(cmds)
        self.step += int(steps)
        rows = [ln.split()[1:] for ln in out if ln.startswith("granflow_trace ")]
        return np.array(rows, dtype=float)[-steps:]

    def delete_inlet_zone(self) -> None:
        """Delete every particle in the inlet zone (upstream of x_min)."""
        self.process.run([f"delete_atoms region {ZONE_GROUP} compress no"])

    def gather(self, t: float) -> dict[str, np.ndarray]:
        """Every particle's state at simulated time ``t`` (s) (see
        :func:`solvers.lammps.process.read_dump`)."""
        state = self.process.gather(t)
        pos = state["pos"]
        bad = ~np.isfinite(pos).all(axis=1) | ~np.isfinite(state["vel"]).all(axis=1)
        if bad.any():
            raise LammpsError(f"particle id {int(state['id'][bad][0]) - 1} has a non-finite state")
        return state

    @property
    def busy_s(self) -> float:
        """Wall time spent waiting for LAMMPS, s."""
        return self.process.busy_s

    def close(self) -> None:
        self.process.close()
