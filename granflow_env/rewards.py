"""Rewards of the granflow envs: small named pure functions of one step's outcome.

Every reward is ``fn(outcome: StepOutcome, **params) -> float``; the envs select one by
name (``reward="mass_delivered"``) with ``reward_kwargs`` bound to its parameters, or
take the user's own callable of the same signature.

Chute (inlet control, per step; each also takes a :class:`StepOutcomes`, many sub-envs'
outcomes as arrays, and returns their rewards elementwise, bit for bit the scalar ones: the
native vector env's batch):

* ``mass_delivered``: kg of material that left the domain during the step, through the
  outflow edge x = x_max (and the sides when ``chute.lateral`` is "open"): the solver's
  ``mass_out`` difference.
* ``shock_height_penalty(limit)``: minus the relative excess (h2 - limit) / limit of the
  shock height h2 at the primary obstacle over ``limit`` (m, default twice the inlet
  thickness h0); 0 while h2 <= limit or without a shock.
* ``delivery_with_shock_limit(limit)``: ``mass_delivered`` plus the shock penalty
  weighted by the mass the inlet delivers in one step while on (so a 100 % excess
  costs one step's full inflow).

ObstaclePlacement (design, on the state the run ends in):

* ``protect_zone(zone, weights)``: minus the mass, kg, inside the rectangle
  ``zone = (x_lo, x_hi, y_lo, y_hi)`` (m) at the end of the run: the avalanche-defence
  objective, least material reaching the protected area. Default zone: the last
  quarter of the chute, a quarter of its width wide, on its centre line (bounds rounded
  to the nanometre, so 0.1 - 0.025 is 0.075, not 0.07500000000000001).
  ``weights="area"`` (default): each observation cell counts with the fraction of its
  area inside the zone (:func:`zone_weights`), so the objective is continuous in the
  zone's bounds and a bound on a cell centre takes half the cell; ``"centres"``: the
  cells whose centres lie in the zone count wholly (:func:`zone_mask`, the v0 rule, in
  which a bound rounded 1e-17 m past a cell centre drops a row).
* ``least_peak_thickness``: minus the largest thickness, m, within one diameter of
  any obstacle's face (the load on the obstacles).
* ``largest_vacuum_area``: the area of granular vacuum (h < 1 mm) sheltered behind the
  primary obstacle (``scene.obstacles[0]``), m^2 (see :mod:`solvers.diagnostics`).

:data:`PLACEMENT_WORST` gives each of them its worst value on a scene, the score of a
design that cannot run: minus all the mass the scene supplies (protect_zone), minus
the scene's thickness bound (least_peak_thickness, :func:`solvers.bounds.thickness_bound`)
and no vacuum (largest_vacuum_area).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from solvers import Observation, Scene
from solvers.bounds import thickness_bound
from solvers.geometry import near_face

__all__ = [
    "CHUTE_REWARDS",
    "PLACEMENT_REWARDS",
    "PLACEMENT_WORST",
    "RewardFn",
    "StepOutcome",
    "StepOutcomes",
    "default_zone",
    "delivery_with_shock_limit",
    "largest_vacuum_area",
    "least_peak_thickness",
    "mass_delivered",
    "protect_zone",
    "resolve_reward",
    "shock_height_penalty",
    "supplied_mass",
    "placement_objectives",
    "zone_mask",
    "zone_weights",
]


@dataclass(frozen=True)
class StepOutcome:
    """What a reward sees: the state before and after an env step, and the scene.

    ``diagnostics`` are the solver's (:mod:`solvers.diagnostics` plus masses, kg);
    undefined ones are NaN.
    """

    obs: Observation
    diagnostics: Mapping[str, float]
    previous_obs: Observation
    previous_diagnostics: Mapping[str, float]
    scene: Scene

    @property
    def duration(self) -> float:
        """Simulated time the step covered, s."""
        return self.obs.t - self.previous_obs.t

    @property
    def inlet_h0(self) -> float:
        """The scene's inlet thickness, m."""
        return self.scene.inlet.h0

    @property
    def mass_flow_rate(self) -> float:
        """The scene's inlet mass flow while on, kg/s (:meth:`~solvers.Scene.mass_flow_rate`)."""
        return self.scene.mass_flow_rate()


