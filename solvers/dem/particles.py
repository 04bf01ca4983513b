"""``ParticleSystem``: soft spheres, walls and gravity advanced by the DEM kernels.

The low-level granflow DEM: build it from explicit particles (positions, velocities,
angular velocities, radii), a :class:`solvers.scene.Material`, walls and gravity, then
``advance(duration)``. The scene solver (:mod:`solvers.dem.solver`) adds an inlet, an
outflow and the domain bookkeeping through the optional arguments. Fields are arrays
per quantity (SI units, the table in :mod:`solvers.dem.fields`); the contact model is
:mod:`solvers.dem.contact`, the neighbour search :mod:`solvers.dem.neighbours`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba
import numpy as np

from ..errors import SolverDivergedError, StabilityLimitError
from ..scene import Material
from . import kernels as K
from .config import DT_STABILITY_FRACTION
from .contact import damping_coefficient, effective_moduli, rayleigh_time
from .fields import FN, Particles, allocate_particles
from .inlet import InletStream
from .mirror import MIRROR_COLUMNS, fill_images, mirror_array
from .neighbours import CellGrid, new_list, pairs_from_v2, pairs_v2
from .prism_walls import PRISM_SLOTS
from .walls import CylinderWall, PlaneWall, PrismWall, WallArrays, wall_arrays, wall_columns

__all__ = ["Box", "ParticleSystem", "SystemModel", "build_model", "particle_arrays"]

Box = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
"""((x0, x1), (y0, y1), (z0, z1)), m."""

_UNBOUNDED_CELLS = 200_000.0
"""Without a keep box, particles farther than this many cells from the start are removed."""

PARALLEL_MIN_PARTICLES = 4000
"""Below this many particles one thread beats the cost of starting parallel loops."""


def idle_threads() -> int:
    """numba threads worth using now: the cores the 1-minute load average leaves idle,
    counting one for this process, between 1 and numba's thread count. Parallel loops wait
    for their slowest thread, so oversubscribed cores make them slower than one thread."""
    most = numba.config.NUMBA_NUM_THREADS
    try:
        load = os.getloadavg()[0]
    except OSError:
        return most
    return max(1, min(most, int(round((os.cpu_count() or 1) - load + 1.0))))


SKIN_FRACTION = 0.2
"""Default neighbour-list skin as a fraction of the largest particle diameter."""


def _listed_pairs(counters: np.ndarray, first: np.ndarray) -> int:
    """Pairs in use in the neighbour list with CSR offsets ``first`` that ``counters`` describe."""
    listed = int(counters[K.LISTED])
    return int(first[listed]) if listed >= 0 else 0


Wall = PlaneWall | CylinderWall | PrismWall


def particle_arrays(positions, radii, velocities=None, angular_velocities=None):
    """Checked (pos (n, 3), rad (n,), vel (n, 3), omg (n, 3)) float64 arrays; the velocities
    default to rest."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = len(pos)
    rad = np.asarray(radii, dtype=np.float64).reshape(-1)
    if rad.shape != (n,):
        raise ValueError(f"radii must have one entry per particle ({n}), got {rad.shape}")
    if n and not (rad > 0).all():
        raise ValueError("radii must all be > 0 m")
    vel = (np.zeros((n, 3)) if velocities is None
           else np.asarray(velocities, float).reshape(n, 3))
    omg = (np.zeros((n, 3)) if angular_velocities is None
           else np.asarray(angular_velocities, float).reshape(n, 3))
    for name, arr in (("positions", pos), ("velocities", vel), ("angular_velocities", omg)):
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite")
    return pos, rad, vel, omg


@dataclass(frozen=True, eq=False)
class SystemModel:
    """What a :class:`ParticleSystem` simulates, fixed for its life: the material and its
    contact constants, walls, time step, neighbour-list geometry, boundaries and the
    kernels' scalar ``params`` (indices in :mod:`solvers.dem.kernels`). Built by
    :func:`build_model`; the particles and their history are the system's state."""

    material: Material
    inlet: InletStream | None
    walls: tuple
    wall_arrays: WallArrays
    wall_columns: int
    r_min: float
    r_max: float
    rayleigh_time: float
    dt: float
    e_star: float
    g_star: float
    c_damp: float
    skin: float
    cell: float
    mirrors: np.ndarray
    periodic_y: tuple[float, float] | None
    period: float | None
    y_origin: float
    params: np.ndarray
    max_particles: int
    resort_interval: int


