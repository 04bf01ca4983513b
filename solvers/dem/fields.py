"""The DEM state, described once: per-particle arrays and the per-contact neighbour list.

The kernels (:mod:`solvers.dem.kernels`) receive the particle arrays as one
``Particles`` named tuple and the half Verlet list (:mod:`solvers.dem.neighbours`) as one
``Verlet`` named tuple; both are built from the tables below, so a field is added,
grown, re-sorted and documented in one place.

Particles (leading dimension: particle capacity; ``W`` is the number of wall columns: one per
plane and cylinder, then the prism contact slots of :mod:`solvers.dem.prism_walls`):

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
wkey           (W,)      -            the prism feature a prism contact slot holds (+1; 0 free)
=============  ========  ===========  ========================================================

The half Verlet list holds every pair (a, b), a < b, closer than r_a + r_b + skin at its
build, once; particle a's pairs are ``first[a]:first[a + 1]``, b's view of them (the pairs
where it is the second particle, ordered by a) are the places ``rev_first[b]:rev_first[b +
1]``:

=============  ===========  ======  ======================================================
field          shape        unit    meaning
=============  ===========  ======  ======================================================
first          (n + 1,)     -       start of each particle's pairs (CSR offsets)
partner        (P,)         -       b, the pair's second particle
touching       (P,)         -       1 when the pair overlapped at the last evaluation
state          (P, 4)       mixed   per-contact history, columns below
rev_first      (n + 1,)     -       start of each particle's places as b
slot           (P,)         -       the pair's place in b's view
share          (P, 6)       N, N m  by place: the pair's force (3) and torque (3) on b,
                                    zero unless touching
=============  ===========  ======  ======================================================

``state`` columns: ``XI`` (3, m) tangential displacement seen from a, carried across list
builds (negated when a build swaps a and b); ``FN`` (N) the normal force magnitude (pushes
a along -n, n the unit vector from a to b). A pair's ``state`` is zero while it does not
touch. ``share`` is laid out in b's order so that b adds its shares in one contiguous
sweep; it stays zero for pairs that do not touch, so the sweep needs no test. Only the
pairs in contact are written in a step.

Checkpoints (format version 2) store the list in its earlier layout, which
:func:`solvers.dem.neighbours.pairs_v2` writes and :func:`~solvers.dem.neighbours.
pairs_from_v2` reads: ``state`` (P, 10) with columns ``XI``, ``V2_FORCE`` (3, N, the
contact force on a), ``V2_TORQUE_B`` (3, N m, torque on b), ``V2_FN``, and ``reverse``
(P,) the pair index at each place instead of ``slot``.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

__all__ = ["FN", "PARTICLE_FIELDS", "PAIR_COLUMNS", "Particles", "SHARE_COLUMNS", "V2_FN",
           "V2_FORCE", "V2_PAIR_COLUMNS", "V2_TORQUE_B", "XI", "allocate_particles"]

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
    ("wkey", ("W",), np.int64),
)
"""(name, trailing shape with ``"W"`` for the wall count, dtype) of every particle array."""

Particles = namedtuple("Particles", [name for name, _, _ in PARTICLE_FIELDS])

XI, FN = 0, 3
PAIR_COLUMNS = 4
"""Columns of the neighbour list's ``state`` (see the module docstring)."""
SHARE_COLUMNS = 6
"""Columns of ``share``: force on b (0:3), torque on b (3:6)."""
V2_FORCE, V2_TORQUE_B, V2_FN = 3, 6, 9
V2_PAIR_COLUMNS = 10
"""Columns of ``state`` in checkpoint format 2 (``XI`` is column 0 in both layouts)."""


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
