"""granflow's own DEM inlet feeding LAMMPS: the same seeded particles at the same times.

An :class:`InletFeed` runs granflow's inlet (the DEM's :class:`~solvers.dem.inlet.InletStream`
inside a :class:`~solvers.dem.ParticleSystem`, same seed and time step as the ``dem`` kind)
with gravity and walls switched off: nothing touches its particles, so after
``take(duration)`` every particle born during the window sits where its inlet velocity
carried it, x = x_born + u (t_end - t_born). Shifted back by u x duration, it is where a
particle moving at u would have to be at the window's start to reach its birth place at its
birth time: inserted into LAMMPS's kinematic inlet zone at the window's start, it is
indistinguishable from one born on time (inlet-zone particles do not interact with each
other). Whatever granflow's inlet does (rows, random sites, profiles, dispersity) flows
through unchanged; only its reaction to a jam backing up into the zone (blocked rows) is
not seen, since the feed runs without the flow.
"""

from __future__ import annotations

import math

import numpy as np

from ..dem import ParticleSystem
from ..dem.inlet import InletStream
from ..scene import Material

__all__ = ["InletFeed"]


class InletFeed:
    """Particles granflow's inlet emits, window by window (see the module docstring).

    ``window`` is the longest duration one ``take`` is asked for (s); it bounds how far
    downstream the feed keeps its particles.
    """

    def __init__(self, stream: InletStream, material: Material, dt: float, seed: int,
                 window: float, max_particles: int):
        self.stream = stream
        u_max = float(np.max(stream.layer_u, initial=0.0)) + abs(stream.v0)
        self.reach = u_max * window
        far = stream.x_spawn + 2.0 * stream.spacing + self.reach  # born this window: inside
        lo, hi = stream.y_span
        self._system = ParticleSystem(
            np.zeros((0, 3)), np.zeros(0), material, inlet=stream, gravity=(0.0, 0.0, 0.0),
            dt=dt, keep=((stream.x_spawn - 1.0, far), (lo - 1.0, hi + 1.0), (-1.0, 1.0)),
            max_particles=max_particles, seed=seed, threads=1)
        self._last_id = -1

    @property
    def inlet_on(self) -> bool:
        return self._system.inlet_on

    @inlet_on.setter
    def inlet_on(self, on: bool) -> None:
        self._system.inlet_on = on

    @property
    def upstream_reach(self) -> float:
        """How far upstream of the inlet's spawn line a shifted particle can start, m."""
        return self.reach + self.stream.spacing

    def take(self, duration: float) -> dict[str, np.ndarray]:
        """Particles born in the next ``duration`` s, placed for insertion at its start:
        ``id`` (granflow particle ids), ``pos``, ``vel``, ``omg`` (n, 3), ``radius``, ``mass``."""
        sys_ = self._system
        sys_.advance(duration)
        ids = sys_.ids
        new = ids > self._last_id
        if new.any():
            self._last_id = int(ids[new].max())
        pos, vel = sys_.positions[new], sys_.velocities[new]
        pos = pos - vel * duration
        order = np.argsort(ids[new])
        if len(order) and not math.isfinite(float(pos.sum())):
            raise ValueError("the inlet produced a non-finite particle state")
        return {"id": ids[new][order], "pos": pos[order], "vel": vel[order],
                "omg": sys_.angular_velocities[new][order], "radius": sys_.radii[new][order],
                "mass": sys_.masses_kg[new][order]}
