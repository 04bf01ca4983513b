"""Many continuum solvers advanced together: one numba call per control step, threads over scenes.

A vector env of small scenes spends most of a step in Python around a few hundred
microseconds of kernel work per scene. :class:`SolverBatch` takes N
:class:`~solvers.continuum.solver.ContinuumSolver` (any scenes, grids and configs) and
advances them all to their own stop times in one call of :func:`advance_scenes`, whose
``prange`` runs one scene per thread and, inside it, the scene's whole time loop with the
step kernel a single solver uses compiled without threads
(:data:`solvers.continuum.step.advance_serial`: a tiny grid gains nothing from row threads, and
their launches nested in the scenes' loop cost more than its arithmetic), so each scene's
state is bit for bit the one its solver alone computes. The solvers keep their own work arrays (the batch holds numba
typed lists of their :class:`~solvers.continuum.fields.Workspace` and
:class:`~solvers.continuum.fields.Geometry` bundles), so every other method of a solver (observe,
diagnostics, mass) works on the batch's results. :meth:`SolverBatch.readings` gives
every scene's ``observe()`` and ``diagnostics()`` (as a table) from one call of
:func:`~solvers.continuum.batch_readings.read_scenes` (threads over scenes), bit for bit
the solvers' own.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numba
import numpy as np
from numba import njit, prange

from ..base import _TIME_EPS
from ..errors import SolverDivergedError
from ..typed_lists import put_items
from .batch_diagnostics import FLOW_NAMES
from .batch_readings import NUMPY_BUFFER, read_scenes
from .fields import Geometry, Workspace
from .kernels import GHOST
from .solver import (
    BOOKS,
    INLET_ON,
    MASS0,
    MASS_NAMES,
    VOLUME_IN,
    VOLUME_OUT,
    ContinuumSolver,
    T,
    account,
    domain_mass,
    mass_readings,
)
from .step import advance_serial

__all__ = ["DIAGNOSTIC_NAMES", "SolverBatch", "advance_scenes"]

DIAGNOSTIC_NAMES = FLOW_NAMES + MASS_NAMES
"""Columns of :meth:`SolverBatch.readings`' table: the keys of ``diagnostics()``, in order."""

OK, BAD_STATE = 0, 1
"""Per-scene status codes of :func:`advance_scenes`: finished, or a step that failed (its dt
in ``dt_fail``: negative for a bad thickness, tiny for a collapsed step)."""


@njit(cache=True)
def _swapped(ws):
    """The workspace ``ws`` with its state ``U`` and step result ``U2`` exchanged."""
    return Workspace(ws.U2, ws.U1, ws.U, *ws[3:])


@njit(cache=True, parallel=True)
def advance_scenes(work, geom, rows_on, rows_off, inlet, fparams, iparams, law_params,
                   t, t_stop, steps, status, dt_fail, flows):
    """Advance scene k from ``t[k]`` to ``t_stop[k]`` (s) for every k, one scene per thread.

    ``work``, ``geom``, ``rows_on``, ``rows_off`` and ``law_params`` are typed lists with one
    entry per scene: its solver's :class:`~solvers.continuum.fields.Workspace` and
    :class:`~solvers.continuum.fields.Geometry`, its inlet rows and the closed gate's (none),
    its friction law's parameters; ``inlet[k]`` picks ``rows_on[k]`` or ``rows_off[k]`` as the
    inlet rows; ``fparams`` and ``iparams`` (N, ...) hold each scene's kernel parameters. On
    return ``t[k]`` is the time reached, ``steps[k]`` the time steps taken, ``status[k]`` OK
    or BAD_STATE (then ``t[k]`` is the time before the failing step and ``dt_fail[k]`` its
    dt) and ``flows[k]`` the march's accumulators (the first three of the workspace's ``out``,
    zeroed first: inflow and outflow volumes per area factor, cells computed). The time loop is
    :meth:`ContinuumSolver._march`'s: the same dt sequence, the state and the step's result
    swapped after each step, and the state copied into the solver's ``U`` at the end when an
    odd number of swaps left it in ``U2`` (each solver keeps its arrays).
    """
    n = len(work)
    for k in prange(n):
        i = np.int64(k)  # typed lists take a signed index (prange's may be unsigned)
        ws = work[i]
        scene = geom[i]
        laws = law_params[i]
        tk = t[k]
        count = 0
        status[k] = OK
        ws.out[:3] = 0.0
        rows = rows_on[i] if inlet[k] else rows_off[i]
        while tk < t_stop[k]:
            dt = advance_serial(ws, scene, rows, fparams[k], iparams[k], laws, t_stop[k] - tk)
            if dt == 0.0:
                break
            if dt < 0.0 or dt < 1e-12 * (tk if tk > 1.0 else 1.0):
                status[k] = BAD_STATE
                dt_fail[k] = dt
                break
            ws = _swapped(ws)
            tk = tk + dt if t_stop[k] - tk > dt else t_stop[k]
            count += 1
        if count % 2 == 1:
            work[i].U[:] = ws.U
        t[k] = tk
        steps[k] = count
        flows[k, :] = ws.out[:3]


