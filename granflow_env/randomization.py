"""Seeded randomisation of an env's scene: per-episode overrides drawn within declared ranges.

A :class:`SceneRandomization` declares which scene quantities vary from episode to
episode and over which ranges (all optional; SI units):

* ``h0`` (m) and ``u0`` (m/s): the inlet thickness and downslope speed, each uniform in
  its (lo, hi);
* ``delta_deg`` (degrees): the basal friction angle of a Coulomb friction law, uniform in
  (lo, hi);
* ``obstacle_jitter`` (m): every obstacle (a cylinder or a polygon, moved whole) moves
  by a uniform offset in [-jitter, jitter] along x and along y.

:meth:`SceneRandomization.draw` turns the env's random generator into a mapping of scene
overrides (the same form as ``reset(options=...)``), so a seeded ``reset`` gives the same
scene every time. :meth:`SceneRandomization.extreme_scene` is the fastest, thickest
scene of the family, from which the observation bounds are computed.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from solvers import CoulombFriction, Scene
from solvers.geometry import bounding_box, gap, translated

from .overrides import override_scene

__all__ = ["SceneRandomization"]

Range = tuple[float, float]


class SceneRandomization(BaseModel):
    """Ranges of the scene quantities an env draws anew at every reset (None: kept fixed)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    h0: Range | None = None
    """Inlet thickness range (lo, hi), m; both within the Scene's (0, 1]."""
    u0: Range | None = None
    """Inlet downslope speed range (lo, hi), m/s; both within the Scene's [0, 50]."""
    delta_deg: Range | None = None
    """Coulomb basal friction angle range (lo, hi), degrees, within [0, 90)."""
    obstacle_jitter: Annotated[float, Field(ge=0.0)] = 0.0
    """Largest offset of an obstacle along x and along y, m, >= 0."""

    @model_validator(mode="after")
    def _ordered(self) -> SceneRandomization:
        for name in ("h0", "u0", "delta_deg"):
            bounds = getattr(self, name)
            if bounds is not None and not bounds[0] <= bounds[1]:
                raise ValueError(f"randomize.{name} {bounds} must be (lo, hi) with lo <= hi")
        return self

    def check(self, scene: Scene) -> None:
        """Raise ValueError unless every scene of the family is valid.

        Validates the two extreme scenes (each range's lower and upper end) and requires
        the jitter to keep every obstacle clear of the domain edges and of the others.
        """
        if self.delta_deg is not None and not isinstance(scene.friction, CoulombFriction):
            raise ValueError(f"randomize.delta_deg varies a Coulomb friction angle; the scene's "
                             f"friction law is {scene.friction.law!r}")
        for end in (0, 1):
            override_scene(scene, self._overrides(scene, end=end), source="randomize")
        if self.obstacle_jitter > 0.0:
            clearance = _obstacle_clearance(scene)
            largest = clearance / math.sqrt(2.0)
            if self.obstacle_jitter >= largest:
                raise ValueError(f"randomize.obstacle_jitter {self.obstacle_jitter} m must be "
                                 f"below {largest:.4g} m: the obstacles' clearance to the domain "
                                 f"edges and to each other ({clearance:.4g} m) over sqrt(2)")

    def _overrides(self, scene: Scene, *, end: int | None = None,
                   rng: np.random.Generator | None = None) -> dict[str, Any]:
        """Overrides at one end of every range (``end`` 0 or 1), or drawn from ``rng``."""

        def value(bounds: Range) -> float:
            return float(bounds[end]) if rng is None else float(rng.uniform(*bounds))

        overrides: dict[str, Any] = {}
        inlet = {name: value(getattr(self, name)) for name in ("h0", "u0")
                 if getattr(self, name) is not None}
        if inlet:
            overrides["inlet"] = inlet
        if self.delta_deg is not None:
            # the law is replaced whole (solvers.overrides): carry its earth-pressure model over
            ep = scene.friction.earth_pressure
            overrides["friction"] = {"law": "coulomb", "delta_deg": value(self.delta_deg)} | (
                {} if ep is None else {"earth_pressure": ep.model_dump()})
        if self.obstacle_jitter > 0.0 and scene.obstacles and rng is not None:
            offsets = rng.uniform(-self.obstacle_jitter, self.obstacle_jitter,
                                  size=(len(scene.obstacles), 2))
            overrides["obstacles"] = [translated(ob, float(dx), float(dy)).model_dump()
                                      for ob, (dx, dy) in zip(scene.obstacles, offsets, strict=True)]
        return overrides

    def draw(self, scene: Scene, rng: np.random.Generator) -> dict[str, Any]:
        """Scene overrides for one episode of ``scene``, drawn from ``rng``."""
        return self._overrides(scene, rng=rng)

    def extreme_scene(self, scene: Scene) -> Scene:
        """``scene`` with the thickest, fastest inlet and least friction of the family."""
        overrides = self._overrides(scene, end=1)
        if self.delta_deg is not None:
            overrides["friction"]["delta_deg"] = float(self.delta_deg[0])
        return override_scene(scene, overrides, source="randomize")


def _obstacle_clearance(scene: Scene) -> float:
    """Smallest free distance (m) from an obstacle to a domain edge, or half the gap to another."""
    c = scene.chute
    clearance = math.inf
    for k, ob in enumerate(scene.obstacles):
        x0, y0, x1, y1 = bounding_box(ob)
        clearance = min(clearance, x0 - c.x_min, c.x_max - x1, y0 - c.y_min, c.y_max - y1)
        for other in scene.obstacles[:k]:
            clearance = min(clearance, 0.5 * gap(ob, other))
    return clearance
