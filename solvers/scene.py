"""The scene: the physical situation a granflow solver simulates.

One pydantic v2 model, :class:`Scene`, is the schema for Python, scene files
(TOML or JSON) and HTTP bodies. It holds physics only; numerical choices (grid
spacing, CFL number, particle scale, symmetry) live in each solver's config.

Axes and units (SI): x downslope, y cross-slope, z normal to the bed; gravity in
chute axes is ``g * (sin zeta, 0, -cos zeta)``.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationInfo,
    field_validator,
    model_validator,
)

from . import geometry

__all__ = [
    "AnyObstacle",
    "Chute",
    "CoulombFriction",
    "Cylinder",
    "FrictionLaw",
    "Inlet",
    "InletSwitch",
    "MAX_EXTENT",
    "MAX_LIST_ITEMS",
    "MAX_NAME_LENGTH",
    "MAX_OBSTACLES",
    "MAX_OBS_CELLS",
    "MAX_POLYGON_VERTICES",
    "MAX_SCENE_VERTICES",
    "TRUSTED",
    "Material",
    "MaterialBlock",
    "MuIbFriction",
    "Obstacle",
    "Polygon",
    "PouliquenFriction",
    "SavageHutterPressure",
    "Scene",
]

MAX_OBS_CELLS = 1.0e7
"""Largest observation grid (cells): 80 MB per float64 field, 0.1 mm over the paper's chute."""
MAX_OBSTACLES = 1000
"""Most obstacles a scene may hold."""
MAX_POLYGON_VERTICES = 512
"""Most vertices a polygon obstacle may have (a 256-gon circle fits twice over)."""
MAX_SCENE_VERTICES = 20_000
"""Most polygon vertices a scene may hold over all its obstacles."""
MIN_AREA_FRACTION = 1e-9
"""Some vertex must stand off the line through the first and farthest vertices by more than
this fraction of the extent squared (cross product), else the polygon is a line of no area."""
MAX_LIST_ITEMS = 1000
"""Most initial material blocks, and most inlet switches, a scene may hold."""
MAX_NAME_LENGTH = 100
"""Longest scene name, characters."""
MAX_EXTENT = 1000.0
"""Chute coordinates lie in [-MAX_EXTENT, MAX_EXTENT] m."""
TRUSTED = {"trusted": True}
"""Validation context for scenes that were validated before (e.g. a stored job): the field
types and ranges are checked again, the geometry (overlaps, containment) is not."""

Coordinate = Annotated[float, Field(ge=-MAX_EXTENT, le=MAX_EXTENT)]
"""A position on the chute, m, in [-MAX_EXTENT, MAX_EXTENT]."""


