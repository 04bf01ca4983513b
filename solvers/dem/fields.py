"""The DEM state, described once: per-particle arrays and the per-contact neighbour list.

The kernels (:mod:`solvers.dem.kernels`) receive the particle arrays as one
``Particles`` named tuple and the half Verlet list (:mod:`solvers.dem.neighbours`) as one
``Verlet`` named tuple; both are built from the tables below, so a field is added,
grown, re-sorted and documented in one place.

Particles (leading dimension: particle capacity; ``W`` is the number of walls):

=============  ========  ===========  ========================================================
field          shape     unit         meaning
=============  ========  ===========  ========================================================
pos            (3,)      m            centre position (y wrapped into the period)
vel            (3,)      m/s          velocity
omg            (3,)      rad/s        angular velocity
frc            (3,)      N            force at the last evaluation
trq            (3,)      N m          torque at the last evaluation
rad            ()        m            radius
mass           ()        kg           mass
inv_mass       ()        1/kg         1 / mass
inv_inertia    ()        1/(kg m^2)   1 / moment of inertia (solid sphere, 2/5 m r^2)
pid            ()        -            persistent id (the initial particles are 0..n-1)
driven         ()        -            0 free; INLET, TOUCHED, FIXED kinematic; REMOVED gone
in_domain      ()        -            1 while counted inside the domain box
worst          ()        -            largest overlap / radius of its own pairs and walls
ref            (3,)      m            position at the last neighbour-list build
events         ()        -            bookkeeping events of the step (scratch)
wxi            (W, 3)    m            tangential displacement of each wall contact
wfn            (W,)      N            normal force magnitude of each wall contact
wft            (W, 3)    N            tangential force of each wall contact
=============  ========  ===========  ========================================================

The half Verlet list holds every pair (a, b), a < b, closer than r_a + r_b + skin at its
build, once; particle a's pairs are ``first[a]:first[a + 1]``:

=============  ===========  ======  ======================================================
field          shape        unit    meaning
=============  ===========  ======  ======================================================
first          (n + 1,)     -       start of each particle's pairs (CSR offsets)
partner        (P,)         -       b, the pair's second particle
touching       (P,)         -       1 when the pair overlapped at the last evaluation
state          (P, 10)      mixed   per-contact floats, columns below
rev_first      (n + 1,)     -       start of each particle's pairs as b in ``reverse``
reverse        (P,)         -       pair indices ordered by b (then a): b's own view
=============  ===========  ======  ======================================================

``state`` columns: ``XI`` (3, m) tangential displacement seen from a, carried across list
builds (negated when a build swaps a and b); ``FORCE`` (3, N) the total contact force on
a (b feels minus it); ``TORQUE_B`` (3, N m) the contact's torque on b; ``FN`` (N) the
normal force magnitude (pushes a along -n, n the unit vector from a to b).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

__all__ = ["FN", "FORCE", "PARTICLE_FIELDS", "PAIR_COLUMNS", "Particles", "TORQUE_B", "XI",
           "allocate_particles"]

PARTICLE_FIELDS: tuple[tuple[str, tuple, type], ...] = (
    ("pos", (3,), np.float64),
    ("vel", (3,), np.float64),
    ("omg", (3,), np.float64),
    ("frc", (3,), np.float64),
    ("trq", (3,), np.float64),
    ("rad", (), np.float64),
    ("mass", (), np.float64),
    ("inv_mass", (), np.float64),
    ("inv_inertia", (), np.float64),
    ("pid", (), np.int64),
    ("driven", (), np.int8),
    ("in_domain", (), np.int8),
    ("worst", (), np.float64),
    ("ref", (3,), np.float64),
    ("events", (), np.int8),
    ("wxi", ("W", 3), np.float64),
    ("wfn", ("W",), np.float64),
    ("wft", ("W", 3), np.float64),
)
"""(name, trailing shape with ``"W"`` for the wall count, dtype) of every particle array."""

Particles = namedtuple("Particles", [name for name, _, _ in PARTICLE_FIELDS])

XI, FORCE, TORQUE_B, FN = 0, 3, 6, 9
PAIR_COLUMNS = 10
"""Columns of the neighbour list's ``state`` (see the module docstring)."""


def allocate_particles(capacity: int, n_walls: int, old: Particles | None = None,
                       n: int = 0) -> Particles:
    """Zeroed particle arrays for ``capacity`` particles, the first ``n`` copied from ``old``."""
    arrays = []
    for name, trailing, dtype in PARTICLE_FIELDS:
        shape = (capacity, *(n_walls if s == "W" else s for s in trailing))
        arr = np.zeros(shape, dtype=dtype)
        if old is not None and n:
            arr[:n] = getattr(old, name)[:n]
        arrays.append(arr)
    return Particles(*arrays)
