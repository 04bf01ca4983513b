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

import numba
import numpy as np
from numba import njit, prange

from ..base import _TIME_EPS
from ..errors import SolverDivergedError
from ..observation import Observation
from ..typed_lists import put_items
from .batch_diagnostics import FLOW_NAMES
from .batch_readings import NUMPY_BUFFER, read_scenes
from .fields import Geometry, Workspace
from .kernels import GHOST
from .solver import MASS_NAMES, ContinuumSolver, domain_mass, mass_readings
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
                   t, t_stop, steps, status, dt_fail):
    """Advance scene k from ``t[k]`` to ``t_stop[k]`` (s) for every k, one scene per thread.

    ``work``, ``geom``, ``rows_on``, ``rows_off`` and ``law_params`` are typed lists with one
    entry per scene: its solver's :class:`~solvers.continuum.fields.Workspace` (``out`` zeroed
    in its first three slots by the caller) and :class:`~solvers.continuum.fields.Geometry`,
    its inlet rows and the closed gate's (none), its friction law's parameters; ``inlet[k]``
    picks ``rows_on[k]`` or ``rows_off[k]`` as the inlet rows; ``fparams`` and ``iparams``
    (N, ...) hold each scene's kernel parameters. On return ``t[k]`` is the time reached,
    ``steps[k]`` the time steps taken, ``status[k]`` OK or BAD_STATE (then ``t[k]`` is the
    time before the failing step and ``dt_fail[k]`` its dt). The time loop is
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


class SolverBatch:
    """N continuum solvers stepped by one :func:`advance_scenes` call (see the module docstring).

    ``solvers`` may be replaced one by one (:meth:`bind`), e.g. when an env resets into a new
    scene; the batch re-reads a solver's arrays whenever they are not the ones it holds.
    """

    def __init__(self, solvers: Sequence[ContinuumSolver]):
        n = len(solvers)
        if n < 1:
            raise ValueError("a SolverBatch needs at least one solver")
        self._solvers: list[ContinuumSolver | None] = [None] * n
        self._held: list[tuple | None] = [None] * n
        """Per scene, the entries of the typed lists bound for it (its solver's arrays)."""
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
        self._h_dry = np.zeros(n)
        self._mass_constants = np.zeros((n, 4))
        """Per scene the density, dx, dy and area factor of its mass (:func:`domain_mass`)."""
        for k, solver in enumerate(solvers):
            self.bind(k, solver)

    def __len__(self) -> int:
        return len(self._solvers)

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
        put_items(self._scene_lists, k, entries, self._held[k])
        self._solvers[k] = solver
        self._held[k] = entries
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
        self._diag_geometry[k] = solver._layout.geom

    def _refresh(self, k: int) -> None:
        """Re-bind solver k if it swapped its state arrays (a step taken on its own)."""
        solver, held = self._solvers[k], self._held[k]
        if held is None or solver._ws is not held[0]:
            self.bind(k, solver)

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
        t_stop = np.zeros(n)
        for k, solver in enumerate(self._solvers):
            if active[k] and solver.scene.inlet_schedule:
                raise ValueError("SolverBatch.advance steps with the inlet given per call: the "
                                 "scenes must have no inlet_schedule (advance_to follows it)")
            t_stop[k] = solver._t
            if active[k]:
                solver._inlet_on = bool(inlet[k])
                stop = solver._t + float(durations[k])
                t_stop[k] = stop if stop > solver._t + _TIME_EPS else solver._t
        t_start = np.array([solver._t for solver in self._solvers])
        errors = self.advance_to(t_stop)
        for k, solver in enumerate(self._solvers):
            if errors[k] is None and active[k]:
                solver._t = float(t_start[k]) + float(durations[k])
        return errors

    def advance_to(self, t_stop: np.ndarray) -> list[SolverDivergedError | None]:
        """Integrate solver k from its time to exactly ``t_stop[k]`` s (its own time: it
        stays) with its current inlet state, as its ``_advance_to`` does; one numba call,
        at most one thread per moving scene, the scenes handed to the threads one at a time
        as they become free (numba's chunks of one iteration: the scenes' costs differ with
        their inflow and flow extent). Returns per solver the error of a failed step (None:
        it reached ``t_stop[k]``)."""
        n = len(self._solvers)
        for k, solver in enumerate(self._solvers):
            self._refresh(k)
            solver._ws.out[:3] = 0.0
        t_reached = np.array([solver._t for solver in self._solvers])
        t_stop = np.asarray(t_stop, dtype=float)
        steps = np.zeros(n, dtype=np.int64)
        status = np.zeros(n, dtype=np.int64)
        dt_fail = np.zeros(n)
        rows_inlet = np.array([s._inlet_on for s in self._solvers], dtype=np.bool_)
        previous = numba.get_num_threads()
        numba.set_num_threads(min(previous, int((t_stop > t_reached).sum()) or 1))
        try:
            work, geom, rows_on, rows_off, law_params, _ = self._scene_lists
            with numba.parallel_chunksize(1):
                advance_scenes(work, geom, rows_on, rows_off, rows_inlet, self._fparams,
                               self._iparams, law_params, t_reached, t_stop, steps, status,
                               dt_fail)
        finally:
            numba.set_num_threads(previous)
        errors: list[SolverDivergedError | None] = []
        for k, solver in enumerate(self._solvers):
            solver._account(float(t_reached[k]), int(steps[k]), solver._ws.out)
            errors.append(solver._step_error(float(dt_fail[k]), float(t_reached[k]))
                          if status[k] != OK else None)
        return errors

    def readings(self) -> tuple[list[Observation], np.ndarray, np.ndarray]:
        """Every solver's ``observe()`` and ``diagnostics()``, bit for bit, from one numba
        call on numba's current thread count (at most one thread per scene): (the
        Observations, their fields h, u, v stacked (N, 3, ny, nx) -- m, m/s, the
        Observations' own arrays -- and the diagnostics as a table (N, len(DIAGNOSTIC_NAMES))).
        The scenes must share one observation grid."""
        n = len(self._solvers)
        for k in range(n):
            self._refresh(k)
        shapes = {solver._layout.remap.scale.shape for solver in self._solvers}
        if len(shapes) > 1:
            raise ValueError(f"SolverBatch.readings needs one observation grid, the scenes have "
                             f"{sorted(shapes)} cells")
        fields = np.empty((n, 3, *shapes.pop()))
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
        books = np.array([(s._volume_in, s._volume_out, s._mass0) for s in self._solvers])
        density = self._mass_constants[:, 0]
        masses = mass_readings(density, domain_mass(sums, *self._mass_constants.T), *books.T)
        table = np.column_stack([flow, *(masses[name] for name in MASS_NAMES)])
        v_pa = flow[:, FLOW_NAMES.index("V_pa")].tolist()
        observations = [solver._observation(fields[k], v_pa[k])
                        for k, solver in enumerate(self._solvers)]
        return observations, fields, table