class _Model(BaseModel):
    """Strict base: unknown fields, NaN and infinities are rejected."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Chute(_Model):
    """Inclined flat chute and the simulated window of it."""

    inclination_deg: Annotated[float, Field(ge=0.0, lt=90.0)] = 40.0
    """Chute inclination zeta from horizontal, degrees, in [0, 90)."""
    g: Annotated[float, Field(gt=0.0, le=100.0)] = 9.80
    """Gravitational acceleration, m/s^2."""
    x_min: Coordinate = 0.150
    """Upstream edge of the domain (the inlet), m, in [-1000, 1000]."""
    x_max: Coordinate = 0.480
    """Downstream edge of the domain (outflow), m, in [-1000, 1000]."""
    y_min: Coordinate = 0.0
    """Lateral edge of the domain, m, in [-1000, 1000]."""
    y_max: Coordinate = 0.200
    """Other lateral edge of the domain, m, in [-1000, 1000]."""
    lateral: Literal["open", "wall", "periodic"] = "wall"
    """Lateral boundaries: open (outflow), wall (frictional / slip sidewall) or periodic."""

    @model_validator(mode="after")
    def _extent(self) -> Chute:
        if not self.x_max > self.x_min:
            raise ValueError(f"chute.x_max ({self.x_max}) must be greater than chute.x_min ({self.x_min})")
        if not self.y_max > self.y_min:
            raise ValueError(f"chute.y_max ({self.y_max}) must be greater than chute.y_min ({self.y_min})")
        return self

    @property
    def zeta(self) -> float:
        """Inclination in radians."""
        return math.radians(self.inclination_deg)

    @property
    def length(self) -> float:
        """Downslope extent of the domain, m."""
        return self.x_max - self.x_min

    @property
    def width(self) -> float:
        """Cross-slope extent of the domain, m."""
        return self.y_max - self.y_min


class Obstacle(_Model):
    """A vertical circular cylinder standing on the bed (``shape = "cylinder"``, the default:
    an obstacle given without ``shape`` is a cylinder)."""

    shape: Annotated[Literal["cylinder"], Field(exclude=True)] = "cylinder"
    """The cross-section's kind; left out of dumps, so a cylinder's JSON is what it always was."""
    center: tuple[Coordinate, Coordinate]
    """Centre (x, y) of the cylinder, m."""
    diameter: Annotated[float, Field(gt=0.0, le=2 * MAX_EXTENT)] = 0.028
    """Outer diameter, m, > 0."""

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter


Cylinder = Obstacle
"""The cylinder obstacle (``Obstacle`` is its historical name)."""


def _shape_required(schema: dict) -> None:
    """JSON schema of a polygon: ``shape`` is required there, as the union reads it."""
    schema["required"] = ["shape", *[k for k in schema.get("required", []) if k != "shape"]]


def _unit(heading_deg: float) -> np.ndarray:
    a = math.radians(heading_deg)
    return np.array([math.cos(a), math.sin(a)])


class Polygon(_Model):
    """A vertical prism standing on the bed whose cross-section is a simple polygon.

    ``vertices``: (x, y) in m, 3 to ``MAX_POLYGON_VERTICES`` of them, in either order (stored
    counter-clockwise), convex or concave, not self-intersecting, with positive area; the last
    joins the first. Build common structures with :meth:`wedge`, :meth:`wall` and
    :meth:`v_deflector`.
    """

    model_config = ConfigDict(**_Model.model_config, json_schema_extra=_shape_required)

    shape: Literal["polygon"] = "polygon"
    """The cross-section's kind; required in JSON (an obstacle without it is a cylinder)."""
    vertices: Annotated[list[tuple[Coordinate, Coordinate]],
                        Field(min_length=3, max_length=MAX_POLYGON_VERTICES)]
    """Corners (x, y) of the cross-section, m; 3 to 512 of them."""

    @field_validator("vertices")
    @classmethod
    def _simple(cls, vertices: list[tuple[float, float]]) -> list[tuple[float, float]]:
        from . import polygon_kernels as PK

        vx = np.array([p[0] for p in vertices], dtype=np.float64)
        vy = np.array([p[1] for p in vertices], dtype=np.float64)
        k, spread, area = PK.polygon_summary(vx, vy)
        if k >= 0:
            raise ValueError(f"vertices {k} and {(k + 1) % len(vx)} coincide ({vertices[k]}); "
                             "each vertex must differ from the next")
        if not spread > MIN_AREA_FRACTION:
            raise ValueError("the polygon's area must be positive: its vertices lie on one line")
        a, b = PK.first_self_crossing(vx, vy)
        if a >= 0:
            raise ValueError(f"the polygon intersects itself: edge {a} (vertex {a} to {(a + 1) % len(vx)}) "
                             f"meets edge {b} (vertex {b} to {(b + 1) % len(vx)}); "
                             "the vertices must trace a simple polygon")
        return [tuple(p) for p in (vertices if area > 0.0 else vertices[::-1])]

    @classmethod
    def wedge(cls, apex: tuple[float, float], half_angle_deg: float, length: float,
              heading_deg: float = 0.0) -> Polygon:
        """A triangular (splitting) wedge: apex (m), half-angle (degrees, in (0, 90)),
        length from the apex to the base along the axis (m), and heading, the axis's
        direction from the apex (degrees from +x; 0: the apex points upstream)."""
        if not 0.0 < half_angle_deg < 90.0:
            raise ValueError(f"half_angle_deg ({half_angle_deg}) must lie in (0, 90) degrees")
        if not length > 0.0:
            raise ValueError(f"length ({length}) must be > 0 m")
        a, axis, side = np.asarray(apex, float), _unit(heading_deg), _unit(heading_deg + 90.0)
        half = length * math.tan(math.radians(half_angle_deg))
        base = a + length * axis
        return cls(vertices=[tuple(a), tuple(base - half * side), tuple(base + half * side)])

    @classmethod
    def wall(cls, start: tuple[float, float], end: tuple[float, float], thickness: float) -> Polygon:
        """A straight wall (a rectangle) of ``thickness`` (m) centred on the segment from
        ``start`` to ``end`` (m)."""
        p, q = np.asarray(start, float), np.asarray(end, float)
        length = float(np.hypot(*(q - p)))
        if not length > 0.0:
            raise ValueError(f"the wall's start {start} and end {end} must differ")
        if not thickness > 0.0:
            raise ValueError(f"thickness ({thickness}) must be > 0 m")
        n = 0.5 * thickness * np.array([-(q - p)[1], (q - p)[0]]) / length
        return cls(vertices=[tuple(p - n), tuple(q - n), tuple(q + n), tuple(p + n)])

    @classmethod
    def v_deflector(cls, apex: tuple[float, float], half_angle_deg: float, arm_length: float,
                    thickness: float, heading_deg: float = 0.0) -> Polygon:
        """A V-shaped deflector: two walls of ``thickness`` (m) whose outer faces meet at
        ``apex`` (m) and run ``arm_length`` (m) at ``half_angle_deg`` (degrees, in (0, 90))
        either side of the axis at ``heading_deg`` (degrees from +x; 0: the V points
        upstream and opens downstream). A concave hexagon."""
        if not 0.0 < half_angle_deg < 90.0:
            raise ValueError(f"half_angle_deg ({half_angle_deg}) must lie in (0, 90) degrees")
        if not (arm_length > 0.0 and thickness > 0.0):
            raise ValueError(f"arm_length ({arm_length}) and thickness ({thickness}) must be > 0 m")
        a, axis = np.asarray(apex, float), _unit(heading_deg)
        points = []
        for sign in (-1.0, 1.0):
            arm = _unit(heading_deg + sign * half_angle_deg)
            inward = _unit(heading_deg + sign * half_angle_deg - sign * 90.0)
            points.append((a + arm_length * arm, a + arm_length * arm + thickness * inward))
        inner = a + thickness / math.sin(math.radians(half_angle_deg)) * axis
        (p_lo, q_lo), (p_hi, q_hi) = points
        return cls(vertices=[tuple(a), tuple(p_lo), tuple(q_lo), tuple(inner), tuple(q_hi), tuple(p_hi)])