@dataclass(frozen=True)
class StepOutcomes:
    """The step outcomes of many sub-envs, as arrays (N,) (entry k: sub-env k's): what the
    Chute rewards read of a :class:`StepOutcome`, diagnostics by name (kg, m, m/s)."""

    diagnostics: Mapping[str, np.ndarray]
    previous_diagnostics: Mapping[str, np.ndarray]
    duration: np.ndarray
    """Simulated time each step covered, s."""
    inlet_h0: np.ndarray
    """Each scene's inlet thickness, m."""
    mass_flow_rate: np.ndarray
    """Each scene's inlet mass flow while on, kg/s."""


RewardFn = Callable[..., float]


# -- inlet control ------------------------------------------------------------


def mass_delivered(o: StepOutcome | StepOutcomes) -> Any:
    """Mass that left the domain (x = x_max, open sides) during the step, kg."""
    return o.diagnostics["mass_out"] - o.previous_diagnostics["mass_out"]


def shock_height_penalty(o: StepOutcome | StepOutcomes, limit: float | None = None) -> Any:
    """-(h2 - limit) / limit when the shock height h2 exceeds ``limit`` (m, default twice
    the inlet thickness h0), else 0."""
    limit = 2.0 * o.inlet_h0 if limit is None else float(limit)
    h2 = np.asarray(o.diagnostics.get("h2", math.nan))
    over = np.isfinite(h2) & (h2 > limit)
    return np.where(over, -(h2 - limit) / limit, 0.0)[()]


def delivery_with_shock_limit(o: StepOutcome | StepOutcomes, limit: float | None = None) -> Any:
    """``mass_delivered`` + (inlet mass per step) * ``shock_height_penalty``, kg."""
    full_step = o.mass_flow_rate * o.duration
    return mass_delivered(o) + full_step * shock_height_penalty(o, limit)


# -- obstacle placement -------------------------------------------------------


def default_zone(scene: Scene) -> tuple[float, float, float, float]:
    """The last quarter of the chute, a quarter of its width wide, on its centre line, m."""
    c = scene.chute
    yc = 0.5 * (c.y_min + c.y_max)
    zone = (c.x_max - 0.25 * c.length, c.x_max, yc - 0.125 * c.width, yc + 0.125 * c.width)
    x0, x1, y0, y1 = (round(v, ZONE_DIGITS) for v in zone)
    return x0, x1, y0, y1


ZONE_DIGITS = 9
"""Decimals (m) the default zone's bounds are rounded to: nanometres, far below any cell."""


def _check_zone(zone) -> tuple[float, float, float, float]:
    x_lo, x_hi, y_lo, y_hi = (float(z) for z in zone)
    if not (x_hi > x_lo and y_hi > y_lo):
        raise ValueError(f"zone {zone} must be (x_lo, x_hi, y_lo, y_hi) with x_hi > x_lo "
                         "and y_hi > y_lo (m)")
    return x_lo, x_hi, y_lo, y_hi


