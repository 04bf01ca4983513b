"""The depth-averaged continuum solver: time loop, boundary conditions, mass accounting.

The kernels (:mod:`solvers.continuum.kernels`) advance the conserved variables
(h, hu, hv); this module owns the time step (adaptive CFL), the ghost cells that
carry the boundary conditions, the friction law, and the translation of the
computed region (1D row, half or full domain) to the scene's observation grid.

Boundaries: the inlet at x_min imposes (h0, h0 u0, h0 v0) over its span while it is
on and is a closed gate (reflecting wall: zero mass flux, zero velocity) while it
is off or outside its span; x_max is a zero-gradient outflow; the sides are walls
(slip), open (zero-gradient) or periodic as the scene says; a symmetry plane is a
slip wall. Mass is density * h * area with the scene's ``material.density``, the
density carried by h (the paper's Eq. 15 convention, ``docs/density.md``).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from ..base import Solver
from ..errors import SolverDivergedError
from ..geometry import stagnation
from ..observation import Observation
from ..scene import CoulombFriction, MuIbFriction, Scene
from . import kernels as K
from . import numerics as NUM
from . import step as STEP
from .batch_diagnostics import FLOW_NAMES, diagnose_one, scene_inputs
from .batch_readings import NUMPY_BUFFER, observe_one, thickness_sum
from .config import SERIAL_CELLS, ContinuumConfig
from .cutcell import MERGE_BELOW, CutCells, build_cut_cells
from .fields import Geometry, Workspace
from .grid import ComputeGrid, build_grid
from .params import pack_floats, pack_ints
from .remap import ObservationRemap, build_remap

__all__ = ["BOOKS", "MASS_NAMES", "ContinuumSolver", "account", "domain_mass", "mass_readings"]

THETA = {"minmod": 1.3, "mc": 2.0}
"""Generalised-minmod parameter of each limiter (see :mod:`solvers.continuum.kernels`)."""

SCHEME_TEXT = {
    "kp-rk2": "Kurganov-Petrova central-upwind, second order, SSP-RK2 (two stages), adaptive CFL",
    "muscl-hancock": "unsplit MUSCL-Hancock (half-step predictor, HLL fluxes), second order, "
                     "one stage, adaptive CFL, draining-limited fluxes at wet/dry fronts",
}
"""What :meth:`ContinuumSolver.describe` says of each scheme."""
STENCIL_REACH = 2
"""Cells a disturbance travels in one flux evaluation (the second-order stencil); a step
reaches that times the scheme's stages."""
UNIFORM_TOL = 1e-12
"""Relative difference under which rows count as alike for the uniform block (see
:func:`solvers.continuum.kernels.uniform_columns`): far above round-off (1e-16), far below
any discretisation error."""


def _earth_pressure_params(scene: Scene) -> dict[str, float]:
    """The kernels' earth-pressure slots: K_x active and passive, tan^2 of the basal angle and
    the switching ramp (all 1, 1, 0, 1 for hydrostatic pressure, where they are not read)."""
    law = scene.friction
    ep = law.earth_pressure
    if ep is None:
        return {"k_act": 1.0, "k_pass": 1.0, "tan2_delta": 0.0, "k_ramp": 1.0}
    k_act, k_pass = ep.coefficients(law.basal_angle_deg)
    return {"k_act": k_act, "k_pass": k_pass,
            "tan2_delta": math.tan(math.radians(law.basal_angle_deg)) ** 2, "k_ramp": ep.ramp}


def _friction_params(scene: Scene) -> tuple[int, np.ndarray]:
    law = scene.friction
    if isinstance(law, CoulombFriction):
        return NUM.COULOMB, np.array([law.mu])
    if isinstance(law, MuIbFriction):
        return NUM.MU_IB, np.array([law.mu1, law.mu2, law.I_b1, law.I_b2, scene.material.diameter])
    return NUM.POULIQUEN, np.array([math.tan(math.radians(law.delta1_deg)),
                                  math.tan(math.radians(law.delta2_deg)), law.beta, law.L])


def _primary_text(scene: Scene) -> str | None:
    """Which obstacle the shock and vacuum diagnostics are read on, and where."""
    if not scene.obstacles:
        return None
    st = stagnation(scene.obstacles[0])
    return (f"obstacles[0] ({scene.obstacles[0].shape}) of {len(scene.obstacles)}: stagnation line "
            f"y = {st.y_line:.6g} m, front x = {st.x_front:.6g} m, size {st.width:.6g} m")