def _shape_tag(value: object) -> str:
    if isinstance(value, dict):
        return value.get("shape", "cylinder")
    return getattr(value, "shape", "cylinder")


AnyObstacle = Annotated[
    Annotated[Obstacle, Tag("cylinder")] | Annotated[Polygon, Tag("polygon")],
    Discriminator(_shape_tag),
]
"""An obstacle: a union on ``shape`` ("cylinder", the default, or "polygon")."""


class Inlet(_Model):
    """Uniform inflow through the upstream edge x = x_min."""

    h0: Annotated[float, Field(gt=0.0, le=1.0)] = 0.015
    """Inlet thickness, m, in (0, 1]."""
    u0: Annotated[float, Field(ge=0.0, le=50.0)] = 1.1521
    """Depth-averaged downslope inlet velocity, m/s, in [0, 50]."""
    v0: Annotated[float, Field(ge=-50.0, le=50.0)] = 0.0
    """Depth-averaged cross-slope inlet velocity, m/s, in [-50, 50]."""
    profile: Literal["uniform", "linear"] = "uniform"
    """Velocity profile over the depth (DEM insertion): uniform u0, or linear
    between ``basal_velocity_ratio * u0`` at the bed and the free-surface value
    that keeps the depth average at u0 (the paper's Sec. V A)."""
    basal_velocity_ratio: Annotated[float, Field(ge=0.0, le=1.0)] = 0.5
    """For the linear profile: basal velocity / depth-averaged velocity, in [0, 1]."""
    y_range: tuple[Coordinate, Coordinate] | None = None
    """Cross-slope extent (y_lo, y_hi) of the inlet, m; None means the full width."""
    on_at_start: bool = True
    """Whether the inlet delivers material from t = 0."""

    @model_validator(mode="after")
    def _range(self) -> Inlet:
        if self.y_range is not None and not self.y_range[1] > self.y_range[0]:
            raise ValueError(f"inlet.y_range {self.y_range} must be (y_lo, y_hi) with y_hi > y_lo")
        return self