def build_model(radii: np.ndarray, lowest, material: Material, *, walls: Sequence[Wall] = (),
                gravity=(0.0, 0.0, 0.0), dt: float | None = None, dt_fraction: float = 0.2,
                periodic_y: tuple[float, float] | None = None, keep: Box | None = None,
                domain: Box | None = None, inlet: InletStream | None = None,
                drag: tuple[float, float] | None = None, max_overlap_fraction: float = 0.5,
                max_particles: int = 1_000_000, resort_interval: int = 50,
                skin: float | None = None,
                mirrors: Sequence[tuple[float, float]] = ()) -> SystemModel:
    """The :class:`SystemModel` of particles with ``radii`` (m) whose lowest corner is
    ``lowest`` ((3,) m, None without particles), checked; the arguments are
    :class:`ParticleSystem`'s."""
    n = len(radii)
    radii_all = [radii] if n else []
    if inlet is not None:
        radii_all.append(np.array([0.5 * inlet.diameter * (1 - inlet.dispersity),
                                   0.5 * inlet.diameter * (1 + inlet.dispersity)]))
    if not radii_all:
        raise ValueError("a ParticleSystem needs particles or an inlet")
    all_r = np.concatenate(radii_all)
    r_min, r_max = float(all_r.min()), float(all_r.max())
    t_rayleigh = rayleigh_time(r_min, material.density, material.youngs_modulus,
                               material.poisson_ratio)
    limit = DT_STABILITY_FRACTION * t_rayleigh
    dt = dt_fraction * t_rayleigh if dt is None else float(dt)
    if not (math.isfinite(dt) and 0.0 < dt <= limit):
        raise StabilityLimitError(
            f"time step dt={dt:.4g} s must be in (0, {limit:.4g}] s "
            f"({DT_STABILITY_FRACTION} Rayleigh times of the smallest sphere, "
            f"{t_rayleigh:.4g} s)"
        )
    e_star, g_star = effective_moduli(material.youngs_modulus, material.poisson_ratio)
    c_damp = damping_coefficient(material.restitution)
    walls = tuple(walls)
    arrays = wall_arrays(walls, material.friction_wall, material.rolling_friction, r_max)
    skin_m = SKIN_FRACTION * 2.0 * r_max if skin is None else float(skin)
    if not (math.isfinite(skin_m) and skin_m > 0.0):
        raise ValueError(f"skin must be a length > 0 m, got {skin!r}")
    cell = 2.0 * r_max + skin_m
    mirror_rows = mirror_array(mirrors)
    if len(mirror_rows) == 2 and abs(mirror_rows[1, 0] - mirror_rows[0, 0]) < cell:
        raise ValueError(f"mirrors {mirror_rows[:, 0].tolist()} m are closer than the image "
                         f"halo 2 r_max + skin = {cell:.4g} m")
    if periodic_y is not None and len(mirror_rows):
        raise ValueError("mirrors and periodic_y exclude each other")
    lo = lowest if n else np.array([inlet.x_spawn, inlet.y_span[0], 0.0])
    far = _UNBOUNDED_CELLS * cell
    if keep is None:
        keep = tuple((float(c - far), float(c + far)) for c in lo)
    if domain is None:
        domain = keep
    period, y_origin = None, 0.0
    if periodic_y is not None:
        y_origin, y1 = map(float, periodic_y)
        if not y1 > y_origin:
            raise ValueError(f"periodic_y {periodic_y} must be (y0, y1) with y1 > y0")
        period = y1 - y_origin
        keep = (keep[0], (-math.inf, math.inf), keep[2])
    p = np.zeros(K.N_PARAMS)
    p[K.GX:K.GZ + 1] = np.asarray(gravity, dtype=np.float64)
    p[K.E_STAR], p[K.G_STAR], p[K.C_DAMP] = e_star, g_star, c_damp
    p[K.MU_PP], p[K.MUR_PP] = material.friction_pp, material.rolling_friction
    p[K.Y_PERIOD] = period or 0.0
    p[K.Y_ORIGIN] = y_origin
    if drag is not None:
        p[K.DRAG], p[K.AIR_RHO], p[K.AIR_MU] = 1.0, drag[0], drag[1]
    p[K.MAX_OVERLAP] = max_overlap_fraction
    p[K.SKIN], p[K.CELL_SIZE], p[K.RESORT] = skin_m, cell, int(resort_interval)
    p[K.X_RELEASE] = inlet.x_release if inlet is not None else math.inf
    p[K.DOM_X0], p[K.DOM_X1] = domain[0]
    p[K.DOM_Y0], p[K.DOM_Y1] = domain[1]
    p[K.KEEP_X0], p[K.KEEP_X1] = keep[0]
    p[K.KEEP_Y0], p[K.KEEP_Y1] = keep[1]
    p[K.KEEP_Z0], p[K.KEEP_Z1] = keep[2]
    return SystemModel(material, inlet, walls, arrays, wall_columns(arrays), r_min, r_max,
                       t_rayleigh, dt, e_star, g_star, c_damp, skin_m, cell, mirror_rows,
                       periodic_y, period, y_origin, p, int(max_particles), int(resort_interval))