@dataclass(frozen=True)
class _Layout:
    """What a solver builds from its scene's geometry and its config, never writes, and so may
    share with other solvers of the same geometry (:func:`_layout`)."""

    grid: ComputeGrid
    threads: int
    cut: CutCells | None
    geom: Geometry
    inlet_rows: np.ndarray
    """Rows the open inlet feeds (NY,), bool, ghosts included."""
    uniform_rep: int
    """The uniform block's representative row (-1: no uniform block)."""
    ghost_rules: tuple[int, int]
    fluid_computed: np.ndarray
    fluid_full: np.ndarray
    x_obs: np.ndarray
    y_obs: np.ndarray
    remap: ObservationRemap
    diagnosis: tuple
    """The scene-constant inputs of the diagnostics (:func:`scene_inputs`)."""
    alpha: np.ndarray
    """Fluid fraction of every cell, ghosts included, with cut cells; (0, 0) without."""


LAYOUTS_KEPT = 8
"""Layouts :func:`_layout` keeps for reuse (a randomised env's episodes share one)."""
_layouts: list[tuple[tuple, _Layout]] = []
"""The latest layouts, newest last, with their keys (:func:`_layout_key`)."""
_layouts_lock = threading.Lock()


def _layout_key(scene: Scene, config: ContinuumConfig) -> tuple:
    """Every scene field a layout reads (the domain, obstacles, observation grid, and the
    inlet's span and cross-slope velocity and the initial blocks, which set the symmetry),
    and the config."""
    return (scene.chute, scene.obstacles, scene.obs_dx, scene.inlet.v0, scene.inlet_span(),
            scene.initial, config)


def _layout(scene: Scene, config: ContinuumConfig) -> _Layout:
    """The layout of ``scene`` under ``config``: one built before for an equal key, or a new
    one (then kept, the oldest of more than :data:`LAYOUTS_KEPT` dropped). Episodes of a
    randomised env differ in inlet thickness and speed or friction, not in layout, so they
    skip rebuilding the grid, cut cells and remap."""
    key = _layout_key(scene, config)
    with _layouts_lock:
        for k, (kept, layout) in enumerate(_layouts):
            if kept == key:
                _layouts.append(_layouts.pop(k))
                return layout
    layout = _build_layout(scene, config)
    with _layouts_lock:
        _layouts.append((key, layout))
        del _layouts[:-LAYOUTS_KEPT]
    return layout


def _build_layout(scene: Scene, config: ContinuumConfig) -> _Layout:
    grid = build_grid(scene, config)
    if config.threads is not None:
        threads = min(config.threads, numba.config.NUMBA_NUM_THREADS)
    else:
        threads = 1 if grid.nx * grid.ny < SERIAL_CELLS else numba.config.NUMBA_NUM_THREADS
    ny_tot = grid.shape[0]
    g = K.GHOST
    lo, hi = scene.inlet_span()
    rows = np.zeros(ny_tot, dtype=bool)
    rows[g:g + grid.ny] = (grid.y >= lo) & (grid.y <= hi) if grid.mode != "1d" else True
    # the uniform block needs rows that can all be alike: the inlet on all or none of them
    inlet_alike = rows[g:g + grid.ny].all() or not rows.any()
    uniform_rep = (g + grid.ny // 2 if config.fidelity == "auto" and grid.mode != "1d"
                   and grid.ny >= 5 and inlet_alike else -1)
    ghost_rules = _lateral_rules(scene.chute.lateral, grid.mode)
    K.fill_ghost_mask(grid.solid, *ghost_rules)
    cut = config.geometry == "cut-cell" and grid.mode != "1d" and bool(scene.obstacles)
    cells = build_cut_cells(scene, grid.x, grid.y, grid.dx, grid.dy, K.GHOST) if cut else None
    if cells is not None:
        K.fill_ghost_mask(cells.solid, *ghost_rules)
        geom = Geometry(cells.solid, cells.alpha < 1.0, cells.alpha, cells.ap_x, cells.ap_y,
                        cells.wall_normals(grid.dx, grid.dy), *cells.wall_pieces(grid.dx, grid.dy),
                        *cells.merged)
    else:
        none = np.ones((0, 0))
        no_merge = np.zeros(0, dtype=np.int64)
        geom = Geometry(grid.solid, grid.solid, none, none, none, np.zeros((3, 0, 0)), no_merge,
                        np.zeros((3, 0)), no_merge, no_merge)
    fluid_computed = ~geom.solid[grid.interior]
    x_obs, y_obs = scene.obs_axes()
    remap = build_remap(grid, scene, None if cells is None else cells.alpha[grid.interior])
    fluid_full = grid.expand(fluid_computed)
    diagnosis = scene_inputs(grid, scene, config.h_dry, fluid_computed, fluid_full)
    alpha = np.zeros((0, 0)) if cells is None else cells.alpha
    return _Layout(grid=grid, threads=threads, cut=cells, geom=geom, inlet_rows=rows,
                   uniform_rep=uniform_rep, ghost_rules=ghost_rules,
                   fluid_computed=fluid_computed, fluid_full=fluid_full,
                   x_obs=x_obs, y_obs=y_obs, remap=remap, diagnosis=diagnosis,
                   alpha=alpha)