class MaterialBlock(_Model):
    """A rectangle of material lying on the chute at t = 0 (a dam, a deposit, a filled chute)."""

    x_range: tuple[Coordinate, Coordinate]
    """Downslope extent (x_lo, x_hi), m."""
    y_range: tuple[Coordinate, Coordinate] | None = None
    """Cross-slope extent (y_lo, y_hi), m; None means the full width."""
    h: Annotated[float, Field(gt=0.0, le=1.0)]
    """Thickness, m, in (0, 1]."""
    u: Annotated[float, Field(ge=-50.0, le=50.0)] = 0.0
    """Depth-averaged downslope velocity, m/s."""
    v: Annotated[float, Field(ge=-50.0, le=50.0)] = 0.0
    """Depth-averaged cross-slope velocity, m/s."""

    @model_validator(mode="after")
    def _ranges(self) -> MaterialBlock:
        for name in ("x_range", "y_range"):
            r = getattr(self, name)
            if r is not None and not r[1] > r[0]:
                raise ValueError(f"initial block {name} {r} must be (lo, hi) with hi > lo")
        return self


class InletSwitch(_Model):
    """At time ``t`` the inlet turns on (``on=True``) or off."""

    t: Annotated[float, Field(ge=0.0, le=1e4)]
    """Switch time, s, in [0, 1e4]."""
    on: bool


class Material(_Model):
    """DEM particle properties (the paper's Table I) and the density carried by the depth h.

    Density convention (``docs/density.md``): ``density`` rho_s is what the depth h of both
    solvers carries (the continuum's mass rho_s h per area; the inlet's m_dot = rho_s h0 W u0,
    Eq. 15). ``solid_fraction`` phi says what h is: None (the default, the presets'
    meaning) makes rho_s the spheres' own density and h a solid-equivalent depth (solid
    volume per area); a number makes rho_s the bulk density of a layer at solid fraction
    phi, h that layer's depth, and the DEM's spheres rho_s / phi dense
    (``particle_density``).
    """

    diameter: Annotated[float, Field(gt=0.0, le=0.1)] = 0.001
    """Particle diameter d, m, in (0, 0.1]."""
    density: Annotated[float, Field(gt=0.0, le=30000.0)] = 811.54
    """Density rho_s carried by the depth h, kg/m^3: the continuum's mass per area is
    rho_s h and the inlet's mass flow rho_s h0 W u0 (Eq. 15); the spheres' own density
    unless ``solid_fraction`` is set."""
    solid_fraction: Annotated[float, Field(gt=0.0, le=0.74)] | None = None
    """Solid fraction phi of the layer whose bulk density is ``density``, in (0, 0.74]
    (0.74: the densest sphere packing); None: ``density`` is the spheres' own and h a
    solid-equivalent depth."""
    youngs_modulus: Annotated[float, Field(gt=0.0, le=1e12)] = 5.17e6
    """Young's modulus E, Pa."""
    poisson_ratio: Annotated[float, Field(ge=0.0, lt=0.5)] = 0.25
    """Poisson's ratio nu, in [0, 0.5)."""
    restitution: Annotated[float, Field(gt=0.0, le=1.0)] = 0.55
    """Normal coefficient of restitution e, in (0, 1]."""
    friction_pp: Annotated[float, Field(ge=0.0, le=10.0)] = 0.4877
    """Particle-particle sliding friction coefficient."""
    friction_wall: Annotated[float, Field(ge=0.0, le=10.0)] = 0.3939
    """Particle-wall (base, sidewalls, cylinder) sliding friction coefficient."""
    rolling_friction: Annotated[float, Field(ge=0.0, le=1.0)] = 0.005
    """Constant-torque rolling friction coefficient mu_r (Eq. B8)."""
    size_dispersity: Annotated[float, Field(ge=0.0, le=0.5)] = 0.0
    """Half-width of a uniform diameter distribution relative to d, in [0, 0.5]."""

    @property
    def particle_density(self) -> float:
        """The DEM spheres' own density, kg/m^3: rho_s, or rho_s / phi with a solid fraction."""
        return self.density if self.solid_fraction is None else self.density / self.solid_fraction


