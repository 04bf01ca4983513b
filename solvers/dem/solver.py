"""``DEMSolver``: the scene's chute flow as Hertz-Mindlin parcels behind the Solver interface.

The scene becomes a :class:`~solvers.dem.particles.ParticleSystem`: a frictional flat base
(the material's wall friction), every cylinder, lateral walls / periodic sides / open sides
as the scene says, gravity g (sin zeta, 0, -cos zeta), an inlet stream upstream of x_min
at the scene's mass flow rate (:mod:`solvers.dem.inlet`), the scene's ``initial`` blocks
as an unsettled seeded packing (:mod:`solvers.dem.packing`) and removal past x_max (and
through open sides). Observations are coarse-grained on the scene's grid with a Gaussian
kernel of ``cg_width`` parcel diameters (:mod:`solvers.dem.coarse_grain`): ``h`` is the
continuum's solid-equivalent thickness (mass / (rho_s area)), and the free-surface height
and column solid fraction are the extra fields ``surface_height`` and ``solid_fraction``.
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
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base import Solver
from ..diagnostics import flow_diagnostics, mean_speeds, obstacle_mask
from ..errors import SceneNotSupportedError
from ..geometry import require_cylinders
from ..observation import Observation
from ..scene import Scene
from .coarse_grain import ColumnFields, column_fields, side_view
from .config import DEMConfig
from .inlet import InletStream, mean_cube
from .packing import pack_blocks
from .particles import ParticleSystem
from .walls import CylinderWall, PlaneWall

__all__ = ["DEMSolver"]

UPSTREAM_KEEP = 10.0
"""Particles more than this many inlet spacings upstream of the inlet zone are removed."""


@dataclass(frozen=True)
class _Strip:
    """The simulated cross-slope strip and how it stands for the scene."""

    lo: float
    hi: float
    lo_side: str          # "wall" | "open" | "mirror" | "periodic"
    hi_side: str
    mirror_y: float | None
    tiled: bool           # one-dimensional strip whose fields stand for the whole width
    reasons: tuple[str, ...]

    @property
    def width(self) -> float:
        return self.hi - self.lo


def _plan_strip(scene: Scene, config: DEMConfig, images: bool = True) -> _Strip:
    """The simulated strip; ``images``: a mirror side is a plane of mirror-image particles
    (else a frictionless wall, which ``fidelity="auto"`` avoids when an obstacle sits on the
    mirror line)."""
    require_cylinders(scene, "granflow's DEM (kinds dem and lammps)")
    c = scene.chute
    lo, hi = c.y_min, c.y_max
    lo_side = hi_side = c.lateral
    tiled = False
    reasons = []
    if config.lateral_width is not None and config.lateral_width < c.width:
        centre = 0.5 * (lo + hi)
        lo, hi = centre - 0.5 * config.lateral_width, centre + 0.5 * config.lateral_width
        if scene.is_one_dimensional():
            lo_side = hi_side = "periodic"
            tiled = True
            reasons.append(f"lateral_width={config.lateral_width} m: periodic strip of a "
                           "one-dimensional scene, fields stand for the whole width")
        else:
            reasons.append(f"lateral_width={config.lateral_width} m: strip about the centre "
                           f"line with the scene's '{c.lateral}' sides moved in; cells outside "
                           "the strip are empty")
    mirror = scene.mirror_line() if config.fidelity != "full" else None
    reach = 0.5 * scene.material.diameter * config.particle_scale
    on_line = [k for k, ob in enumerate(scene.obstacles)
               if mirror is not None and abs(ob.center[1] - mirror) < ob.radius + reach]
    if config.fidelity == "auto" and on_line:
        plane = ("mirror images keep every parcel a radius off the plane and" if images
                 else "a mirror wall would")
        reasons.append(f"scene mirror-symmetric about y={mirror} m, but obstacle {on_line[0]} lies on "
                       f"the mirror line: {plane} thin the centre-line layer its shock is "
                       "read on, so the whole width is simulated (fidelity='half' forces the half domain)")
        mirror = None
    if mirror is not None and lo < mirror < hi:
        if lo_side == "periodic":
            hi_side = "mirror"
        lo, lo_side = mirror, "mirror"
        if images:
            reasons.append(f"scene mirror-symmetric about y={mirror} m: half domain with "
                           "mirror-image parcels across the plane (parcels within 2 r_max + "
                           "skin of it interact with their images; solvers.dem.mirror)")
        else:
            reasons.append(f"scene mirror-symmetric about y={mirror} m: half domain behind a "
                           "frictionless mirror wall")
    else:
        mirror = None
    return _Strip(lo, hi, lo_side, hi_side, None if tiled else mirror, tiled, tuple(reasons))


class DEMSolver(Solver):
    """Hertz-Mindlin DEM of the scene (see the module docstring)."""

    kind = "dem"
    mirror_images = True
    """A mirror side is a plane of mirror-image parcels (False: a frictionless wall)."""

    def __init__(self, scene: Scene, config: DEMConfig):
        super().__init__(scene, config)
        m = scene.material
        self.parcel_diameter = m.diameter * config.particle_scale
        self.size_spread = max(m.size_dispersity, config.size_spread)
        self.parcel_material = m.model_copy(update={
            "diameter": self.parcel_diameter,
            "youngs_modulus": m.youngs_modulus * config.stiffness_scale,
        })
        self.strip = _plan_strip(scene, config, self.mirror_images)
        c = scene.chute
        span_lo, span_hi = scene.inlet_span()
        span = (max(span_lo, self.strip.lo), min(span_hi, self.strip.hi))
        if not span[1] > span[0]:
            raise ValueError(f"the simulated strip y in [{self.strip.lo}, {self.strip.hi}] m "
                             f"misses the inlet span {scene.inlet_span()}; widen lateral_width")
        inlet = scene.inlet
        self._stream = InletStream(
            x_release=c.x_min, y_span=span, h0=inlet.h0, u0=inlet.u0, v0=inlet.v0,
            profile=inlet.profile, basal_ratio=inlet.basal_velocity_ratio, density=m.density,
            diameter=self.parcel_diameter, dispersity=self.size_spread)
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

    def _block_particles(self) -> float:
        """Parcels the initial blocks hold in the simulated strip (about)."""
        c, s = self.scene.chute, self.strip
        volume = math.pi / 6.0 * mean_cube(self.parcel_diameter, self.size_spread)
        total = 0.0
        for block in self.scene.initial:
            y0, y1 = block.y_range or (c.y_min, c.y_max)
            width = max(0.0, min(y1, s.hi) - max(y0, s.lo))
            total += block.h * width * (block.x_range[1] - block.x_range[0]) / volume
        return total

    def _expected_particles(self) -> int:
        stream, u0 = self._stream, self.scene.inlet.u0
        in_domain = 0.0
        if u0 > 0.0:
            in_domain = stream.mass_flow * self.scene.chute.length / u0 / stream.mean_mass
        blocks = self._block_particles()
        if blocks > self.config.max_particles:
            raise SceneNotSupportedError(
                f"the initial blocks hold about {int(blocks)} parcels, more than max_particles="
                f"{self.config.max_particles}; raise max_particles or particle_scale, or thin "
                "initial[].h", field="initial")
        return int(math.ceil(max(in_domain, blocks)))

    def _walls(self) -> list[PlaneWall | CylinderWall]:
        s = self.strip
        walls: list[PlaneWall | CylinderWall] = [PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))]
        for side, y, normal in ((s.lo_side, s.lo, 1.0), (s.hi_side, s.hi, -1.0)):
            if side == "wall":
                walls.append(PlaneWall((0.0, y, 0.0), (0.0, normal, 0.0)))
            elif side == "mirror" and not self.mirror_images:
                walls.append(PlaneWall((0.0, y, 0.0), (0.0, normal, 0.0), friction=0.0,
                                       rolling_friction=0.0))
        reach = self.parcel_diameter
        for ob in self.scene.obstacles:
            if ob.center[1] + ob.radius > s.lo - reach and ob.center[1] - ob.radius < s.hi + reach:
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
                                    self.size_spread, 0 if seed is None else int(seed))
        self.system = ParticleSystem(
            pos, rad, self.parcel_material, velocities=vel, walls=self._walls(),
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
        fields = [np.broadcast_to(f, shape).copy() for f in
                  (cols.thickness, cols.u, cols.v, cols.surface, cols.solid_fraction)]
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
        out = flow_diagnostics(h, u, v, self._x, self._y, self._solid, self.scene)
        by_surface = flow_diagnostics(obs.surface_height, u, v, self._x, self._y, self._solid,
                                      self.scene)
        sys_ = self.system
        n = sys_.n
        inside = sys_.in_domain_mask
        mass = float(sys_.mass[:n][inside].sum()) * self._scale
        entered, left = (m * self._scale for m in sys_.domain_mass_flows())
        counts = sys_.counts()
        phi_b = cols.bulk_solid_fraction(self.parcel_diameter)
        out.update(
            h1_surface=by_surface["h1"],
            h2_surface=by_surface["h2"],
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
            "h": "solid-equivalent thickness mass / (rho_s area), as the continuum's; "
                 "surface_height: free-surface height",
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
        """Positions (n, 3), velocities (n, 3) and radii (n,) of the simulated particles in
        the domain, SI units (only the simulated half or strip when reduced)."""
        sys_ = self.system
        inside = sys_.in_domain_mask
        return {"positions": sys_.positions[inside], "velocities": sys_.velocities[inside],
                "radii": sys_.radii[inside]}

    def side_view(self, dz: float | None = None) -> dict[str, np.ndarray]:
        """Centre-line x-z view (Fig. 12): mass-weighted u and w (nz, nx) in a band one
        observation cell wide about the primary obstacle's (else the domain's) centre line."""
        sys_, scene = self.system, self.scene
        n = sys_.n
        c = scene.chute
        y_c = scene.obstacles[0].center[1] if scene.obstacles else 0.5 * (c.y_min + c.y_max)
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