BOOKS = ("t", "volume_in", "volume_out", "mass0", "steps", "cell_updates", "inlet_on")
"""A solver's bookkeeping, the slots of its ``_books`` array (a SolverBatch's table holds one
row per scene): time (s), volumes that came in and went out (m^3), mass at reset (kg), time
steps and cells computed since reset, inlet on (1) or off (0)."""
T, VOLUME_IN, VOLUME_OUT, MASS0, STEPS, CELL_UPDATES, INLET_ON = range(len(BOOKS))


def account(books, t, steps, out, area) -> None:
    """Book marches that reached ``t`` (s) in ``steps`` time steps with the accumulators
    ``out`` (inflow, outflow volumes per area factor, cells computed) on grids of area factor
    ``area``: into a solver's ``books`` (:data:`BOOKS`) with scalars, or a batch's (N, BOOKS)
    with arrays (N,) and ``out`` (N, 3)."""
    books[..., T] = t
    books[..., STEPS] += steps
    books[..., VOLUME_IN] += out[..., 0] * area
    books[..., VOLUME_OUT] += out[..., 1] * area
    books[..., CELL_UPDATES] += out[..., 2]


def _booked(slot: int, kind: type, doc: str) -> property:
    """The attribute kept in slot ``slot`` of a solver's ``_books``, read as ``kind``."""
    def get(self):
        return kind(self._books[slot])

    def put(self, value) -> None:
        self._books[slot] = value
    return property(get, put, doc=doc)


MASS_NAMES = ("mass", "mass_in", "mass_out", "mass_balance")
"""The mass diagnostics (kg) of :func:`mass_readings`, in the order ``diagnostics()`` lists them."""


def domain_mass(thickness_sum, density, dx, dy, area_factor):
    """Mass in the domain, kg, from the sum of the computed cells' thickness (m; times their
    fluid fraction with cut cells), the density (kg/m^3), the cell size (m) and the grid's
    area factor (the whole width over the computed part); scalars or arrays alike."""
    return density * thickness_sum * dx * dy * area_factor


def mass_readings(density, mass, volume_in, volume_out, mass0) -> dict:
    """The :data:`MASS_NAMES` readings, kg, from the mass in the domain (kg), the volumes
    that came in and went out (m^3) and the mass at reset (kg); scalars or arrays alike.
    ``mass_balance`` is mass - mass0 - mass_in + mass_out: zero to round-off."""
    return {"mass": mass, "mass_in": density * volume_in, "mass_out": density * volume_out,
            "mass_balance": mass - mass0 - density * (volume_in - volume_out)}


def _lateral_rules(lateral: str, mode: str) -> tuple[int, int]:
    """Ghost rules (south, north) for the scene's sides and the computed region."""
    if mode == "1d":
        return K.COPY, K.COPY
    rule = {"wall": K.MIRROR, "open": K.COPY, "periodic": K.WRAP}[lateral]
    if mode == "half":
        # the top of the lower half is the symmetry plane; a symmetric periodic
        # scene is mirror-symmetric about y_min as well
        return (K.MIRROR if lateral == "periodic" else rule), K.MIRROR
    return rule, rule