class SavageHutterPressure(_Model):
    """Savage and Hutter's (1989) active / passive earth-pressure coefficient.

    The depth-integrated in-plane pressures are K_x g cos(zeta) h^2 / 2 (along x) and
    K_y g cos(zeta) h^2 / 2 (along y) instead of the hydrostatic g cos(zeta) h^2 / 2, with
    K_x = 2 (1 -+ sqrt(1 - cos^2(phi) / cos^2(delta))) / cos^2(phi) - 1, the upper sign (active)
    where the flow extends along x, the lower (passive) where it is compressed, and
    K_y = (K_x + 1 -+ sqrt((K_x - 1)^2 + 4 tan^2(delta))) / 2 by the strain along y
    (Gray, Wieland and Hutter 1999; Pudasaini and Hutter 2007). phi is ``internal_deg``; delta
    is the basal friction law's static angle (:attr:`CoulombFriction.basal_angle_deg` and its
    siblings). K is active where the dimensionless strain rate (du/dx) sqrt(h / (g cos zeta))
    is >= 0 and passive where it is <= -``ramp``, linear in between (docs/continuum.md).
    """

    model: Literal["savage-hutter"] = "savage-hutter"
    internal_deg: Annotated[float, Field(gt=0.0, le=60.0)] = 26.0
    """Internal friction angle phi, degrees, in (0, 60] (granular materials lie well below 60;
    K_pass grows as 4 / cos^2 phi and the time step with it); must be >= the basal angle. The
    default is the paper's static inter-particle angle of its grains (Sec. III A)."""
    ramp: Annotated[float, Field(ge=0.01, le=10.0)] = 1.0
    """Dimensionless compressive strain rate -(du/dx) sqrt(h / (g cos zeta)) over which K goes
    from its active to its passive value, in [0.01, 10]. The switch acts as a bulk viscosity
    that bounds the time step by dx^2 / nu, nu proportional to 1 / ramp (docs/continuum.md)."""

    def coefficients(self, basal_deg: float) -> tuple[float, float]:
        """(active, passive) K_x for the basal friction angle ``basal_deg`` (degrees, <= phi)."""
        cos2_phi = math.cos(math.radians(self.internal_deg)) ** 2
        root = math.sqrt(max(1.0 - cos2_phi / math.cos(math.radians(basal_deg)) ** 2, 0.0))
        return 2.0 * (1.0 - root) / cos2_phi - 1.0, 2.0 * (1.0 + root) / cos2_phi - 1.0


class _BasalFriction(_Model):
    """A basal friction law with the earth-pressure model of the continuum that goes with it."""

    earth_pressure: SavageHutterPressure | None = None
    """Earth-pressure coefficient of the continuum: None for hydrostatic (K = 1, the paper's
    Eqs. 2-6), or Savage-Hutter's active / passive K from ``internal_deg`` and the law's static
    basal angle (``basal_angle_deg``)."""

    basal_field: ClassVar[str] = ""
    """The field the static basal angle comes from (named in errors)."""

    @property
    def basal_angle_deg(self) -> float:
        """The static basal friction angle, degrees: the delta of Savage-Hutter's K."""
        raise NotImplementedError

    @model_validator(mode="after")
    def _basal_within_internal(self):
        ep = self.earth_pressure
        if ep is not None and self.basal_angle_deg > ep.internal_deg:
            raise ValueError(
                f"friction.earth_pressure.internal_deg ({ep.internal_deg:g} deg) must be at least "
                f"the basal friction angle ({self.basal_angle_deg:.4g} deg, from friction."
                f"{self.basal_field}): Savage-Hutter's K = 2 (1 -+ sqrt(1 - cos^2 phi / cos^2 "
                f"delta)) / cos^2 phi - 1 has no real value for delta > phi (allowed: "
                f"{self.basal_angle_deg:.4g} <= internal_deg <= 60)")
        return self