def _overlap(centres: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Fraction of each cell (uniform spacing, given by its centres) inside [lo, hi]."""
    width = float(centres[1] - centres[0]) if len(centres) > 1 else 2.0 * (hi - lo)
    left = centres - 0.5 * width
    return np.clip(np.minimum(left + width, hi) - np.maximum(left, lo), 0.0, None) / width


def zone_mask(x: np.ndarray, y: np.ndarray, zone: tuple[float, float, float, float]) -> np.ndarray:
    """Cells (ny, nx) whose centres lie in ``zone = (x_lo, x_hi, y_lo, y_hi)``; at least one."""
    x_lo, x_hi, y_lo, y_hi = _check_zone(zone)
    X, Y = np.meshgrid(x, y)
    mask = (X >= x_lo) & (X <= x_hi) & (Y >= y_lo) & (Y <= y_hi)
    if not mask.any():
        raise ValueError(
            f"zone {zone} holds no observation cell centre (x from {x[0]:.4g} to {x[-1]:.4g} m, "
            f"y from {y[0]:.4g} to {y[-1]:.4g} m)"
        )
    return mask


def zone_weights(x: np.ndarray, y: np.ndarray, zone: tuple[float, float, float, float],
                 ) -> np.ndarray:
    """Fraction (ny, nx) of each cell's area inside ``zone = (x_lo, x_hi, y_lo, y_hi)`` (m),
    for the uniform grid of cell centres x (nx,), y (ny,); some cell must overlap it."""
    x_lo, x_hi, y_lo, y_hi = _check_zone(zone)
    weights = np.outer(_overlap(np.asarray(y), y_lo, y_hi), _overlap(np.asarray(x), x_lo, x_hi))
    if not weights.any():
        raise ValueError(
            f"zone {zone} overlaps no observation cell (x from {x[0]:.4g} to {x[-1]:.4g} m, "
            f"y from {y[0]:.4g} to {y[-1]:.4g} m, cell centres)"
        )
    return weights


def _cell_area(obs: Observation, scene: Scene) -> float:
    ny, nx = obs.h.shape
    return (scene.chute.length / nx) * (scene.chute.width / ny)


def protect_zone(o: StepOutcome, zone: tuple[float, float, float, float] | None = None,
                 weights: str = "area") -> float:
    """Minus the mass inside ``zone`` (m; default :func:`default_zone`) at the run's end, kg.

    ``weights``: "area" (cells weighted by their area inside the zone) or "centres" (cells
    whose centres lie inside, the v0 rule)."""
    zone = default_zone(o.scene) if zone is None else zone
    if weights == "area":
        w = zone_weights(o.obs.x, o.obs.y, zone) * ~o.obs.solid
    elif weights == "centres":
        w = (zone_mask(o.obs.x, o.obs.y, zone) & ~o.obs.solid).astype(float)
    else:
        raise ValueError(f"protect_zone weights must be 'area' or 'centres', got {weights!r}")
    volume = float((o.obs.h * w).sum()) * _cell_area(o.obs, o.scene)
    return -o.scene.material.density * volume


def least_peak_thickness(o: StepOutcome) -> float:
    """Minus the largest thickness within one diameter of any obstacle's face, m."""
    X, Y = np.meshgrid(o.obs.x, o.obs.y)
    near = np.zeros(X.shape, dtype=bool)
    for ob in o.scene.obstacles:
        near |= near_face(ob, X, Y)
    near &= ~o.obs.solid
    return -float(o.obs.h[near].max()) if near.any() else 0.0


def largest_vacuum_area(o: StepOutcome) -> float:
    """Granular vacuum area behind the primary obstacle, m^2 (0 when undefined)."""
    area = o.diagnostics.get("vacuum_area", math.nan)
    return float(area) if math.isfinite(area) else 0.0


def supplied_mass(scene: Scene) -> float:
    """Most mass the scene can put on the chute, kg: the inlet on until t_end plus the blocks."""
    c = scene.chute
    blocks = sum(b.h * (b.x_range[1] - b.x_range[0])
                 * ((b.y_range or (c.y_min, c.y_max))[1] - (b.y_range or (c.y_min, c.y_max))[0])
                 for b in scene.initial)
    return scene.mass_flow_rate() * scene.t_end + scene.material.density * blocks


def _all_supplied_mass_in_zone(scene: Scene) -> float:
    return -supplied_mass(scene)


def _thickest_flow(scene: Scene) -> float:
    return -thickness_bound(scene)


def _no_vacuum(scene: Scene) -> float:
    return 0.0


CHUTE_REWARDS: dict[str, RewardFn] = {
    "mass_delivered": mass_delivered,
    "shock_height_penalty": shock_height_penalty,
    "delivery_with_shock_limit": delivery_with_shock_limit,
}
PLACEMENT_REWARDS: dict[str, RewardFn] = {
    "protect_zone": protect_zone,
    "least_peak_thickness": least_peak_thickness,
    "largest_vacuum_area": largest_vacuum_area,
}
PLACEMENT_WORST: dict[str, Callable[[Scene], float]] = {
    "protect_zone": _all_supplied_mass_in_zone,
    "least_peak_thickness": _thickest_flow,
    "largest_vacuum_area": _no_vacuum,
}
"""Worst value of each placement reward on a scene (the v0 score of a failed design)."""


def placement_objectives(o: StepOutcome, zone: tuple[float, float, float, float] | None = None,
                         weights: str = "area") -> dict[str, float]:
    """Every placement objective of one outcome, by name (protect_zone over ``zone``)."""
    return {"protect_zone": protect_zone(o, zone, weights),
            "least_peak_thickness": least_peak_thickness(o),
            "largest_vacuum_area": largest_vacuum_area(o)}


def resolve_reward(reward: str | RewardFn, known: Mapping[str, RewardFn],
                   reward_kwargs: Mapping[str, Any] | None) -> RewardFn:
    """The reward named ``reward`` in ``known`` (or the callable itself), kwargs bound."""
    if isinstance(reward, str):
        if reward not in known:
            raise ValueError(f"reward must be one of {sorted(known)} or a callable, got {reward!r}")
        reward = known[reward]
    elif not callable(reward):
        raise TypeError(f"reward must be a name or a callable(outcome) -> float, got {reward!r}")
    return partial(reward, **dict(reward_kwargs or {}))
