"""The structures ObstaclePlacement places: a cylinder, a wedge, a wall, a V-deflector or a
polygon template, each placed by its reference point and turned by its heading.

A :class:`Structure` turns one obstacle's share of the action, in metres and degrees,
into a scene obstacle. Its parameters, in action order: ``x``, ``y`` (the reference
point, m), ``heading_deg`` (polygons only: degrees from +x, the downslope direction) and
the free dimensions (those given a range), then the fixed ones complete the shape:

* ``"cylinder"``: reference point the centre; ``diameter`` (m). No heading.
* ``"wedge"``: the triangle of :meth:`solvers.scene.Polygon.wedge`; reference point its
  centroid (two thirds of ``length`` from the apex along the axis); ``half_angle_deg``,
  ``length`` (m); heading the axis from the apex (0: the apex points upslope).
* ``"wall"``: the rectangle of :meth:`~solvers.scene.Polygon.wall`, centred on the
  reference point; ``length``, ``thickness`` (m); heading its normal (0: across the slope).
* ``"v_deflector"``: :meth:`~solvers.scene.Polygon.v_deflector`; reference point its
  centroid (on the axis); ``half_angle_deg``, ``arm_length``, ``thickness`` (m); heading
  as the wedge's (0: the V points upslope and opens downslope).
* a polygon template (a :class:`~solvers.scene.Polygon` or its vertex list, m): the
  cross-section at heading 0, turned about its centroid by the heading and scaled by
  ``scale`` about it; the reference point is where its centroid goes.

Every polygon turns about its reference point, so a placement whose reference point moves
by whole cells has the same geometry relative to the compute grid at any heading (the
placement env's lattice smoothing relies on this).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from solvers.scene import Polygon

__all__ = ["DEFAULT_DIMENSIONS", "DEFAULT_HEADING_RANGE", "STRUCTURES", "Structure",
           "centroid", "make_structure"]

STRUCTURES = ("cylinder", "wedge", "wall", "v_deflector")
"""The named structures; a polygon template is the fifth kind ("polygon")."""
DEFAULT_DIMENSIONS: dict[str, dict[str, float]] = {
    "cylinder": {"diameter": 0.028},
    "wedge": {"half_angle_deg": 20.0, "length": 0.04},
    "wall": {"length": 0.04, "thickness": 0.006},
    "v_deflector": {"half_angle_deg": 30.0, "arm_length": 0.03, "thickness": 0.006},
    "polygon": {"scale": 1.0},
}
"""Each structure's dimensions (m; angles in degrees) and their defaults (the cylinder:
the paper's 28 mm; a 20 degree, 40 mm wedge is 29 mm across its base)."""
DEFAULT_HEADING_RANGE = (-45.0, 45.0)
"""Headings a polygon structure may take, degrees from +x (downslope)."""
_ANGLES = {"half_angle_deg": (0.0, 90.0)}
"""Open ranges of the angular dimensions, degrees."""