class CoulombFriction(_BasalFriction):
    """Constant basal friction mu = tan(delta)."""

    law: Literal["coulomb"] = "coulomb"
    delta_deg: Annotated[float, Field(ge=0.0, lt=90.0)] = 18.0
    """Basal friction angle delta, degrees, in [0, 90)."""

    basal_field: ClassVar[str] = "delta_deg"

    @property
    def mu(self) -> float:
        return math.tan(math.radians(self.delta_deg))

    @property
    def basal_angle_deg(self) -> float:
        """delta."""
        return self.delta_deg


class MuIbFriction(_BasalFriction):
    """The paper's mu(I_b) law, Eqs. (20)-(21).

    I_b = sqrt(2) (d / h) Fr with Fr = |u| / sqrt(g h cos zeta); mu = mu1 for
    I_b <= I_b1, linear to mu2 at I_b2, mu2 beyond. I_b1 == I_b2 is a step change.
    """

    law: Literal["mu_ib"] = "mu_ib"
    mu1: Annotated[float, Field(ge=0.0, le=10.0)] = 0.3939
    mu2: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0
    I_b1: Annotated[float, Field(ge=0.0, le=1e3)] = 1.0
    I_b2: Annotated[float, Field(ge=0.0, le=1e3)] = 1.1

    basal_field: ClassVar[str] = "mu1"

    @model_validator(mode="after")
    def _order(self) -> MuIbFriction:
        if self.I_b2 < self.I_b1:
            raise ValueError(f"friction.I_b2 ({self.I_b2}) must be >= friction.I_b1 ({self.I_b1})")
        return self

    @property
    def basal_angle_deg(self) -> float:
        """atan(mu1): the dense regime's angle (I_b <= I_b1, where a flow stops)."""
        return math.degrees(math.atan(self.mu1))


class PouliquenFriction(_BasalFriction):
    """Pouliquen and Forterre's mu(h, Fr) law for rough beds.

    mu = tan(delta1) + (tan(delta2) - tan(delta1)) / (beta h / (L Fr) + 1),
    so mu -> tan(delta1) as Fr -> 0 (the static value) and -> tan(delta2) for fast, thin flow.
    """

    law: Literal["pouliquen"] = "pouliquen"
    delta1_deg: Annotated[float, Field(ge=0.0, lt=90.0)] = 21.0
    delta2_deg: Annotated[float, Field(ge=0.0, lt=90.0)] = 33.9
    beta: Annotated[float, Field(gt=0.0, le=10.0)] = 0.136
    L: Annotated[float, Field(gt=0.0, le=1.0)] = 0.00065
    """Characteristic length of the bed roughness, m."""

    basal_field: ClassVar[str] = "delta1_deg"

    @model_validator(mode="after")
    def _order(self) -> PouliquenFriction:
        if self.delta2_deg < self.delta1_deg:
            raise ValueError(
                f"friction.delta2_deg ({self.delta2_deg}) must be >= friction.delta1_deg ({self.delta1_deg})"
            )
        return self

    @property
    def basal_angle_deg(self) -> float:
        """delta1: the static value (Fr -> 0)."""
        return self.delta1_deg


FrictionLaw = Annotated[
    CoulombFriction | MuIbFriction | PouliquenFriction, Field(discriminator="law")
]


