"""LAMMPS's per-atom arrays in the shape granflow's DEM observes, and the domain mass ledger.

:class:`GatheredParticles` holds one gathered state (from the driver or a dump file) with
the read access of :class:`solvers.dem.ParticleSystem` that the DEM's observations,
diagnostics and plots use (``pos``, ``vel``, ``rad``, ``mass``, ``n``, ``in_domain_mask``,
``counts()``, ``domain_mass_flows()``, ...), so the ``lammps`` kind coarse-grains with
granflow's own code. :class:`DomainLedger` keeps the masses that entered and left the
domain, by particle id, across gathered states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DomainLedger", "GatheredParticles", "Domain"]


@dataclass(frozen=True)
class Domain:
    """The counted domain: x in [x0, x1], y in [y0, y1], m (the DEM kind's box)."""

    x0: float
    x1: float
    y0: float
    y1: float

    def contains(self, pos: np.ndarray) -> np.ndarray:
        x, y = pos[:, 0], pos[:, 1]
        return (self.x0 <= x) & (x <= self.x1) & (self.y0 <= y) & (y <= self.y1)


class DomainLedger:
    """Masses that entered and left the domain, kg, and particle counts, by id.

    A particle has entered once it has been seen inside the domain; it has left when it
    is no longer inside (outside the box or deleted at the outflow). States are compared
    at each gather: a particle that enters and leaves between two gathers is in neither
    sum, and the ledger closes exactly (mass = in - out, to rounding).
    """

    def __init__(self) -> None:
        self.inserted = 0
        self._mass = np.zeros(0)
        self._seen = np.zeros(0, dtype=bool)
        self._inside = np.zeros(0, dtype=bool)

    def record(self, ids: np.ndarray, mass: np.ndarray, inside: np.ndarray) -> None:
        top = int(ids.max()) + 1 if len(ids) else 0
        if top > len(self._mass):
            grow = top - len(self._mass)
            self._mass = np.concatenate([self._mass, np.zeros(grow)])
            self._seen = np.concatenate([self._seen, np.zeros(grow, bool)])
        now = ids[inside]
        self._seen[now] = True
        self._mass[now] = mass[inside]
        self._inside = np.zeros(len(self._mass), dtype=bool)
        self._inside[now] = True

    def flows(self) -> tuple[float, float]:
        """(mass entered, mass left), kg."""
        left = self._seen & ~self._inside
        return float(self._mass[self._seen].sum()), float(self._mass[left].sum())

    @property
    def n_entered(self) -> int:
        return int(self._seen.sum())

    @property
    def n_left(self) -> int:
        return int((self._seen & ~self._inside).sum())


class GatheredParticles:
    """One gathered LAMMPS state with ParticleSystem-style read access (ids are granflow's,
    LAMMPS id - 1); ``template`` is granflow's DEM ParticleSystem of the same model, whose
    dt, Rayleigh time and damping coefficient ``describe()`` reports."""

    def __init__(self, state: dict[str, np.ndarray], domain: Domain, ledger: DomainLedger,
                 template, removed: int):
        self.pos = state["pos"]
        self.vel = state["vel"]
        self.omg = state["omg"]
        self.rad = state["radius"]
        self.mass = state["mass"]
        self.pid = state["id"] - 1
        self._inside = domain.contains(self.pos) if len(self.pos) else np.zeros(0, bool)
        ledger.record(self.pid, self.mass, self._inside)
        self._ledger = ledger
        self._removed = removed
        self.dt = template.dt
        self.rayleigh_time = template.rayleigh_time
        self.c_damp = template.c_damp

    @property
    def n(self) -> int:
        return len(self.pos)

    @property
    def in_domain_mask(self) -> np.ndarray:
        return self._inside

    @property
    def positions(self) -> np.ndarray:
        return self.pos.copy()

    @property
    def velocities(self) -> np.ndarray:
        return self.vel.copy()

    @property
    def angular_velocities(self) -> np.ndarray:
        return self.omg.copy()

    @property
    def radii(self) -> np.ndarray:
        return self.rad.copy()

    @property
    def ids(self) -> np.ndarray:
        return self.pid.copy()

    def domain_mass_flows(self) -> tuple[float, float]:
        return self._ledger.flows()

    def counts(self) -> dict[str, int]:
        return {"n_inserted": self._ledger.inserted, "n_removed": self._removed,
                "n_entered": self._ledger.n_entered, "n_left": self._ledger.n_left}