class ParticleSystem:
    """Spheres with Hertz-Mindlin contacts, walls, gravity and optional inlet and drag.

    Args:
        positions, velocities, angular_velocities: (n, 3) arrays, m, m/s, rad/s (the
            velocities default to rest); radii: (n,) m. n may be 0.
        material: density, E, nu, restitution, friction and rolling friction (Table I
            fields of :class:`solvers.scene.Material`; its diameter is not used here).
        walls: planes, vertical cylinders and vertical polygon prisms
            (:mod:`solvers.dem.walls`, :mod:`solvers.dem.prism_walls`).
        gravity: (3,) m/s^2, may be zero.
        dt: time step, s; default ``dt_fraction`` x the Rayleigh time of the smallest
            sphere. A step above 0.5 Rayleigh times raises :class:`StabilityLimitError`.
        periodic_y: (y0, y1): periodic cross-slope direction.
        keep: box outside which particles are removed (counted in ``n_removed``).
        domain: box whose entries and exits are counted (``n_entered``, ``n_left``).
        inlet: an :class:`InletStream` feeding particles, on from the start.
        drag: (air density kg/m^3, air viscosity Pa s) for still-air drag, or None.
        max_overlap_fraction: overlap / radius at which ``advance`` raises.
        max_particles: the arrays never grow beyond this many particles.
        resort_interval: the arrays are re-sorted by cell at the first neighbour-list build
            this many steps after the last re-sort.
        skin: neighbour-list skin, m (default ``SKIN_FRACTION`` x the largest diameter):
            pairs closer than this are listed, and the list is rebuilt once a particle
            moved half of it.
        seed: seeds the inlet's generator.
        fixed: (n,) bool, particles that move kinematically at their given velocity and
            feel no force (e.g. a rough base of glued particles).
        threads: numba threads for the force and integration loops; None uses one thread
            below ``PARALLEL_MIN_PARTICLES`` particles and otherwise the idle cores at each
            ``advance`` (:func:`idle_threads`). Results do not depend on it.
        mirrors: symmetry planes as (y_m, side) pairs, side +1 when the particles are at
            y > y_m, -1 below (at most two; :mod:`solvers.dem.mirror`): the particles
            within 2 r_max + skin of a plane interact with their mirror images, as the
            particles of the mirror-symmetric whole would. Two planes must be at least
            2 r_max + skin apart.

    The particle arrays (capacity-sized, the first ``n`` in use, then ``n_images`` mirror
    images) are the fields of ``p`` (:class:`solvers.dem.fields.Particles`), also readable
    as attributes (``pos``, ``vel``, ...); the neighbour list is ``pairs``.
    """

    def __init__(self, positions, radii, material: Material, *, velocities=None,
                 angular_velocities=None, walls: Sequence[Wall] = (), gravity=(0.0, 0.0, 0.0),
                 dt: float | None = None, dt_fraction: float = 0.2,
                 periodic_y: tuple[float, float] | None = None, keep: Box | None = None,
                 domain: Box | None = None, inlet: InletStream | None = None,
                 drag: tuple[float, float] | None = None, max_overlap_fraction: float = 0.5,
                 max_particles: int = 1_000_000, resort_interval: int = 50, seed: int = 0,
                 fixed=None, threads: int | None = None, skin: float | None = None,
                 mirrors: Sequence[tuple[float, float]] = ()):
        pos, rad, vel, omg = particle_arrays(positions, radii, velocities, angular_velocities)
        model = build_model(
            rad, pos.min(axis=0) if len(pos) else None, material, walls=walls, gravity=gravity,
            dt=dt, dt_fraction=dt_fraction, periodic_y=periodic_y, keep=keep, domain=domain,
            inlet=inlet, drag=drag, max_overlap_fraction=max_overlap_fraction,
            max_particles=max_particles, resort_interval=resort_interval, skin=skin,
            mirrors=mirrors)
        self._start(model, pos, rad, vel, omg, fixed, seed, threads)

    def _start(self, model: SystemModel, pos, rad, vel, omg, fixed, seed: int,
               threads: int | None) -> None:
        """The state at t = 0 of ``model`` with the checked particle arrays: storage, the
        initial domain count and the forces for the first half kick."""
        self.model = model
        for name in SystemModel.__dataclass_fields__:
            setattr(self, name, getattr(model, name))
        n, inlet = len(pos), model.inlet
        if n > model.max_particles:
            raise ValueError(f"{n} particles exceed max_particles={model.max_particles}")
        self.t = 0.0
        self.cells = CellGrid(self._rows(max(n, 16)), model.cell, model.period, model.y_origin)
        self.counters = np.zeros(K.N_COUNTERS, dtype=np.int64)
        self.counters[K.LISTED] = -1
        self.floats = np.zeros(K.N_FLOATS)
        self.rng = np.array([(int(seed) * 0x2545F4914F6CDD1D + 1) % 2**64], dtype=np.uint64)
        self._inlet_on = inlet is not None
        layers = len(inlet.layer_u) if inlet is not None else 0
        self._layer_phase = np.zeros(layers)
        self._layer_acc = np.zeros(layers)
        self._layer_blocked = np.zeros(layers, dtype=np.int8)
        self.p = allocate_particles(self._rows(max(n, 16)), model.wall_columns)
        self.images = np.zeros((len(self.p.pos), MIRROR_COLUMNS), dtype=np.int64)
        self.pairs, self._spare = new_list(len(self.p.pos), 0), new_list(len(self.p.pos), 0)
        self.counters[K.N] = n
        self.counters[K.NEXT_ID] = n
        q = self.p
        q.pos[:n], q.vel[:n], q.omg[:n], q.rad[:n] = pos, vel, omg, rad
        q.mass[:n] = model.material.density * 4.0 / 3.0 * math.pi * rad**3
        q.inv_mass[:n] = 1.0 / q.mass[:n]
        q.inv_inertia[:n] = 1.0 / (0.4 * q.mass[:n] * rad**2)
        q.pid[:n] = np.arange(n)
        if fixed is not None:
            fixed = np.asarray(fixed, dtype=bool).reshape(-1)
            if fixed.shape != (n,):
                raise ValueError(f"fixed must have one entry per particle ({n}), got {fixed.shape}")
            q.driven[:n] = np.where(fixed, K.FIXED, 0)
        self.threads = threads
        self._auto_threads = 1
        self._count_initial_domain()
        self._compute_forces()

    # -- storage ---------------------------------------------------------------

    def __getattr__(self, name: str):
        """The particle arrays of ``p`` by field name (``system.pos`` is ``system.p.pos``)."""
        if name in Particles._fields:
            return getattr(self.__dict__["p"], name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _rows(self, particles: int) -> int:
        """Array rows that hold ``particles`` particles and their mirror images (at most one
        per particle and plane)."""
        return particles * (1 + len(self.mirrors))

    @property
    def n_images(self) -> int:
        """Mirror images in the rows after the particles (:mod:`solvers.dem.mirror`)."""
        return int(self.counters[K.N_IMAGES])

    def state(self) -> dict:
        """The dynamic state (copies), enough to continue bit for bit: the particle arrays of
        the slots in use, the neighbour list with its contact history, counters, float state,
        RNG, the inlet conveyor, the sources of the mirror images and the time (s)."""
        n = self.n
        return {
            "t": self.t, "inlet_on": self._inlet_on, "capacity": len(self.p.pos),
            "particles": {name: getattr(self.p, name)[:n].copy() for name in Particles._fields},
            "pairs": pairs_v2(self.pairs, _listed_pairs(self.counters, self.pairs.first)),
            "counters": self.counters.copy(), "floats": self.floats.copy(), "rng": self.rng.copy(),
            "images": self.images[:self.n_images].copy(),
            "inlet": {"phase": self._layer_phase.copy(), "owed": self._layer_acc.copy(),
                      "blocked": self._layer_blocked.copy()},
        }

    def restore(self, state: dict) -> None:
        """Set the state returned by :meth:`state` (of a system built for the same scene);
        the image rows are refilled from their sources. States saved before mirror images
        existed (no ``images``, fewer counters) load as states without images, states saved
        before prism walls (no ``wkey``) as states without prism contacts."""
        capacity = int(state["capacity"])
        if capacity > self._rows(self.max_particles):
            raise ValueError(f"the state holds arrays for {capacity} particles, more than "
                             f"max_particles={self.max_particles}")
        counters = np.asarray(state["counters"], dtype=np.int64)
        n = int(counters[K.N])
        p = allocate_particles(capacity, self.wall_columns)
        for name in Particles._fields:
            if name == "wkey" and name not in state["particles"]:
                continue  # saved before prism walls: no prism contact slots
            saved, target = np.asarray(state["particles"][name]), getattr(p, name)
            if saved.shape != (n, *target.shape[1:]):
                raise ValueError(f"state array {name!r} has shape {saved.shape}, expected "
                                 f"({n}, *{target.shape[1:]}) for this scene and config")
            target[:n] = saved
        self.p = p
        self.pairs = pairs_from_v2(state["pairs"], _listed_pairs(counters, state["pairs"]["first"]))
        self._spare = new_list(capacity, 0)
        self.cells.resize(capacity)
        images = np.asarray(state.get("images", np.zeros((0, MIRROR_COLUMNS))), dtype=np.int64)
        self.images = np.zeros((capacity, MIRROR_COLUMNS), dtype=np.int64)
        self.images[:len(images)] = images.reshape(-1, MIRROR_COLUMNS)
        self.counters[:] = 0
        self.counters[:len(counters)] = counters
        self.counters[K.N_IMAGES] = len(images)
        if len(images) and not len(self.mirrors):
            raise ValueError("the state holds mirror images but this system has no mirrors")
        fill_images(self.p, n, len(images), self.images, self.mirrors)
        self.floats[:] = state["floats"]
        self.rng[:] = state["rng"]
        self._layer_phase[:] = state["inlet"]["phase"]
        self._layer_acc[:] = state["inlet"]["owed"]
        self._layer_blocked[:] = state["inlet"]["blocked"]
        self.t = float(state["t"])
        self._inlet_on = bool(state["inlet_on"])

    def _grow(self, needed: int) -> None:
        if needed > self.max_particles:
            raise SolverDivergedError(
                f"the run needs more than max_particles={self.max_particles} particles; raise "
                "max_particles or simulate fewer (particle_scale, lateral_width, fidelity)",
                t=self.t, where=f"{self.n} particles simulated")
        held = len(self.p.pos) // self._rows(1)
        capacity = self._rows(min(self.max_particles, max(needed, 2 * held)))
        self.p = allocate_particles(capacity, self.wall_columns, self.p, self.n)
        images = np.zeros((capacity, MIRROR_COLUMNS), dtype=np.int64)
        images[:self.n_images] = self.images[:self.n_images]
        self.images = images
        self.cells.resize(capacity)

    # -- stepping ----------------------------------------------------------------

    def _inlet_arrays(self):
        inlet = self.inlet
        if inlet is None:
            empty = np.zeros(0)
            return (np.zeros(12), empty, empty, empty, empty, empty, np.zeros(1))
        return (inlet.kernel_params(self._inlet_on), inlet.layer_z, inlet.layer_u,
                inlet.layer_fill, self._layer_phase, self._layer_acc, inlet.row_y)

    def _run(self, n_steps: int, dt: float) -> int:
        inlet_params, lz, lu, lf, lp, la, ry = self._inlet_arrays()
        max_spawn = self.inlet.max_rows_per_step(dt) if self.inlet else 0
        self.counters[K.STEPS] = 0
        threads = self.threads
        if threads is None:
            threads = 1 if self.n < PARALLEL_MIN_PARTICLES else self._auto_threads
        previous = numba.get_num_threads()
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            self._kernel(n_steps, dt, max_spawn, inlet_params, lz, lu, lf, lp, la, ry)
        finally:
            numba.set_num_threads(previous)
        done = int(self.counters[K.STEPS])
        self.t += done * dt
        status = int(self.counters[K.STATUS])
        if status == K.NEED_CAPACITY:
            self._grow(self.n + max_spawn + 1)
        elif status != K.OK:
            self._raise(status, int(self.counters[K.WHO]))
        return done

    def _cell_arrays(self):
        c = self.cells
        return c.cell_of, c.cell_start, c.order, c.origin, c.grid_f, c.grid_i

    def _kernel(self, n_steps, dt, max_spawn, inlet_params, lz, lu, lf, lp, la, ry) -> None:
        self.pairs, self._spare = K.advance(
            n_steps, dt, max_spawn, self.p, self.pairs, self._spare, self.wall_arrays,
            *self._cell_arrays(), self.params, self.counters, self.floats, inlet_params,
            lz, lu, lf, lp, la, self._layer_blocked, ry, self.rng, self.mirrors, self.images)

    def _raise(self, status: int, i: int) -> None:
        x, y, z = self.pos[i]
        where = f"particle id {int(self.pid[i])} at x={x:.5g} m, y={y:.5g} m, z={z:.5g} m"
        if status == K.OVERLAP and math.isinf(self.worst[i]):
            msg = (f"the particle touches more than {PRISM_SLOTS} prism faces and edges at once "
                   "(more than it keeps tangential histories for)")
        elif status == K.OVERLAP:
            msg = (f"overlap of {self.worst[i]:.3g} radii exceeds max_overlap_fraction="
                   f"{self.params[K.MAX_OVERLAP]:.3g} (contacts too soft for the impact speed: "
                   "raise stiffness_scale or the material's youngs_modulus, or allow more "
                   "with max_overlap_fraction)")
        elif status == K.TOO_FAST:
            speed = float(np.linalg.norm(self.vel[i]))
            msg = (f"a particle at {speed:.3g} m/s moves more than its radius in one step of "
                   f"{self.dt:.3g} s, so contacts would be missed: lower dt_fraction")
        else:
            msg = "particle position or velocity became non-finite"
        raise SolverDivergedError(msg, t=self.t, where=where)

    def advance(self, duration: float, between: Callable[[float], None] | None = None) -> None:
        """Advance ``duration`` s in equal steps no longer than ``dt``, landing exactly on it.

        ``between(t)`` is called before each batch of ``resort_interval`` steps (a stop check).
        """
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ValueError(f"duration must be a finite number of seconds >= 0, got {duration!r}")
        if duration == 0.0:
            return
        steps = max(1, math.ceil(duration / self.dt - 1e-9))
        dt = duration / steps
        self._auto_threads = idle_threads()
        t_end = self.t + duration
        while steps > 0:
            if between is not None:
                between(self.t)
            steps -= self._run(min(steps, self.resort_interval), dt)
        self.t = t_end

    def _compute_forces(self) -> None:
        """List build and forces at the initial state (zero-length step), for the first
        half kick."""
        self.pairs, self._spare = K.initial_forces(
            self.dt, self.p, self.pairs, self._spare, self.wall_arrays, *self._cell_arrays(),
            self.params, self.counters, self.floats, self.mirrors, self.images)

    def _drop_removed(self) -> None:
        """Drop the particles marked ``REMOVED`` from the arrays (a list build)."""
        self.pairs, self._spare = K.rebuild(self.p, self.pairs, self._spare,
                                            *self._cell_arrays(), self.params, self.counters,
                                            self.floats, self.mirrors, self.images)

    def _count_initial_domain(self) -> None:
        p, n = self.params, self.n
        x, y = self.pos[:n, 0], self.pos[:n, 1]
        inside = ((p[K.DOM_X0] <= x) & (x <= p[K.DOM_X1]) & (p[K.DOM_Y0] <= y) & (y <= p[K.DOM_Y1]))
        self.in_domain[:n] = inside

    # -- inlet -------------------------------------------------------------------

    @property
    def inlet_on(self) -> bool:
        return self._inlet_on

    @inlet_on.setter
    def inlet_on(self, on: bool) -> None:
        """Switch the inlet; switching off deletes the particles still in the inlet zone
        (they never entered the domain) and restarts the conveyor empty."""
        on = bool(on) and self.inlet is not None
        if on == self._inlet_on:
            return
        self._inlet_on = on
        if not on:
            zone = np.isin(self.driven[:self.n], (K.INLET, K.TOUCHED))
            if zone.any():
                self.driven[:self.n][zone] = K.REMOVED
                self.counters[K.N_REMOVED] += int(zone.sum())
                self.counters[K.N_GONE] += int(zone.sum())
                self._drop_removed()
            self._layer_phase[:] = 0.0
            self._layer_acc[:] = 0.0
            self._layer_blocked[:] = 0

    # -- read access ----------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of simulated particles (including those in the inlet zone)."""
        return int(self.counters[K.N])

    @property
    def positions(self) -> np.ndarray:
        return self.pos[: self.n].copy()

    @property
    def velocities(self) -> np.ndarray:
        return self.vel[: self.n].copy()

    @property
    def angular_velocities(self) -> np.ndarray:
        return self.omg[: self.n].copy()

    @property
    def radii(self) -> np.ndarray:
        return self.rad[: self.n].copy()

    @property
    def masses_kg(self) -> np.ndarray:
        return self.mass[: self.n].copy()

    @property
    def ids(self) -> np.ndarray:
        """Persistent particle ids (the initial particles are 0..n-1 in input order)."""
        return self.pid[: self.n].copy()

    @property
    def free(self) -> np.ndarray:
        """True for particles that move under forces (False in the inlet zone)."""
        return self.driven[: self.n] == 0

    @property
    def in_domain_mask(self) -> np.ndarray:
        return self.in_domain[: self.n] != 0

    def counts(self) -> dict[str, int]:
        """Bookkeeping counters: inserted, removed, entered and left the domain."""
        c = self.counters
        return {"n_inserted": int(c[K.N_INSERTED]), "n_removed": int(c[K.N_REMOVED]),
                "n_entered": int(c[K.N_ENTERED]), "n_left": int(c[K.N_LEFT])}

    def domain_mass_flows(self) -> tuple[float, float]:
        """(mass that entered the domain, mass that left it) since the start, kg."""
        return float(self.floats[K.MASS_ENTERED]), float(self.floats[K.MASS_LEFT])

    @property
    def list_builds(self) -> int:
        """Neighbour-list builds so far (the initial one included)."""
        return int(self.counters[K.BUILDS])

    def neighbour_pairs(self) -> np.ndarray:
        """(m, 2) particle indices (a < b) of the listed pairs, in list order; b >= n are
        mirror image rows."""
        lst, n = self.pairs, self.n
        first = lst.first[: n + 1]
        a = np.repeat(np.arange(n), np.diff(first))
        return np.stack([a, lst.partner[: first[-1]]], axis=1)

    def contacts(self) -> dict[str, np.ndarray]:
        """Particle-particle contacts of the last force evaluation, each once (i < j by id):
        ``i``, ``j`` (ids), ``normal_force`` (n, 3) on i (N), ``tangential_force`` (n, 3)
        on i (N). Contacts with mirror images are not listed."""
        pairs = self.neighbour_pairs()
        touching = (self.pairs.touching[: len(pairs)] != 0) & (pairs[:, 1] < self.n)
        a, b = pairs[touching].T
        state = self.pairs.state[: len(pairs)][touching]
        on_a = -self.pairs.share[self.pairs.slot[: len(pairs)][touching], 0:3]
        d = self.pos[b] - self.pos[a]
        if self.periodic_y is not None:
            period = self.params[K.Y_PERIOD]
            d[:, 1] -= period * np.round(d[:, 1] / period)
        normal = d / np.linalg.norm(d, axis=1, keepdims=True)
        fn = -state[:, FN, None] * normal
        ft = on_a - fn
        swap = (self.pid[a] > self.pid[b])[:, None]
        return {"i": np.where(swap[:, 0], self.pid[b], self.pid[a]),
                "j": np.where(swap[:, 0], self.pid[a], self.pid[b]),
                "normal_force": np.where(swap, -fn, fn), "tangential_force": np.where(swap, -ft, ft)}

    def wall_forces(self) -> dict[str, np.ndarray]:
        """Per particle and wall column: ``normal_force`` magnitude (n, W), N, and
        ``tangential_force`` (n, W, 3), N; planes first, then cylinders, then the prism
        contact slots (``wkey`` says which prism feature each holds)."""
        n = self.n
        return {"normal_force": self.wfn[:n].copy(), "tangential_force": self.wft[:n].copy()}

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the free particles, J."""
        n, free = self.n, self.free
        m, r = self.mass[:n][free], self.rad[:n][free]
        v2 = (self.vel[:n][free] ** 2).sum(axis=1)
        w2 = (self.omg[:n][free] ** 2).sum(axis=1)
        return float(0.5 * (m * v2).sum() + 0.5 * (0.4 * m * r * r * w2).sum())