def centroid(vertices: np.ndarray) -> np.ndarray:
    """Area centroid (x, y), m, of a simple polygon with vertices (n, 2), m."""
    x, y = vertices[:, 0], vertices[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def _unit(heading_deg: float) -> np.ndarray:
    a = math.radians(heading_deg)
    return np.array([math.cos(a), math.sin(a)])


@dataclass(frozen=True)
class Structure:
    """One kind of obstacle with its fixed dimensions, free ones (ranges) and headings.

    ``kind``: one of :data:`STRUCTURES` or "polygon"; ``dimensions``: every dimension's
    value (the free ones' middles); ``ranges``: free dimension -> (lo, hi), in action
    order; ``heading_range``: (lo, hi) degrees, None for the cylinder; ``template``: a
    polygon's vertices about its centroid at heading 0 (m)."""

    kind: str
    dimensions: dict[str, float]
    ranges: dict[str, tuple[float, float]]
    heading_range: tuple[float, float] | None
    template: np.ndarray | None = field(default=None, compare=False)

    @property
    def parameter_names(self) -> list[str]:
        """One obstacle's parameters in action order: x, y[, heading_deg], free dimensions."""
        return ["x", "y", *(["heading_deg"] if self.heading_range else []), *self.ranges]

    def bounds(self, region: tuple[float, float, float, float]) -> tuple[list[float], list[float]]:
        """(low, high) of one obstacle's parameters over the admissible ``region``."""
        low, high = [region[0], region[2]], [region[1], region[3]]
        if self.heading_range:
            low.append(self.heading_range[0])
            high.append(self.heading_range[1])
        low += [lo for lo, _ in self.ranges.values()]
        high += [hi for _, hi in self.ranges.values()]
        return low, high

    def design(self, parameters: Sequence[float]) -> tuple[float, ...]:
        """One obstacle as placed: (x, y, d) for a cylinder, (x, y, heading_deg, *every
        dimension in :data:`DEFAULT_DIMENSIONS` order) for a polygon."""
        named = dict(zip(self.parameter_names, map(float, parameters), strict=True))
        dims = tuple(named.get(k, v) for k, v in self.dimensions.items())
        if self.heading_range is None:
            return (named["x"], named["y"], *dims)
        return (named["x"], named["y"], named["heading_deg"], *dims)

    def moved(self, design: tuple[float, ...], x: float, y: float) -> tuple[float, ...]:
        """``design`` with its reference point at (x, y), m."""
        return (x, y, *design[2:])

    def obstacle(self, design: tuple[float, ...]) -> dict[str, Any]:
        """The scene obstacle (a mapping of its fields) of one ``design``."""
        if self.heading_range is None:
            x, y, d = design
            return {"center": [x, y], "diameter": d}
        x, y, heading, *values = design
        dims = dict(zip(self.dimensions, values, strict=True))
        c = np.array([x, y])
        if self.kind == "wedge":
            axis = _unit(heading)
            polygon = Polygon.wedge(tuple(c - 2.0 / 3.0 * dims["length"] * axis),
                                    dims["half_angle_deg"], dims["length"], heading)
            return polygon.model_dump()
        if self.kind == "wall":
            along = 0.5 * dims["length"] * _unit(heading + 90.0)
            return Polygon.wall(tuple(c - along), tuple(c + along), dims["thickness"]).model_dump()
        if self.kind == "v_deflector":
            shape = Polygon.v_deflector((0.0, 0.0), dims["half_angle_deg"], dims["arm_length"],
                                        dims["thickness"])
            offset = centroid(np.asarray(shape.vertices))[0]
            polygon = Polygon.v_deflector(tuple(c - offset * _unit(heading)),
                                          dims["half_angle_deg"], dims["arm_length"],
                                          dims["thickness"], heading)
            return polygon.model_dump()
        assert self.template is not None
        a = math.radians(heading)
        rotation = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        vertices = c + dims["scale"] * self.template @ rotation.T
        return {"shape": "polygon", "vertices": [tuple(map(float, v)) for v in vertices]}

    def radius(self) -> float:
        """Largest distance from the reference point to the cross-section at any heading
        and free dimension in range, m (a dimension's upper bound, every shape growing
        with each of its lengths and half-angles), up to float rounding."""
        largest = {**self.dimensions, **{k: hi for k, (_, hi) in self.ranges.items()}}
        if self.heading_range is None:
            return 0.5 * largest["diameter"]
        design = (0.0, 0.0, 0.0, *(largest[k] for k in self.dimensions))
        vertices = np.asarray(self.obstacle(design)["vertices"])
        return float(np.hypot(vertices[:, 0], vertices[:, 1]).max())


def _range(name: str, value: Any) -> tuple[float, float]:
    lo, hi = (float(v) for v in value)
    open_lo, open_hi = _ANGLES.get(name, (0.0, math.inf))
    if not (open_lo < lo <= hi < open_hi):
        raise ValueError(f"dimension_ranges[{name!r}] ({lo}, {hi}) must satisfy "
                         f"{open_lo} < lo <= hi < {open_hi}")
    return lo, hi


def make_structure(structure: str | Polygon | Sequence[Sequence[float]] = "cylinder",
                   dimensions: Mapping[str, float] | None = None,
                   dimension_ranges: Mapping[str, Sequence[float]] | None = None,
                   heading_range: Sequence[float] | None = None) -> Structure:
    """The :class:`Structure` of the placement env's keywords (see the module docstring);
    ``ValueError`` naming the keyword for a structure, dimension or range it cannot take."""
    template = None
    if isinstance(structure, str):
        if structure not in STRUCTURES:
            raise ValueError(f"structure must be one of {STRUCTURES} or a polygon template "
                             f"(a Polygon or its vertices), got {structure!r}")
        kind = structure
    else:
        polygon = (structure if isinstance(structure, Polygon)
                   else Polygon(vertices=[(float(x), float(y)) for x, y in structure]))
        vertices = np.asarray(polygon.vertices, dtype=np.float64)
        template, kind = vertices - centroid(vertices), "polygon"
    known = DEFAULT_DIMENSIONS[kind]
    for keyword, given in (("dimensions", dimensions), ("dimension_ranges", dimension_ranges)):
        unknown = sorted(set(given or {}) - set(known))
        if unknown:
            raise ValueError(f"{keyword} {unknown} are not dimensions of the {kind}: it has "
                             f"{sorted(known)}")
    given_ranges = dict(dimension_ranges or {})
    ranges = {k: _range(k, given_ranges[k]) for k in known if k in given_ranges}
    values = dict(known)
    for k, v in (dimensions or {}).items():
        values[k] = float(v)
        _range(k, (v, v))
    values.update({k: 0.5 * (lo + hi) for k, (lo, hi) in ranges.items()})
    if kind == "cylinder":
        if heading_range is not None:
            raise ValueError("heading_range is for polygon structures: a cylinder has no heading")
        return Structure(kind, values, ranges, None)
    lo, hi = DEFAULT_HEADING_RANGE if heading_range is None else (float(v) for v in heading_range)
    if not (-180.0 <= lo <= hi <= 180.0):
        raise ValueError(f"heading_range ({lo}, {hi}) must satisfy -180 <= lo <= hi <= 180 degrees")
    return Structure(kind, values, ranges, (lo, hi), template)
