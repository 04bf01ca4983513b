"""``LammpsSolver``: the DEM kind's scene, model and observations, integrated by LAMMPS.

It *is* granflow's DEM solver (:class:`~solvers.dem.solver.DEMSolver`) with another
integrator: the plan (parcels, strip / mirror / periodic sides, walls, inlet stream, keep
and counted boxes, time step) and every observation, diagnostic and plot extra are the
DEM's own code; at ``reset`` granflow builds its ParticleSystem at t = 0 as usual (initial
particles included), which is copied into LAMMPS (:mod:`solvers.lammps.translate` gives
the model) and then only serves as the template of the model's constants. Each
``_advance_to`` splits the interval into the DEM kind's steps, feeds the particles
granflow's inlet emits (:mod:`solvers.lammps.feed`) into LAMMPS's inlet zone window by
window, runs LAMMPS and gathers every atom back to coarse-grain it.

The same scene, config and seed give the same particles at the inlet at the same steps as
the ``dem`` kind, the same contact law (bit-identical single contacts) and the same
outflow; trajectories then diverge chaotically, as between thread counts of any parallel
DEM, and the flows agree statistically (``docs/scale-out.md``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..dem import kernels as K
from ..dem.cost import expected_parcels
from ..dem.solver import DEMSolver
from ..dem.walls import PrismWall
from ..errors import SolverDivergedError, SolverStopped
from ..registry import SolverCost
from ..scene import Scene
from .config import LammpsConfig
from .feed import InletFeed
from .overlap import worst_overlap
from .particles import Domain, DomainLedger, GatheredParticles
from .process import LammpsError
from .system import LammpsSystem
from .translate import MODEL_DIFFERENCES, PRISM_CORNERS, LammpsModel, lammps_restitution

__all__ = ["LammpsSolver", "estimate_cost", "model_for"]


def estimate_cost(scene: Scene, config: LammpsConfig) -> SolverCost:
    """Expected parcels of the DEM's plan with mirror walls, not images
    (:func:`solvers.dem.cost.expected_parcels`)."""
    return SolverCost(particles=expected_parcels(scene, config, images=False),
                      basis=f"config.particle_scale = {config.particle_scale:g}")


def refuse_untranslatable(scene: Scene) -> None:
    """Raise ValueError naming the first scene feature LAMMPS cannot run like granflow."""
    if scene.material.size_dispersity > 0.0:
        raise ValueError("material.size_dispersity > 0: granflow's rolling torque uses the "
                         "particle radius R, LAMMPS's the pair's R*, and their ratio differs "
                         "per pair of unequal spheres; the lammps kind needs size_dispersity = 0")


def model_for(solver: DEMSolver, feed_reach: float, ranks: int,
              corner_rounding: float = LammpsConfig.model_fields["corner_rounding"].default,
              ) -> LammpsModel:
    """The LAMMPS model of a DEM solver whose ParticleSystem is built (after ``_reset``):
    its walls, gravity and keep box, lengthened upstream by ``feed_reach`` (m), prisms'
    convex corners rounded by ``corner_rounding`` parcel radii."""
    sys_ = solver.system
    p = sys_.params
    c = solver.scene.chute
    stream = solver.inlet_stream
    x0 = min(p[K.KEEP_X0], stream.x_spawn - feed_reach)
    if sys_.periodic_y is not None:
        y_box = tuple(map(float, sys_.periodic_y))
    else:
        y_box = (float(p[K.KEEP_Y0]), float(p[K.KEEP_Y1]))
    z_top = min(float(p[K.KEEP_Z1]), max(0.05, 4.0 * stream.depth))
    box = ((float(x0), float(p[K.KEEP_X1])), y_box, (float(p[K.KEEP_Z0]), z_top))
    g = (c.g * math.sin(c.zeta), 0.0, -c.g * math.cos(c.zeta))
    x_release = stream.x_release if stream.u0 > 0.0 else None
    return LammpsModel(material=solver.parcel_material, walls=solver.walls(), gravity=g,
                       box=box, periodic_y=sys_.periodic_y is not None, x_release=x_release,
                       ranks=ranks, corner_radius=0.5 * corner_rounding * solver.parcel_diameter)


class LammpsSolver(DEMSolver):
    """granflow's DEM scene run by LAMMPS on ``config.ranks`` MPI ranks (module docstring)."""

    kind = "lammps"
    mirror_images = False  # LAMMPS has no mirror-image particles: a frictionless mirror wall

    def __init__(self, scene: Scene, config: LammpsConfig, recorder=None):
        """``recorder`` (a :class:`~solvers.lammps.batch.ScriptRecorder`) writes the LAMMPS
        input instead of running it (``granflow lammps export``)."""
        refuse_untranslatable(scene)
        super().__init__(scene, config)
        self._recorder = recorder
        self._lammps: LammpsSystem | None = None
        self.timings = {"lammps_s": 0.0, "driver_s": 0.0}

    # -- state ---------------------------------------------------------------------

    def _reset(self, seed: int | None) -> None:
        super()._reset(seed)
        template = self.system
        if not template.free.all():
            raise ValueError("the scene starts with glued (fixed) particles, which the lammps "
                             "kind does not translate")
        self.close()
        cfg = self.config
        self._template = template
        n0 = template.n
        self._feed = InletFeed(self.inlet_stream, self.parcel_material, template.dt,
                               0 if seed is None else int(seed), cfg.feed_window,
                               cfg.max_particles)
        self._id_offset = int(template.counters[K.NEXT_ID])
        self.model = model_for(self, self._feed.upstream_reach, cfg.ranks, cfg.corner_rounding)
        self._domain = Domain(float(template.params[K.DOM_X0]), float(template.params[K.DOM_X1]),
                              float(template.params[K.DOM_Y0]), float(template.params[K.DOM_Y1]))
        if self._recorder is not None:
            self._recorder.start(seed)
        self._lammps = LammpsSystem(self.model, template.dt, cfg.launch_command(),
                                    process=self._recorder)
        self._lammps.add(template.ids + 1, template.positions, template.velocities,
                         template.angular_velocities, template.radii)
        self._feed.inlet_on = self.inlet_on
        self._ledger = DomainLedger()
        self._ledger.inserted = n0
        self.timings = {"lammps_s": 0.0, "driver_s": 0.0}
        self._gather(0.0)

    def _gather(self, t: float) -> None:
        state = self._lammps.gather(t)
        self.system = GatheredParticles(state, self._domain, self._ledger, self._template,
                                        removed=self._ledger.inserted - len(state["id"]))
        worst, k = worst_overlap(state["pos"], state["radius"], self.model.walls,
                                 self.model.rounding,
                                 at_least=self.config.max_overlap_fraction)
        if worst > self.config.max_overlap_fraction:
            x, y, z = state["pos"][k]
            raise SolverDivergedError(
                f"overlap of {worst:.3g} radii exceeds max_overlap_fraction="
                f"{self.config.max_overlap_fraction:.3g} (contacts too soft for the impact "
                "speed: raise stiffness_scale or the material's youngs_modulus, or allow more "
                "with max_overlap_fraction)",
                t=t, where=f"particle id {int(state['id'][k]) - 1} at x={x:.5g} m, "
                           f"y={y:.5g} m, z={z:.5g} m")
        speed = np.linalg.norm(state["vel"], axis=1) if len(state["id"]) else np.zeros(0)
        too_fast = speed * self._lammps.dt > state["radius"]
        if too_fast.any():
            i = int(np.argmax(too_fast))
            x, y, z = state["pos"][i]
            raise SolverDivergedError(
                f"a particle at {speed[i]:.3g} m/s moves more than its radius in one step of "
                f"{self._lammps.dt:.3g} s, so contacts would be missed: lower dt_fraction",
                t=t, where=f"particle id {int(state['id'][i]) - 1} at x={x:.5g} m, "
                                f"y={y:.5g} m, z={z:.5g} m")

    def _advance_to(self, t_stop: float) -> None:
        start = time.perf_counter()
        busy0 = self._lammps.busy_s
        feed, lmp = self._feed, self._lammps
        if self.inlet_on != feed.inlet_on:
            if not self.inlet_on:
                lmp.delete_inlet_zone()
            feed.inlet_on = self.inlet_on
        duration = t_stop - self.t
        steps = max(1, math.ceil(duration / self._template.dt - 1e-9))
        dt = duration / steps
        chunk = max(1, int(self.config.feed_window / dt + 1e-6))
        t_now = self.t
        try:
            while steps > 0:
                if t_now > self.t:
                    try:
                        self._stop_point(t_now)
                    except SolverStopped:
                        self._gather(t_now)
                        raise
                k = min(chunk, steps)
                batch = feed.take(k * dt)
                lmp.add(batch["id"] + self._id_offset + 1, batch["pos"], batch["vel"],
                        batch["omg"], batch["radius"])
                self._ledger.inserted += len(batch["id"])
                lmp.run(k, dt, balance=True)
                steps -= k
                t_now += k * dt
            self._gather(t_stop)
        except LammpsError as err:
            raise SolverDivergedError(str(err), t=self.t, where="inside LAMMPS") from err
        total = time.perf_counter() - start
        busy = lmp.busy_s - busy0
        self.timings["lammps_s"] += busy
        self.timings["driver_s"] += total - busy

    def state(self) -> dict[str, Any]:
        """Not offered: the particles live in the LAMMPS processes, not in granflow."""
        raise NotImplementedError("checkpoints are offered by the dem kind only; the lammps kind's "
                                  "particles live in LAMMPS (use LAMMPS restart files in an exported run)")

    def restore(self, state: dict[str, Any]) -> None:
        """Not offered (see :meth:`state`)."""
        self.state()

    def close(self) -> None:
        """End the LAMMPS processes (a later ``reset`` starts new ones)."""
        if getattr(self, "_lammps", None) is not None and self._recorder is None:
            self._lammps.close()
            self._lammps = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # -- reporting -----------------------------------------------------------------

    def observe(self):
        start = time.perf_counter()
        try:
            return super().observe()
        finally:
            self.timings["driver_s"] += time.perf_counter() - start

    def diagnostics(self) -> dict[str, float]:
        start = time.perf_counter()
        try:
            return super().diagnostics()
        finally:
            self.timings["driver_s"] += time.perf_counter() - start

    def describe(self) -> dict[str, Any]:
        out = super().describe()
        cfg = self.config
        out.update(
            engine="LAMMPS (pair_style granular hertz/material, mindlin, rolling sds, "
                   "coeff_restitution damping with limit_damping; fix wall/gran)",
            ranks=cfg.ranks,
            launch_command=" ".join(cfg.launch_command()),
            lammps_restitution=lammps_restitution(self.parcel_material.restitution),
            model_differences=dict(MODEL_DIFFERENCES),
            lammps_box_m=[list(b) for b in self.model.box],
            inlet_feed="granflow's inlet (same seed and steps as the dem kind) fed into "
                       "LAMMPS's kinematic inlet zone every "
                       f"{cfg.feed_window} s of simulated time",
        )
        if any(isinstance(w, PrismWall) for w in self.model.walls):
            out["prism_corners"] = PRISM_CORNERS
            out["corner_radius_m"] = self.model.rounding
        return out
