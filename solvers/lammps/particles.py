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

    Counted as granflow's DEM counts them, by event: each time a particle is inside the
    domain and was not at the previous gather it has entered (its mass is added to the
    mass in), each time it was inside and is not any more (outside the box, deleted at the
    outflow, or back upstream of x_min) it has left. The DEM compares every step, this
    ledger every gather: a particle that crosses the boundary twice between two gathers is
    in neither sum, and the ledger closes exactly (mass = in - out, to rounding).
    """

    def __init__(self) -> None:
        self.inserted = 0
        self.mass_in = 0.0
        self.mass_out = 0.0
        self.n_entered = 0
        self.n_left = 0
        self._ids = np.zeros(0, dtype=np.int64)
        self._mass = np.zeros(0)

    def record(self, ids: np.ndarray, mass: np.ndarray, inside: np.ndarray) -> None:
        """Compare the particles ``ids`` (with ``mass``, kg) ``inside`` the domain now with
        those inside at the previous call."""
        now, m_now = ids[inside], mass[inside]
        entered = ~np.isin(now, self._ids)
        left = ~np.isin(self._ids, now)
        self.mass_in += float(m_now[entered].sum())
        self.mass_out += float(self._mass[left].sum())
        self.n_entered += int(entered.sum())
        self.n_left += int(left.sum())
        self._ids, self._mass = now.copy(), m_now.copy()

    def flows(self) -> tuple[float, float]:
        """(mass entered, mass left), kg."""
        return self.mass_in, self.mass_out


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