class SolverBatch:
    """N continuum solvers stepped by one :func:`advance_scenes` call (see the module docstring).

    ``solvers`` may be replaced one by one (:meth:`bind`), e.g. when an env resets into a new
    scene; the batch re-reads a solver's arrays whenever they are not the ones it holds. A
    bound solver keeps its bookkeeping (time, volumes, step counts: ``BOOKS``) in its row of
    the batch's table, so the batch books every scene's march in array code.
    """

    def __init__(self, solvers: Sequence[ContinuumSolver]):
        n = len(solvers)
        if n < 1:
            raise ValueError("a SolverBatch needs at least one solver")
        self._solvers: list[ContinuumSolver | None] = [None] * n
        self._held: list[tuple | None] = [None] * n
        """Per scene, the entries of the typed lists bound for it (its solver's arrays)."""
        self._books = np.zeros((n, len(BOOKS)))
        self._rows: list[np.ndarray | None] = [None] * n
        """Every solver's bookkeeping (N, BOOKS) and the rows the solvers hold of it."""
        self._scheduled = np.zeros(n, dtype=bool)
        """Which scenes have an inlet schedule (:meth:`advance` refuses them)."""
        self._scene_lists: list = [None] * 6
        """Typed lists of every scene's Workspace, Geometry, inlet rows, gate rows (none), law
        parameters and state ``U`` (the last for the diagnostics)."""
        self._fparams = np.zeros((n, 0))
        self._iparams = np.zeros((n, 0), dtype=np.int64)
        self._diag: list = [None] * 5
        self._diag_fparams = np.zeros((n, 0))
        self._diag_iparams = np.zeros((n, 0), dtype=np.int64)
        self._diag_geometry: list[Geometry | None] = [None] * n
        """Per scene, the geometry its diagnostics' inputs were read for: solvers that share a
        geometry (one layout, :func:`~solvers.continuum.solver._layout`) share those inputs."""
        self._observing: list = [None] * 9
        """Typed lists of every scene's fluid fraction and remap arrays (its layout's)."""
        self._obs_shapes: list[tuple[int, int] | None] = [None] * n
        self._h_dry = np.zeros(n)
        self._mass_constants = np.zeros((n, 4))
        """Per scene the density, dx, dy and area factor of its mass (:func:`domain_mass`)."""
        for k, solver in enumerate(solvers):
            self.bind(k, solver)

    def __len__(self) -> int:
        return len(self._solvers)

    @property
    def t(self) -> np.ndarray:
        """Every solver's time, s (N,) (a copy)."""
        return self._books[:, T].copy()

    def bind(self, k: int, solver: ContinuumSolver) -> None:
        """Make ``solver`` the batch's scene ``k`` (its arrays, geometry and parameters)."""
        if not isinstance(solver, ContinuumSolver):
            raise TypeError(f"a SolverBatch holds continuum solvers, got {type(solver).__name__}")
        entries = (solver._ws, solver._layout.geom, solver._layout.inlet_rows, solver._no_rows,
                   solver._law_params, solver._ws.U)
        fparams, iparams = solver.kernel_params()
        n = len(self._solvers)
        if self._fparams.shape[1] != len(fparams):
            self._fparams = np.zeros((n, len(fparams)))
            self._iparams = np.zeros((n, len(iparams)), dtype=np.int64)
        self._fparams[k] = fparams
        self._iparams[k] = iparams
        self._h_dry[k] = solver.config.h_dry
        self._mass_constants[k] = solver.mass_constants()
        self._scheduled[k] = bool(solver.scene.inlet_schedule)
        put_items(self._scene_lists, k, entries, self._held[k])
        replaced = self._solvers[k]
        if replaced is not None and replaced is not solver and replaced._books is self._rows[k]:
            replaced._books = replaced._books.copy()  # it keeps its bookkeeping, not the row
        self._solvers[k] = solver
        self._held[k] = entries
        if solver._books is not self._rows[k]:
            self._books[k] = solver._books
            solver._books = self._rows[k] = self._books[k]
        if self._diag_geometry[k] is not solver._layout.geom:
            self._bind_diagnostics(k, solver)

    def _bind_diagnostics(self, k: int, solver: ContinuumSolver) -> None:
        """The scene-constant inputs of solver k's diagnostics (grid, masks, obstacle rim)."""
        *arrays, fparams, iparams = solver._layout.diagnosis
        n = len(self._solvers)
        if self._diag_fparams.shape[1] != len(fparams):
            self._diag_fparams = np.zeros((n, len(fparams)))
            self._diag_iparams = np.zeros((n, len(iparams)), dtype=np.int64)
        self._diag_fparams[k] = fparams
        self._diag_iparams[k] = iparams
        put_items(self._diag, k, arrays)
        put_items(self._observing, k, (solver._layout.alpha, *solver._layout.remap.arrays))
        self._obs_shapes[k] = solver._layout.remap.scale.shape
        self._diag_geometry[k] = solver._layout.geom

    def _refresh(self) -> None:
        """Re-bind the solvers that swapped their state arrays (a step taken on their own) or
        whose bookkeeping another batch took over."""
        for k, (solver, held, row) in enumerate(zip(self._solvers, self._held, self._rows,
                                                     strict=True)):
            if held is None or solver is None or solver._ws is not held[0] or solver._books is not row:
                self.bind(k, cast(ContinuumSolver, solver))

    def advance(self, durations: np.ndarray, inlet: np.ndarray,
                active: np.ndarray | None = None) -> list[SolverDivergedError | None]:
        """Advance solver k by ``durations[k]`` s (> 0) with its inlet ``inlet[k]``, as
        ``solver.step(durations[k], inlet=inlet[k])`` does, for the ``active`` ones (default:
        all), on numba's current thread count (at most one thread per active scene).
        Returns per solver the error of a failed step (None: it reached its stop time); a
        failed solver stays at the time step before the failure, as a single one would.
        The scenes must have no ``inlet_schedule`` (the inlet is the call's)."""
        n = len(self._solvers)
        active = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        if (active & self._scheduled).any():
            raise ValueError("SolverBatch.advance steps with the inlet given per call: the "
                             "scenes must have no inlet_schedule (advance_to follows it)")
        self._refresh()
        books = self._books
        t_start = books[:, T].copy()
        books[active, INLET_ON] = np.asarray(inlet, dtype=bool)[active]
        durations = np.asarray(durations, dtype=float)
        stop = t_start + durations
        t_stop = np.where(active & (stop > t_start + _TIME_EPS), stop, t_start)
        errors = self._advance_bound(t_stop)
        done = active & np.array([error is None for error in errors])
        books[done, T] = t_start[done] + durations[done]
        return errors

    def advance_to(self, t_stop: np.ndarray) -> list[SolverDivergedError | None]:
        """Integrate solver k from its time to exactly ``t_stop[k]`` s (its own time: it
        stays) with its current inlet state, as its ``_advance_to`` does; one numba call,
        at most one thread per moving scene, the scenes handed to the threads one at a time
        as they become free (numba's chunks of one iteration: the scenes' costs differ with
        their inflow and flow extent). Returns per solver the error of a failed step (None:
        it reached ``t_stop[k]``)."""
        self._refresh()
        return self._advance_bound(t_stop)

    def _advance_bound(self, t_stop: np.ndarray) -> list[SolverDivergedError | None]:
        """:meth:`advance_to` of solvers just refreshed (their arrays and books bound)."""
        n = len(self._solvers)
        books = self._books
        t_reached = books[:, T].copy()
        t_stop = np.asarray(t_stop, dtype=float)
        steps = np.zeros(n, dtype=np.int64)
        status = np.zeros(n, dtype=np.int64)
        dt_fail = np.zeros(n)
        flows = np.zeros((n, 3))
        previous = numba.get_num_threads()
        numba.set_num_threads(min(previous, int((t_stop > t_reached).sum()) or 1))
        try:
            work, geom, rows_on, rows_off, law_params, _ = self._scene_lists
            with numba.parallel_chunksize(1):
                advance_scenes(work, geom, rows_on, rows_off, books[:, INLET_ON] != 0.0,
                               self._fparams, self._iparams, law_params, t_reached, t_stop,
                               steps, status, dt_fail, flows)
        finally:
            numba.set_num_threads(previous)
        account(books, t_reached, steps, flows, self._mass_constants[:, 3])
        errors: list[SolverDivergedError | None] = [None] * n
        for k in np.flatnonzero(status != OK).tolist():
            errors[k] = cast(ContinuumSolver, self._solvers[k])._step_error(
                float(dt_fail[k]), float(t_reached[k]))
        return errors

    def readings(self) -> tuple[np.ndarray, np.ndarray]:
        """Every solver's ``observe()`` fields and ``diagnostics()``, bit for bit, from one
        numba call on numba's current thread count (at most one thread per scene): (the fields
        h, u, v stacked (N, 3, ny, nx) -- m, m/s, an Observation's arrays
        (``solver._observation``) -- and the diagnostics as a table (N,
        len(DIAGNOSTIC_NAMES))). The scenes must share one observation grid."""
        n = len(self._solvers)
        self._refresh()
        shapes = set(self._obs_shapes)
        if len(shapes) > 1:
            raise ValueError(f"SolverBatch.readings needs one observation grid, the scenes have "
                             f"{sorted(shapes)} cells")
        fields = np.empty((n, 3, *cast(tuple, shapes.pop())))
        flow = np.empty((n, len(FLOW_NAMES)))
        sums = np.empty(n)
        U = self._scene_lists[5]
        previous = numba.get_num_threads()
        numba.set_num_threads(min(previous, n))
        try:
            read_scenes(U, *self._observing, self._h_dry, *self._diag, self._diag_fparams,
                        self._diag_iparams, GHOST, NUMPY_BUFFER, fields, flow, sums)
        finally:
            numba.set_num_threads(previous)
        density = self._mass_constants[:, 0]
        books = self._books
        masses = mass_readings(density, domain_mass(sums, *self._mass_constants.T),
                               books[:, VOLUME_IN], books[:, VOLUME_OUT], books[:, MASS0])
        table = np.column_stack([flow, *(masses[name] for name in MASS_NAMES)])
        return fields, table
