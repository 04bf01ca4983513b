"""``DEMSolver``: the scene's chute flow as Hertz-Mindlin parcels behind the Solver interface.

The scene becomes a :class:`~solvers.dem.particles.ParticleSystem`: a frictional flat base
(the material's wall friction), every cylinder, lateral walls / periodic sides / open sides
as the scene says, gravity g (sin zeta, 0, -cos zeta), an inlet stream upstream of x_min
at the scene's mass flow rate (:mod:`solvers.dem.inlet`), the scene's ``initial`` blocks
as an unsettled seeded packing (:mod:`solvers.dem.packing`) and removal past x_max (and
through open sides). Observations are coarse-grained on the scene's grid with a Gaussian
kernel of ``cg_width`` parcel diameters (:mod:`solvers.dem.coarse_grain`): ``h`` is the
continuum's depth, mass / (rho_s area) with rho_s the scene's ``material.density``
(``docs/density.md``: the solid-equivalent thickness when the parcels carry rho_s
themselves, the depth of a layer at ``material.solid_fraction`` when they are rho_s / phi
dense), and the free-surface height and column solid fraction (solid volume over
free-surface height) are the extra fields ``surface_height`` and ``solid_fraction``.
The scene's ``friction`` law is the continuum's; the DEM's basal friction is the
material's particle-wall friction. A scene feature the DEM cannot represent raises
:class:`~solvers.errors.SceneNotSupportedError` naming the field.

Reductions (all reported by ``describe()``): parcels of diameter ``particle_scale`` x d
with the scene's mass flow; Young's modulus x ``stiffness_scale``; the half domain of a
mirror-symmetric scene (fields, masses and V_pa are those of the whole scene) with
``fidelity="half"``, and with ``"auto"`` unless an obstacle lies on the mirror line: the
parcels near the mirror line interact with their mirror images
(:mod:`solvers.dem.mirror`), as they would with their mirror partners in the whole width
(an obstacle cut by the line is kept as its half; the image-free ``lammps`` kind ends its
half domain at a frictionless mirror wall instead). No parcel centre comes closer to the
plane than its radius, so the columns along the line read a thinner layer than the whole
width's, where parcels cross the line, and the shock in front of an obstacle on the line is
read there (paper preset, 4 mm parcels, 3 seeds: h2 7 % and u1 15 % below the whole
width's, beyond the seeds' spread, V_pa within it; ``docs/dem-reference.md``). ``lateral_width``
simulates a strip about the centre line (periodic and standing for the whole width when
the scene is one-dimensional). Particle counts in the diagnostics are simulated parcels
(mirror images are never counted).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..base import Solver
from ..diagnostics import flow_diagnostics, mean_speeds, obstacle_mask
from ..errors import SceneNotSupportedError
from ..geometry import stagnation
from ..observation import Observation
from ..scene import Scene
from .coarse_grain import ColumnFields, column_fields, side_view
from .config import DEMConfig
from .inlet import InletStream
from .packing import pack_blocks
from .parcels import ParcelPlan
from .particles import ParticleSystem
from .prism_walls import PrismWall, prism_walls_from_polygons
from .walls import CylinderWall, PlaneWall

__all__ = ["DEMSolver"]

UPSTREAM_KEEP = 10.0
"""Particles more than this many inlet spacings upstream of the inlet zone are removed."""


class DEMSolver(Solver):
    """Hertz-Mindlin DEM of the scene (see the module docstring)."""

    kind = "dem"
    mirror_images = True
    """A mirror side is a plane of mirror-image parcels (False: a frictionless wall)."""

    def __init__(self, scene: Scene, config: DEMConfig):
        super().__init__(scene, config)
        m = scene.material
        self.plan = ParcelPlan.of(scene, config, self.mirror_images)
        """The parcel plan (size, spread, density, strip, expected count) of this run."""
        self.parcel_diameter = self.plan.diameter
        self.size_spread = self.plan.spread
        self.parcel_density = self.plan.density
        self.parcel_material = m.model_copy(update={
            "diameter": self.parcel_diameter,
            "density": self.parcel_density,
            "solid_fraction": None,
            "youngs_modulus": m.youngs_modulus * config.stiffness_scale,
        })
        self._depth_per_solid = self.parcel_density / m.density
        """h per solid-equivalent depth: 1 / phi with a solid fraction, else 1."""
        self.strip = self.plan.strip
        c = scene.chute
        span = self.plan.inlet_span
        if not span[1] > span[0]:
            raise ValueError(f"the simulated strip y in [{self.strip.lo}, {self.strip.hi}] m "
                             f"misses the inlet span {scene.inlet_span()}; widen lateral_width")
        inlet = scene.inlet
        self._stream = InletStream(
            x_release=c.x_min, y_span=span, h0=inlet.h0, u0=inlet.u0, v0=inlet.v0,
            profile=inlet.profile, basal_ratio=inlet.basal_velocity_ratio,
            density=self.parcel_density, diameter=self.parcel_diameter,
            dispersity=self.size_spread, carried_density=m.density,
            solid_fraction=config.inlet_solid_fraction, jam_release=config.inlet_jam_release)
        self._check_initial_blocks()
        self.expected_particles = self._expected_particles()
        if self.expected_particles > config.max_particles:
            raise ValueError(
                f"the scene needs about {self.expected_particles} parcels in the domain "
                f"(inlet mass flow x domain length / u0), more than max_particles="
                f"{config.max_particles}; raise max_particles, particle_scale (now "
                f"{config.particle_scale}) or narrow lateral_width"
            )
        self._x, self._y = scene.obs_axes()
        self._solid = obstacle_mask(self._x, self._y, scene)
        self.system: ParticleSystem

    @property
    def inlet_stream(self) -> InletStream:
        """The inlet stream (geometry and schedule) the particle system is fed by."""
        return self._stream

    def set_clock(self, t: float) -> None:
        """Set the solver's time to ``t`` s and the inlet to the scene's schedule there (for
        drivers that load a state computed elsewhere, e.g. an imported LAMMPS dump)."""
        self._t = float(t)
        self._inlet_on = self.scene.inlet_on_at(self._t)

    def _check_initial_blocks(self) -> None:
        """Refuse, by field name, initial blocks the simulated strip cannot hold."""
        c, s = self.scene.chute, self.strip
        if s.tiled:
            return
        for k, block in enumerate(self.scene.initial):
            y0, y1 = block.y_range or (c.y_min, c.y_max)
            lo = s.lo if s.mirror_y is None else 2.0 * s.mirror_y - s.hi
            if y0 < lo - 1e-12 or y1 > s.hi + 1e-12:
                raise SceneNotSupportedError(
                    f"initial[{k}].y_range ({y0}, {y1}) m reaches outside the simulated strip "
                    f"y in [{lo}, {s.hi}] m (lateral_width={self.config.lateral_width}): its "
                    "material there would be lost; widen lateral_width or drop it",
                    field=f"initial[{k}].y_range")

    def _expected_particles(self) -> int:
        blocks = self.plan.block_parcels
        if blocks > self.config.max_particles:
            raise SceneNotSupportedError(
                f"the initial blocks hold about {int(blocks)} parcels, more than max_particles="
                f"{self.config.max_particles}; raise max_particles or particle_scale, or thin "
                "initial[].h", field="initial")
        return int(math.ceil(self.plan.expected_parcels))

    def walls(self) -> list[PlaneWall | CylinderWall | PrismWall]:
        """The run's walls: the base, the strip's wall (and image-free mirror) sides and
        the obstacles reaching into the strip."""
        s = self.strip
        walls: list[PlaneWall | CylinderWall | PrismWall] = [PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))]
        for side, y, normal in ((s.lo_side, s.lo, 1.0), (s.hi_side, s.hi, -1.0)):
            if side == "wall":
                walls.append(PlaneWall((0.0, y, 0.0), (0.0, normal, 0.0)))
            elif side == "mirror" and not self.mirror_images:
                walls.append(PlaneWall((0.0, y, 0.0), (0.0, normal, 0.0), friction=0.0,
                                       rolling_friction=0.0))
        reach = self.parcel_diameter
        for k, ob in enumerate(self.scene.obstacles):
            if getattr(ob, "vertices", None) is not None:  # a polygon prism (issue 24)
                walls.extend(prism_walls_from_polygons([ob.vertices], labels=[f"obstacles[{k}]"]))
            elif ob.center[1] + ob.radius > s.lo - reach and ob.center[1] - ob.radius < s.hi + reach:
                walls.append(CylinderWall(ob.center, ob.radius))
        return walls

    def _reset(self, seed: int | None) -> None:
        c, s, cfg = self.scene.chute, self.strip, self.config
        margin = 2.0 * self._stream.spacing
        y_keep = (s.lo if s.lo_side == "open" else s.lo - margin,
                  s.hi if s.hi_side == "open" else s.hi + margin)
        keep = ((self._stream.x_spawn - UPSTREAM_KEEP * self._stream.spacing, c.x_max),
                y_keep, (-margin, max(1.0, 2.0 * c.length)))
        domain = ((c.x_min, c.x_max), (s.lo, s.hi), keep[2])
        zeta = c.zeta
        mirrors = [(y, sign) for side, y, sign in ((s.lo_side, s.lo, 1.0), (s.hi_side, s.hi, -1.0))
                   if side == "mirror" and self.mirror_images]
        pos, vel, rad = pack_blocks(self.scene.initial, (c.x_min, c.x_max), (s.lo, s.hi),
                                    (c.y_min, c.y_max), self.scene.obstacles, self.parcel_diameter,
                                    self.size_spread, 0 if seed is None else int(seed),
                                    solid_per_depth=1.0 / self._depth_per_solid)
        self.system = ParticleSystem(
            pos, rad, self.parcel_material, velocities=vel, walls=self.walls(),
            gravity=(c.g * math.sin(zeta), 0.0, -c.g * math.cos(zeta)),
            dt_fraction=cfg.dt_fraction,
            periodic_y=(s.lo, s.hi) if s.lo_side == "periodic" else None,
            keep=keep, domain=domain, inlet=self._stream,
            drag=(cfg.air_density, cfg.air_viscosity) if cfg.air_drag else None,
            max_overlap_fraction=cfg.max_overlap_fraction, max_particles=cfg.max_particles,
            resort_interval=cfg.resort_interval, seed=0 if seed is None else int(seed),
            threads=cfg.threads, mirrors=mirrors)
        self.system.inlet_on = self._inlet_on

    def _advance_to(self, t_stop: float) -> None:
        self.system.inlet_on = self._inlet_on
        self.system.advance(t_stop - self.t, between=self._stop_point)

    # -- observation -------------------------------------------------------------

    @property
    def _scale(self) -> float:
        """Scene mass represented by one simulated kilogram."""
        s = self.strip
        if s.tiled:
            return self.scene.chute.width / s.width
        return 2.0 if s.mirror_y is not None else 1.0

    def _columns(self, width: float) -> ColumnFields:
        """Column fields with a Gaussian kernel of ``width`` m (0: the spheres' volumes)."""
        sys_, c, s = self.system, self.scene.chute, self.strip
        n = sys_.n
        nx, ny = len(self._x), len(self._y)
        x_edges = (c.x_min, c.length / nx, nx)
        if s.tiled:
            y_edges, fluid = (s.lo, s.width, 1), np.ones((1, nx), bool)
        else:
            y_edges, fluid = (c.y_min, c.width / ny, ny), ~self._solid
        periodic = s.tiled or (s.lo_side == "periodic" and s.hi_side == "periodic")
        return column_fields(sys_.pos[:n], sys_.vel[:n], sys_.rad[:n], sys_.mass[:n],
                             sys_.in_domain_mask, x_edges, y_edges, s.mirror_y, width=width,
                             periodic_y=periodic, fluid=fluid)

    def coarse_grained(self, cg_width: float | None = None) -> Observation:
        """The observation coarse-grained with a kernel of ``cg_width`` parcel diameters
        (default: the config's ``cg_width``); for studies of the knob."""
        return self._coarse_grained(cg_width)[0]

    def _coarse_grained(self, cg_width: float | None) -> tuple[Observation, ColumnFields]:
        width = self.config.cg_width if cg_width is None else float(cg_width)
        cols = self._columns(width * self.parcel_diameter)
        shape = self._solid.shape
        depth = cols.thickness * self._depth_per_solid
        fields = [np.broadcast_to(f, shape).copy() for f in
                  (depth, cols.u, cols.v, cols.surface, cols.solid_fraction)]
        for f in fields:
            f[self._solid] = 0.0
        h, u, v, surface, phi = fields
        obs = Observation(t=self.t, h=h, u=u, v=v, V_pa=self.particle_speed(), x=self._x,
                          y=self._y, solid=self._solid, inlet=self._inlet_on,
                          surface_height=surface, solid_fraction=phi)
        return obs, cols

    def particle_speed(self) -> float:
        """V_pa: mean speed of the particles in the domain (Eq. 16 over N_p), m/s."""
        sys_ = self.system
        inside = sys_.in_domain_mask
        if not inside.any():
            return 0.0
        return float(np.linalg.norm(sys_.vel[: sys_.n][inside], axis=1).mean())

    def observe(self) -> Observation:
        return self.coarse_grained()

    def diagnostics(self) -> dict[str, float]:
        obs, cols = self._coarse_grained(None)
        h, u, v = obs.h, obs.u, obs.v
        out = flow_diagnostics(h, u, v, self._x, self._y, self._solid, self.scene,
                               surface=obs.surface_height)
        sys_ = self.system
        n = sys_.n
        inside = sys_.in_domain_mask
        mass = float(sys_.mass[:n][inside].sum()) * self._scale
        entered, left = (m * self._scale for m in sys_.domain_mass_flows())
        counts = sys_.counts()
        phi_b = cols.bulk_solid_fraction(self.parcel_diameter)
        out.update(
            V_pa=self.particle_speed(),
            V_pa_wet=mean_speeds(h, u, v, self._solid)[1],
            mass=mass,
            mass_in=entered,
            mass_out=left,
            mass_balance=mass - entered + left,
            n_particles=float(inside.sum()),
            n_simulated=float(n),
            solid_fraction=math.nan if phi_b is None else phi_b,
            **{k: float(v) for k, v in counts.items()},
        )
        return out

    def describe(self) -> dict[str, Any]:
        s, cfg, sys_ = self.strip, self.config, self.system
        return {
            "model": "Hertz-Mindlin soft spheres with Mindlin tangential history, Coulomb limit "
                     "and constant-torque rolling friction (paper Appendix B); velocity Verlet",
            "rolling_resistance_radius": "R: distance from the particle centre to the contact "
                                         "point (not R_eff)",
            "parcel_diameter_m": self.parcel_diameter,
            "particle_scale": cfg.particle_scale,
            "youngs_modulus_Pa": self.parcel_material.youngs_modulus,
            "stiffness_scale": cfg.stiffness_scale,
            "dt_s": sys_.dt,
            "rayleigh_time_s": sys_.rayleigh_time,
            "damping_coefficient": sys_.c_damp,
            "simulated_y_m": [s.lo, s.hi],
            "sides": [s.lo_side, s.hi_side],
            "reductions": self._reductions(),
            "inlet_mass_flow_kg_s": self._stream.mass_flow * self._scale,
            "scene_mass_flow_kg_s": self.scene.mass_flow_rate(),
            "inlet_stream_depth_m": self._stream.depth,
            "expected_particles": self.expected_particles,
            "cg_width_parcel_diameters": cfg.cg_width,
            "size_spread": self.size_spread,
            "h": "mass / (rho_s area), rho_s = material.density, as the continuum's; "
                 "surface_height: free-surface height",
            "parcel_density_kg_m3": self.parcel_density,
            "carried_density_kg_m3": self.scene.material.density,
            "inlet_solid_fraction": self._stream.entry_solid_fraction,
            "basal_friction": "the material's particle-wall friction; the scene's friction "
                              "law is the continuum's",
            "initial_blocks": "unsettled seeded packing (solvers.dem.packing)",
            "air_drag": cfg.air_drag,
        }

    def _reductions(self) -> list[str]:
        cfg, out = self.config, list(self.strip.reasons)
        if cfg.particle_scale != 1.0:
            out.append(f"particle_scale={cfg.particle_scale}: parcels of "
                       f"{self.parcel_diameter * 1e3:.3g} mm at the scene's mass flow "
                       f"({cfg.particle_scale ** 3:.3g} times fewer particles)")
        if cfg.stiffness_scale != 1.0:
            out.append(f"stiffness_scale={cfg.stiffness_scale}: E = "
                       f"{self.parcel_material.youngs_modulus:.3g} Pa, time step "
                       f"{1.0 / cfg.stiffness_scale ** 0.5:.3g} times larger")
        return out or ["none: the paper's particles, stiffness and full domain"]

    # -- state for checkpoints --------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """The complete dynamic state (copies) for :mod:`solvers.dem.checkpoint`: the particle
        system's (:meth:`ParticleSystem.state`) and the solver's time and inlet switch.
        Everything else follows from the scene and config."""
        return {"t": self.t, "inlet_on": self._inlet_on, "system": self.system.state()}

    def restore(self, state: dict[str, Any]) -> None:
        """Set the state saved by :meth:`state` (of a solver of the same scene and config)."""
        self.system.restore(state["system"])
        self._t = float(state["t"])
        self._inlet_on = bool(state["inlet_on"])

    # -- extras for plots and diagnostics ------------------------------------------

    def particle_positions(self) -> dict[str, np.ndarray]:
        """Positions (n, 3), m, velocities (n, 3), m/s, radii (n,), m, persistent ids (n,)
        and angular velocities (n, 3), rad/s, of the simulated particles in the domain (only
        the simulated half or strip when reduced)."""
        sys_ = self.system
        inside = sys_.in_domain_mask
        return {"positions": sys_.positions[inside], "velocities": sys_.velocities[inside],
                "radii": sys_.radii[inside], "ids": sys_.ids[inside],
                "angular_velocities": sys_.angular_velocities[inside]}

    def side_view(self, dz: float | None = None) -> dict[str, np.ndarray]:
        """Centre-line x-z view (Fig. 12): mass-weighted u and w (nz, nx) in a band one
        observation cell wide about the primary obstacle's (else the domain's) centre line."""
        sys_, scene = self.system, self.scene
        n = sys_.n
        c = scene.chute
        y_c = stagnation(scene.obstacles[0]).y_line if scene.obstacles else 0.5 * (c.y_min + c.y_max)
        if self.strip.mirror_y is not None and y_c < self.strip.lo:
            y_c = 2.0 * self.strip.mirror_y - y_c
        if self.strip.tiled:
            y_c = 0.5 * (self.strip.lo + self.strip.hi)
        dz = dz or scene.obs_dx
        top = float(sys_.pos[:n, 2].max()) + dz if n else dz
        x_edges = np.linspace(c.x_min, c.x_max, len(self._x) + 1)
        z_edges = np.arange(0.0, top + dz, dz)
        band = max(scene.obs_dx, 2.0 * self.parcel_diameter)
        u, w = side_view(sys_.pos[:n], sys_.vel[:n], sys_.mass[:n], sys_.in_domain_mask, y_c,
                         band, x_edges, z_edges)
        return {"x": 0.5 * (x_edges[1:] + x_edges[:-1]), "z": 0.5 * (z_edges[1:] + z_edges[:-1]),
                "u": u, "w": w}
