"""The DEM's parcel plan: parcel size, spread and density, the simulated strip and the
expected count, computed once from the scene and config.

:class:`ParcelPlan` is what the ``dem`` solver (:mod:`solvers.dem.solver`), its cost
estimate (:mod:`solvers.dem.cost`) and the ``lammps`` kind build their runs from, so they
agree on every number. Densities (``docs/density.md``): the scene's ``material.density``
is the density carried by the continuum's depth h (Eq. 15, m_dot = rho_s h0 W u0); the
parcels' own density is ``material.particle_density`` (the same number unless the scene
gives ``material.solid_fraction``, then rho_s / phi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..geometry import bounding_box
from ..scene import Scene
from .config import DEMConfig
from .inlet import mean_cube
from .particles import SKIN_FRACTION

__all__ = ["ParcelPlan", "Strip", "plan_strip"]


@dataclass(frozen=True)
class Strip:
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


def _reaches_line(ob, y_line: float, reach: float) -> bool:
    """Whether the obstacle comes within ``reach`` (m) of the line y = y_line."""
    if ob.shape == "cylinder":
        return abs(ob.center[1] - y_line) < ob.radius + reach
    _, y_lo, _, y_hi = bounding_box(ob)
    return y_lo - reach < y_line < y_hi + reach


def plan_strip(scene: Scene, config: DEMConfig, images: bool = True) -> Strip:
    """The simulated strip; ``images``: a mirror side is a plane of mirror-image particles
    (else a frictionless wall, which ``fidelity="auto"`` avoids when an obstacle sits on the
    mirror line)."""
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
               if mirror is not None and _reaches_line(ob, mirror, reach)]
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
    return Strip(lo, hi, lo_side, hi_side, None if tiled else mirror, tiled, tuple(reasons))


@dataclass(frozen=True)
class ParcelPlan:
    """Parcels of a DEM run of ``scene`` with ``config`` (build with :meth:`of`).

    Attributes:
        diameter: mean parcel diameter particle_scale x d, m.
        spread: half-width of the uniform diameter distribution relative to it (the wider
            of the scene's size_dispersity and the config's size_spread).
        density: the parcels' own density (material.particle_density), kg/m^3.
        carried_density: the density carried by the depth h (material.density), kg/m^3.
        strip: the simulated cross-slope strip.
        inlet_span: the part (y_lo, y_hi) of the scene's inlet span inside the strip, m;
            empty (hi <= lo) when the strip misses it.
        images: whether mirror sides are planes of image parcels (else frictionless walls).
    """

    diameter: float
    spread: float
    density: float
    carried_density: float
    strip: Strip
    inlet_span: tuple[float, float]
    images: bool
    scene: Scene

    @classmethod
    def of(cls, scene: Scene, config: DEMConfig, images: bool = True) -> ParcelPlan:
        m = scene.material
        strip = plan_strip(scene, config, images)
        lo, hi = scene.inlet_span()
        return cls(diameter=m.diameter * config.particle_scale,
                   spread=max(m.size_dispersity, config.size_spread),
                   density=m.particle_density, carried_density=m.density, strip=strip,
                   inlet_span=(max(lo, strip.lo), min(hi, strip.hi)), images=images,
                   scene=scene)

    @property
    def mean_volume(self) -> float:
        """Mean parcel volume pi E[D^3] / 6, m^3."""
        return math.pi / 6.0 * mean_cube(self.diameter, self.spread)

    @property
    def mean_mass(self) -> float:
        """Mean parcel mass, kg."""
        return self.density * self.mean_volume

    @property
    def mass_flow(self) -> float:
        """Inlet mass flow over the simulated share of the inlet span, h0 W u0 rho_s
        (Eq. 15), kg/s."""
        inlet = self.scene.inlet
        span = max(0.0, self.inlet_span[1] - self.inlet_span[0])
        return inlet.h0 * span * inlet.u0 * self.carried_density

    @property
    def inflow_parcels(self) -> float:
        """Parcels on the chute at steady inflow: the mass flow times the transit time
        length / u0 over the mean parcel mass (0 without inflow)."""
        u0 = self.scene.inlet.u0
        if u0 <= 0.0:
            return 0.0
        return self.mass_flow * self.scene.chute.length / u0 / self.mean_mass

    @property
    def block_parcels(self) -> float:
        """Parcels the scene's initial blocks hold in the simulated strip (their bulk mass
        rho_s h over the parcels' mean mass)."""
        c, s = self.scene.chute, self.strip
        total = 0.0
        for block in self.scene.initial:
            y0, y1 = block.y_range or (c.y_min, c.y_max)
            width = max(0.0, min(y1, s.hi) - max(y0, s.lo))
            total += block.h * width * (block.x_range[1] - block.x_range[0])
        return total * self.carried_density / self.mean_mass

    @property
    def expected_parcels(self) -> float:
        """Simulated parcels a run holds: the larger of the inflow's and the blocks'."""
        return max(self.inflow_parcels, self.block_parcels)

    @property
    def expected_rows(self) -> float:
        """Array rows a run fills: the expected parcels plus, with mirror-image parcels, a
        band of the halo's width 2 r_max + skin per mirror side (parcels taken as spread
        evenly across the strip). Floats, so absurd sizes give a number, not an allocation."""
        parcels, s = self.expected_parcels, self.strip
        if not self.images or s.mirror_y is None:
            return parcels
        halo = (1.0 + SKIN_FRACTION) * self.diameter * (1.0 + self.spread)
        sides = (s.lo_side, s.hi_side).count("mirror")
        return parcels * (1.0 + sides * min(1.0, halo / s.width))