class Scene(_Model):
    """A granular chute flow: chute, obstacles, inlet and its schedule, material, friction, timing."""

    name: Annotated[str, Field(min_length=1, max_length=MAX_NAME_LENGTH)] = "custom"
    """Label of the scene (1 to 100 characters); it names nothing on disk."""
    chute: Chute = Chute()
    obstacles: Annotated[list[AnyObstacle], Field(max_length=MAX_OBSTACLES)] = []
    """At most 1000 obstacles (cylinders and polygons, at most 20000 polygon vertices in all)."""
    inlet: Inlet = Inlet()
    initial: Annotated[list[MaterialBlock], Field(max_length=MAX_LIST_ITEMS)] = []
    """Material on the chute at t = 0; later blocks override earlier ones. Empty: an empty chute."""
    inlet_schedule: Annotated[list[InletSwitch], Field(max_length=MAX_LIST_ITEMS)] = []
    """Inlet switches, sorted by time: this is how run-up and run-out are driven."""
    material: Material = Material()
    friction: FrictionLaw = CoulombFriction()
    """Basal friction law of the continuum model."""
    t_end: Annotated[float, Field(gt=0.0, le=1e4)] = 1.3
    """End of the simulation, s, in (0, 1e4]."""
    output_interval: Annotated[float, Field(gt=0.0, le=1e4)] = 0.01
    """Simulated time between stored frames, s."""
    obs_dx: Annotated[float, Field(gt=0.0, le=1.0)] = 0.002
    """Spacing of the observation grid shared by all solvers, m."""

    @field_validator("inlet_schedule")
    @classmethod
    def _sorted(cls, schedule: list[InletSwitch]) -> list[InletSwitch]:
        times = [s.t for s in schedule]
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError(f"inlet_schedule times must be sorted ascending, got {times}")
        return schedule

    @model_validator(mode="after")
    def _geometry(self, info: ValidationInfo) -> Scene:
        if info.context and info.context.get("trusted"):
            return self
        c = self.chute
        vertices = 0
        for k, ob in enumerate(self.obstacles):
            if ob.shape == "polygon":
                vertices += len(ob.vertices)
                _polygon_inside(k, ob, c)
                continue
            x, y = ob.center
            if not (c.x_min <= x <= c.x_max and c.y_min <= y <= c.y_max):
                raise ValueError(
                    f"obstacles[{k}].center {ob.center} must lie inside the domain "
                    f"x in [{c.x_min}, {c.x_max}], y in [{c.y_min}, {c.y_max}]"
                )
            if ob.diameter >= min(c.length, c.width):
                raise ValueError(
                    f"obstacles[{k}].diameter {ob.diameter} must be smaller than the domain "
                    f"({min(c.length, c.width)} m)"
                )
        if vertices > MAX_SCENE_VERTICES:
            raise ValueError(f"obstacles hold {vertices} polygon vertices in all, more than "
                             f"{MAX_SCENE_VERTICES}")
        overlap = geometry.first_overlap(self.obstacles)
        if overlap is not None:
            k, j, gap = overlap
            raise ValueError(
                f"obstacles[{k}] overlaps obstacles[{j}] (gap {gap:.4g} m); "
                "obstacles must not touch or overlap"
            )
        for k, block in enumerate(self.initial):
            (x0, x1), (y0, y1) = block.x_range, block.y_range or (c.y_min, c.y_max)
            if x0 < c.x_min or x1 > c.x_max or y0 < c.y_min or y1 > c.y_max:
                raise ValueError(
                    f"initial[{k}] spans x {block.x_range}, y {block.y_range}: it must lie within "
                    f"x in [{c.x_min}, {c.x_max}], y in [{c.y_min}, {c.y_max}]"
                )
        if self.inlet.y_range is not None:
            lo, hi = self.inlet.y_range
            if lo < c.y_min or hi > c.y_max:
                raise ValueError(
                    f"inlet.y_range {self.inlet.y_range} must lie within [{c.y_min}, {c.y_max}]"
                )
        if self.obs_dx > 0.5 * min(c.length, c.width):
            raise ValueError(
                f"obs_dx ({self.obs_dx}) must be at most half the smaller domain extent "
                f"({0.5 * min(c.length, c.width)} m)"
            )
        cells = (c.length / self.obs_dx) * (c.width / self.obs_dx)
        if not cells <= MAX_OBS_CELLS:
            raise ValueError(
                f"obs_dx ({self.obs_dx}) gives a {c.length} x {c.width} m observation grid of "
                f"{cells:.3g} cells, more than {MAX_OBS_CELLS:.0e}; obs_dx must be at least "
                f"{math.sqrt(c.length * c.width / MAX_OBS_CELLS):.3g} m"
            )
        if self.output_interval > self.t_end:
            raise ValueError(
                f"output_interval ({self.output_interval}) must not exceed t_end ({self.t_end})"
            )
        return self

    # -- derived quantities -------------------------------------------------

    def inlet_on_at(self, t: float) -> bool:
        """Inlet state from ``on_at_start`` and the schedule at time t (s)."""
        on = self.inlet.on_at_start
        for switch in self.inlet_schedule:
            if switch.t <= t:
                on = switch.on
        return on

    def inlet_span(self) -> tuple[float, float]:
        """Cross-slope extent of the inlet, m."""
        return self.inlet.y_range or (self.chute.y_min, self.chute.y_max)

    def mass_flow_rate(self) -> float:
        """Inlet mass flow while on, kg/s: m_dot = h0 W u0 rho_s (Eq. 15)."""
        lo, hi = self.inlet_span()
        return self.inlet.h0 * (hi - lo) * self.inlet.u0 * self.material.density

    def obs_shape(self) -> tuple[int, int]:
        """(ny, nx) of the observation grid."""
        c = self.chute
        return (max(1, round(c.width / self.obs_dx)), max(1, round(c.length / self.obs_dx)))

    def obs_axes(self):
        """Cell-centre coordinates (x, y) of the observation grid, m."""
        import numpy as np

        ny, nx = self.obs_shape()
        c = self.chute
        dx, dy = c.length / nx, c.width / ny
        return (
            c.x_min + dx * (np.arange(nx) + 0.5),
            c.y_min + dy * (np.arange(ny) + 0.5),
        )

    def mirror_line(self) -> float | None:
        """The line y = const about which the scene is mirror-symmetric, or None.

        A scene is symmetric about the domain's centre line when the inlet and the
        initial blocks are (spans centred, no cross-slope velocity) and every obstacle
        lies on the line or has a mirror twin.
        """
        c = self.chute
        ym = 0.5 * (c.y_min + c.y_max)
        tol = 1e-9 * max(1.0, c.width)
        lo, hi = self.inlet_span()
        if self.inlet.v0 != 0.0 or abs((lo + hi) - 2 * ym) > tol:
            return None
        for block in self.initial:
            y0, y1 = block.y_range or (c.y_min, c.y_max)
            if block.v != 0.0 or abs((y0 + y1) - 2 * ym) > tol:
                return None
        cylinders = [ob for ob in self.obstacles if ob.shape == "cylinder"]
        if cylinders:
            centres = np.array([ob.center for ob in cylinders], dtype=np.float64).reshape(-1, 2)
            diameters = np.array([ob.diameter for ob in cylinders], dtype=np.float64)
            from scipy.spatial import cKDTree

            twins = centres * (1.0, -1.0) + (0.0, 2 * ym)
            distance, nearest = cKDTree(centres).query(twins)
            twinned = (distance <= tol) & (np.abs(diameters[nearest] - diameters) <= tol)
            if not (twinned | (np.abs(centres[:, 1] - ym) <= tol)).all():
                return None
        polygons = [ob for ob in self.obstacles if ob.shape == "polygon"]
        if polygons:
            from scipy.spatial import cKDTree

            boxes = np.array([geometry.bounding_box(ob) for ob in polygons])
            centres = 0.5 * (boxes[:, :2] + boxes[:, 2:])
            tree = cKDTree(centres)
            for ob, (x, y) in zip(polygons, centres, strict=True):
                twin = geometry.mirrored(ob, ym)
                candidates = tree.query_ball_point((x, 2 * ym - y), r=2 * tol)
                if not any(geometry.same_obstacle(twin, polygons[k], tol) for k in candidates):
                    return None
        return ym

    def is_one_dimensional(self) -> bool:
        """True when nothing varies across the slope: no obstacle, inlet and initial
        blocks over the full width, no cross-slope velocity."""
        lo, hi = self.inlet_span()
        c = self.chute
        return (
            not self.obstacles
            and self.inlet.v0 == 0.0
            and lo <= c.y_min
            and hi >= c.y_max
            and all(b.y_range is None and b.v == 0.0 for b in self.initial)
        )


def _polygon_inside(k: int, ob: Polygon, c: Chute) -> None:
    """Raise naming ``obstacles[k].vertices[i]`` for the first vertex outside the domain."""
    x0, y0, x1, y1 = geometry.bounding_box(ob)
    if c.x_min <= x0 and x1 <= c.x_max and c.y_min <= y0 and y1 <= c.y_max:
        return
    for i, (x, y) in enumerate(ob.vertices):
        if not (c.x_min <= x <= c.x_max and c.y_min <= y <= c.y_max):
            raise ValueError(
                f"obstacles[{k}].vertices[{i}] {(x, y)} must lie inside the domain "
                f"x in [{c.x_min}, {c.x_max}], y in [{c.y_min}, {c.y_max}]"
            )