class ContinuumSolver(Solver):
    """Second-order finite volumes for the paper's Eqs. (2)-(6), either scheme of
    :class:`~solvers.continuum.config.ContinuumConfig`."""

    kind = "continuum"

    _t = _booked(T, float, "Simulated time, s.")
    _inlet_on = _booked(INLET_ON, bool, "Whether the inlet delivers now.")
    _volume_in = _booked(VOLUME_IN, float, "Volume that came in since reset, m^3.")
    _volume_out = _booked(VOLUME_OUT, float, "Volume that went out since reset, m^3.")
    _mass0 = _booked(MASS0, float, "Mass at reset, kg.")
    steps = _booked(STEPS, int, "Time steps taken since reset.")
    cell_updates = _booked(CELL_UPDATES, int, "Sum over steps of the cells computed (active "
                                              "cells) since reset.")

    def __init__(self, scene: Scene, config: ContinuumConfig):
        self._books = np.zeros(len(BOOKS))
        """The bookkeeping (:data:`BOOKS`); a row of its SolverBatch's table while bound."""
        super().__init__(scene, config)
        self._take_scene_params()
        self._theta = THETA[config.limiter]
        self._skip_dry = config.fidelity == "auto"
        self._scheme = STEP.KP_RK2 if config.scheme == "kp-rk2" else STEP.MUSCL_HANCOCK
        self._layout = layout = _layout(scene, config)
        self.grid = grid = layout.grid
        self._no_rows = np.zeros_like(layout.inlet_rows)
        self._ws = Workspace.allocate(grid.shape, self._layout.threads,
                                      two_stage=STEP.STAGES[self._scheme] == 2,
                                      cut=self._layout.cut is not None)

    def _take_scene_params(self) -> None:
        """The scene's parameters outside the layout: gravity along and normal to the bed
        (m/s^2) and the friction law."""
        zeta = self.scene.chute.zeta
        self._g_n = self.scene.chute.g * math.cos(zeta)
        self._g_x = self.scene.chute.g * math.sin(zeta)
        self._law, self._law_params = _friction_params(self.scene)

    def rescene(self, scene: Scene) -> bool:
        """Take ``scene`` when it has this solver's layout (an equal :func:`_layout_key`: the
        same domain, obstacles, observation grid, inlet span, v0 and initial blocks), so only
        what the kernels take as parameters differs (inlet h0 and u0, friction, material):
        the grid, remap and work arrays stay, reset() clears them as new."""
        if scene is not self.scene and _layout_key(scene, self.config) != _layout_key(
                self.scene, self.config):
            return False
        self.scene = scene
        self._take_scene_params()
        return True

    # -- state --------------------------------------------------------------

    def _reset(self, seed: int | None) -> None:
        self._ws.clear()
        self._place_initial_blocks()
        self._mass0 = self.mass()
        self._volume_in = 0.0
        self._volume_out = 0.0
        self.steps = 0
        self.cell_updates = 0

    def _place_initial_blocks(self) -> None:
        """Cells whose centres lie in a block of ``scene.initial`` take its state."""
        grid, c = self.grid, self.scene.chute
        h, m, n = (a[grid.interior] for a in self._ws.U)
        fluid = self._layout.fluid_computed
        for block in self.scene.initial:
            (x0, x1), (y0, y1) = block.x_range, block.y_range or (c.y_min, c.y_max)
            inside = np.outer((grid.y >= y0) & (grid.y <= y1), (grid.x >= x0) & (grid.x <= x1))
            inside &= fluid
            h[inside] = block.h
            m[inside] = block.h * block.u
            n[inside] = block.h * block.v

    # -- time loop -----------------------------------------------------------

    def _advance_to(self, t_stop: float) -> None:
        previous = numba.get_num_threads()
        numba.set_num_threads(self._layout.threads)
        try:
            self._march(t_stop)
        finally:
            numba.set_num_threads(previous)

    def kernel_params(self) -> tuple[np.ndarray, np.ndarray]:
        """(float, integer) parameter arrays of :func:`solvers.continuum.step.advance` for this
        scene and config (:mod:`solvers.continuum.params`)."""
        grid, inlet, cfg = self.grid, self.scene.inlet, self.config
        fparams = pack_floats(theta=self._theta, g_n=self._g_n, g_x=self._g_x, h_dry=cfg.h_dry,
                              cfl=cfg.courant, dx=grid.dx, dy=grid.dy, h_in=inlet.h0,
                              m_in=inlet.h0 * inlet.u0, n_in=inlet.h0 * inlet.v0,
                              uniform_tol=UNIFORM_TOL, **_earth_pressure_params(self.scene))
        iparams = pack_ints(south=self._layout.ghost_rules[0], north=self._layout.ghost_rules[1],
                            use_y=grid.mode != "1d", skip_dry=self._skip_dry,
                            reach=STENCIL_REACH * STEP.STAGES[self._scheme],
                            wrap=self.scene.chute.lateral == "periodic" and grid.mode == "full",
                            law=self._law, rep=self._layout.uniform_rep, scheme=self._scheme,
                            cut=self._layout.cut is not None,
                            earth=self.scene.friction.earth_pressure is not None)
        return fparams, iparams

    def _march(self, t_stop: float) -> None:
        """The time loop: one CFL-limited step (:func:`solvers.continuum.step.advance`, or its
        serial twin on one thread) after another until ``t_stop``."""
        fparams, iparams = self.kernel_params()
        advance = STEP.advance if self._layout.threads > 1 else STEP.advance_serial
        rows = self._layout.inlet_rows if self._inlet_on else self._no_rows
        out = self._ws.out
        out[:3] = 0.0  # the kernel accumulates inflow, outflow and cells computed over the steps
        t, steps = self._t, 0
        try:
            while t < t_stop:
                self._stop_point(t)
                dt = advance(self._ws, self._layout.geom, rows, fparams, iparams, self._law_params,
                             t_stop - t)
                if dt == 0.0:  # nothing moves and nothing comes in
                    break
                error = self._step_error(dt, t)
                if error is not None:
                    raise error
                self._ws = self._ws.swapped()
                t = t + dt if t_stop - t > dt else t_stop
                steps += 1
        finally:
            account(self._books, t, steps, out, self.grid.area_factor)

    def _step_error(self, dt: float, t: float) -> SolverDivergedError | None:
        """The error of a time step ``dt`` (s) taken at ``t`` (s) that failed (negative: a bad
        thickness in the workspace's ``bad``; collapsed: below 1e-12 s), else None."""
        if dt < 0.0:
            j = int(np.argmax(self._ws.bad >= 0))
            return SolverDivergedError("non-finite or negative thickness", t=t,
                                       where=self._cell_text(j, int(self._ws.bad[j])))
        if dt < 1e-12 * (t if t > 1.0 else 1.0):
            return SolverDivergedError("time step collapsed (dt < 1e-12 s)", t=t,
                                       where=self._where_fastest())
        return None

    def _cell_text(self, j: int, i: int) -> str:
        g = K.GHOST
        x = self.grid.x[min(max(i - g, 0), self.grid.nx - 1)]
        y = self.grid.y[min(max(j - g, 0), self.grid.ny - 1)]
        return f"cell (i={i - g}, j={j - g}) at x={x:.4f} m, y={y:.4f} m"

    def _where_fastest(self) -> str:
        j = int(np.argmax(self._ws.ax))
        h, m, _ = self._ws.U
        i = int(np.argmax(np.abs(m[j]) / np.maximum(h[j], self.config.h_dry)))
        return self._cell_text(j, i)

    # -- outputs -------------------------------------------------------------

    def _full_fields(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """h (m), m and n (m^2/s) on the whole computed width (compute-grid resolution)."""
        inner = self.grid.interior
        h, m, n = (a[inner] for a in self._ws.U)
        return self.grid.expand(h), self.grid.expand(m), self.grid.expand(n, odd=True)

    def observe(self) -> Observation:
        out = np.empty((3, *self._layout.remap.scale.shape))
        observe_one(self._ws.U, self._layout.alpha, *self._layout.remap.arrays, self.config.h_dry,
                    K.GHOST, out)
        return self._observation(out, self._mean_speed(), self._t, self._inlet_on)

    def _observation(self, fields: np.ndarray, V_pa: float, t: float, inlet: bool) -> Observation:
        """The Observation of a state at time ``t`` (s) with the inlet ``inlet`` from its
        remapped ``fields`` (3, ny, nx): h (m), u, v (m/s)
        (:func:`~solvers.continuum.batch_readings.observe_one`) and V_pa, m/s."""
        return Observation(t=t, h=fields[0], u=fields[1], v=fields[2], V_pa=V_pa,
                           x=self._layout.x_obs, y=self._layout.y_obs, solid=self._layout.remap.solid,
                           inlet=inlet)

    def _mean_speed(self) -> float:
        """V_pa over the computed cells (equal to the whole width's: the reductions mirror or
        broadcast them), m/s."""
        h, m, n = (a[self.grid.interior] for a in self._ws.U)
        return K.mean_speed(h, m, n, self._layout.fluid_computed, self.config.h_dry)

    def mass(self) -> float:
        """Mass in the domain, kg."""
        total = thickness_sum(self._ws.U[0], self._layout.alpha, K.GHOST, NUMPY_BUFFER)
        return domain_mass(total, *self.mass_constants())

    def mass_constants(self) -> tuple[float, float, float, float]:
        """(density, kg/m^3; dx, dy, m; area factor) of :func:`domain_mass`."""
        grid = self.grid
        return self.scene.material.density, grid.dx, grid.dy, grid.area_factor

    def diagnostics(self) -> dict[str, float]:
        """Shock, vacuum and front (:mod:`solvers.diagnostics`), V_pa, V_pa_wet (m/s) and masses (kg).

        Read on the compute grid (finer than the observation grid) in compiled code
        (:mod:`solvers.continuum.batch_diagnostics`: :func:`solvers.diagnostics.flow_diagnostics`'
        readings and V_pa_wet bit for bit, V_pa the observation's). ``mass_balance`` is
        mass - mass_in + mass_out (the domain starts empty): zero to round-off.
        """
        out = np.empty((1, len(FLOW_NAMES)))
        diagnose_one(self._ws.U, *self._layout.diagnosis, out[0])
        values = dict(zip(FLOW_NAMES, out[0].tolist(), strict=True))
        values.update(self.mass_diagnostics())
        return values

    def mass_diagnostics(self) -> dict[str, float]:
        """mass, mass_in, mass_out and mass_balance (kg) of :meth:`diagnostics`."""
        return mass_readings(self.scene.material.density, self.mass(), self._volume_in,
                             self._volume_out, self._mass0)

    def _earth_pressure_text(self) -> str:
        law = self.scene.friction
        if law.earth_pressure is None:
            return "earth pressure 0.5 g h^2 cos(zeta)"
        k = _earth_pressure_params(self.scene)
        return (f"earth pressure 0.5 K g h^2 cos(zeta) with Savage-Hutter's K (internal angle "
                f"{law.earth_pressure.internal_deg:g} deg, basal {law.basal_angle_deg:.4g} deg): "
                f"K_x {k['k_act']:.4f} active (du/dx >= 0) to {k['k_pass']:.4f} passive "
                f"(compressive strain rate -(du/dx) sqrt(h / (g cos zeta)) >= "
                f"{law.earth_pressure.ramp:g}), K_y likewise by dv/dy; dt also bounded by the "
                f"switch's bulk viscosity, dt <= dx^2 / nu")

    def describe(self) -> dict[str, Any]:
        grid = self.grid
        law = self.scene.friction
        return {
            "solver": "continuum",
            "model": f"depth-averaged mass and momentum (Eqs. 2-6), {self._earth_pressure_text()}, "
                     "basal friction as a non-reversing projection",
            "scheme": SCHEME_TEXT[self.config.scheme],
            "limiter": self.config.limiter,
            "cfl": self.config.courant,
            "mode": grid.mode,
            "reductions": list(grid.reasons) + ([
                "columns where every row holds the same state with v = 0 (the uniform inflow) "
                "are computed on one row and copied to the others (their y-fluxes cancel; rows "
                f"alike to {UNIFORM_TOL:g} relative)"]
                if self._layout.uniform_rep >= 0 else []),
            "grid": {"nx": grid.nx, "ny": grid.ny, "dx": grid.dx, "dy": grid.dy,
                     "ny_full_width": grid.ny_full},
            "skip_dry_cells": self._skip_dry,
            "threads": self._layout.threads,
            "dry_threshold_m": self.config.h_dry,
            "friction": law.model_dump(),
            "obstacles": ("slip walls on the staircase of cells whose centres lie inside an obstacle"
                          if self._layout.cut is None else
                          "cut cells: fluid fractions and face apertures of the exact obstacle "
                          f"shapes, cells below {MERGE_BELOW:g} fluid merged with a neighbour, slip walls"),
            "diagnostics_obstacle": _primary_text(self.scene),
        }
