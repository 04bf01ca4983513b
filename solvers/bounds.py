"""How fast and how thick a scene's flow can get: estimates from the depth-averaged balances.

These are the scales of a scene's fields (e.g. the bounds of an env observation): close
to what a flow reaches, not a guarantee. A value beyond them is possible (a deposit
piling up on a slope below the friction angle, flow focused between obstacles) and is
for the caller to count, never to hide.

* Speed: a source of material (the inlet, or an initial block) of thickness h and speed
  u starts at most at u + 2 sqrt(g cos(zeta) h) (the front of a collapsing layer, the
  dam-break solution); down the chute length L the net downslope acceleration
  g (sin(zeta) - mu_min cos(zeta)), with the least friction coefficient mu_min of the
  scene's basal law, adds at most 2 g (sin(zeta) - mu_min cos(zeta)) L to u^2.
* Thickness: that fastest flow, thinned to h1 = q / u1 by mass conservation (q the
  source's volume flux per unit width, h u plus the dam-break flux (8/27) h sqrt(g
  cos(zeta) h) of a collapsing layer), jumps in the bow shock of an obstacle to
  h2 = h1 (sqrt(1 + 8 Fr1^2) - 1) / 2 (Rankine-Hugoniot, Fr1 = u1 / sqrt(g cos(zeta)
  h1)) and rises further by the head u2^2 / (2 g cos(zeta)) where it stagnates against
  the obstacle; no source is thinner than itself.
* Earth pressure (``friction.earth_pressure``, Savage-Hutter's K, docs/continuum.md): the
  pressure is K g cos(zeta) h^2 / 2 and the wave speed sqrt(K g cos(zeta) h). A collapsing
  source and the accelerating stream extend (K = K_act), the flow compressed in front of an
  obstacle is at full passive yield (K = K_pass, measured on the centre line of paper-2022
  from the jump's foot to the face). So the dam-break speed and flux take K_act, the bow shock
  is the jump from K1 = K_act to K2 = K_pass, r = h2 / h1 the largest root of
  K2 r^3 - (K1 + 2 Fr1^2) r + 2 Fr1^2 = 0 (mass and momentum h u^2 + K g cos(zeta) h^2 / 2
  across it), and the stagnation head is u2^2 / (2 K_pass g cos(zeta)). With K = 1 (no
  earth-pressure model) every expression is the hydrostatic one above.

Both carry the factor ``BOUND_MARGIN``. paper-2022 on the default continuum solver
reaches |u| = 2.30 m/s and h = 86 mm (2 mm observation cells); its bounds are 3.03 m/s
and 135 mm. With Savage-Hutter's K (internal angle 26 deg: K_act 0.666, K_pass 2.285) it
reaches |u| = 2.24 m/s and h = 57 mm over 0-1.0 s (dx = 1 mm, 2 mm observation cells, frames
every 10 ms); its bounds are 2.91 m/s and 86 mm (the hydrostatic ones, 3.03 m/s and 135 mm,
would be more than twice its thickness). On the tiny chute of the tests the flow fills 52 % of
the thickness bound and 67 % of the speed bound with this K (29 % and 68 % with K = 1).
"""

from __future__ import annotations

import math

from .scene import CoulombFriction, MuIbFriction, PouliquenFriction, Scene

__all__ = ["BOUND_MARGIN", "earth_pressure_coefficients", "jump_ratio", "least_friction", "speed_bound",
           "thickness_bound"]

BOUND_MARGIN = 1.25
"""Factor between the estimates and the bounds returned."""


DAM_BREAK_FLUX = 8.0 / 27.0
"""Largest volume flux of a collapsing layer of thickness h, in units of h sqrt(g cos(zeta) h)
(Ritter's dam-break solution at the dam site)."""


def least_friction(friction: CoulombFriction | MuIbFriction | PouliquenFriction) -> float:
    """Least basal friction coefficient the law gives at any thickness and speed."""
    if isinstance(friction, CoulombFriction):
        return friction.mu
    if isinstance(friction, MuIbFriction):
        return min(friction.mu1, friction.mu2)
    return math.tan(math.radians(min(friction.delta1_deg, friction.delta2_deg)))


def earth_pressure_coefficients(scene: Scene) -> tuple[float, float]:
    """(active, passive) K_x of the scene's continuum: (1, 1) without an earth-pressure model."""
    law = scene.friction
    if law.earth_pressure is None:
        return 1.0, 1.0
    return law.earth_pressure.coefficients(law.basal_angle_deg)


def jump_ratio(froude_sq: float, k1: float = 1.0, k2: float = 1.0) -> float:
    """h2 / h1 across a stationary jump from pressure coefficient ``k1`` to ``k2``, for
    Fr1^2 = u1^2 / (g cos(zeta) h1): the largest root of k2 r^3 - (k1 + 2 Fr1^2) r + 2 Fr1^2 = 0
    (Eq. 19, (sqrt(1 + 8 Fr1^2 / k) - 1) / 2, when k1 = k2 = k); for k1 != k2, 1 when the
    cubic has no root beyond its minimum (no jump)."""
    if k1 == k2:
        return 0.5 * (math.sqrt(1.0 + 8.0 * froude_sq / k1) - 1.0)
    a, b = k1 + 2.0 * froude_sq, 2.0 * froude_sq
    r_min = math.sqrt(a / (3.0 * k2))  # the cubic's minimum for r > 0
    if k2 * r_min**3 - a * r_min + b >= 0.0:
        return 1.0
    r = math.sqrt(a / k2)  # beyond the largest root (the cubic is b > 0 there): Newton from the
    for _ in range(100):  # right on this convex, increasing branch falls monotonically onto it
        step = (k2 * r**3 - a * r + b) / (3.0 * k2 * r**2 - a)
        r -= step
        if abs(step) <= 1e-15 * r:
            break
    return max(r, 1.0)


def _sources(scene: Scene) -> list[tuple[float, float]]:
    """(thickness m, speed m/s) of every source of material: the inlet and initial blocks."""
    inlet = scene.inlet
    return [(inlet.h0, math.hypot(inlet.u0, inlet.v0))] + [
        (block.h, math.hypot(block.u, block.v)) for block in scene.initial]


def _start_speed(h: float, speed: float, g_active: float) -> float:
    """Largest speed a source of thickness h (m) moving at ``speed`` (m/s) sets off with, for
    the active K times g cos(zeta), ``g_active`` (m/s^2)."""
    return speed + 2.0 * math.sqrt(g_active * h)


def _fastest(scene: Scene, start: float) -> float:
    """Speed (m/s) a flow starting at ``start`` m/s reaches at the end of the chute."""
    c = scene.chute
    accel = c.g * (math.sin(c.zeta) - least_friction(scene.friction) * math.cos(c.zeta))
    return math.sqrt(start**2 + 2.0 * max(accel, 0.0) * c.length)


def speed_bound(scene: Scene) -> float:
    """Largest depth-averaged speed of the scene's flow, m/s (times ``BOUND_MARGIN``)."""
    g_active = earth_pressure_coefficients(scene)[0] * scene.chute.g * math.cos(scene.chute.zeta)
    start = max(_start_speed(h, speed, g_active) for h, speed in _sources(scene))
    return BOUND_MARGIN * _fastest(scene, start)


def _stagnation_thickness(h: float, speed: float, scene: Scene) -> float:
    """Thickness (m) of a source's flow stagnating behind a bow shock at its fastest."""
    g_normal = scene.chute.g * math.cos(scene.chute.zeta)
    k_act, k_pass = earth_pressure_coefficients(scene)
    start = _start_speed(h, speed, k_act * g_normal)
    flux = h * (speed + DAM_BREAK_FLUX * math.sqrt(k_act * g_normal * h))
    u1 = _fastest(scene, start)
    h1 = flux / u1
    froude_sq = u1**2 / (g_normal * h1)
    h2 = h1 * jump_ratio(froude_sq, k_act, k_pass)
    u2 = flux / h2
    return max(h, h2 + u2**2 / (2.0 * k_pass * g_normal))


def thickness_bound(scene: Scene) -> float:
    """Largest thickness of the scene's flow, m (times ``BOUND_MARGIN``)."""
    return BOUND_MARGIN * max(_stagnation_thickness(h, speed, scene)
                              for h, speed in _sources(scene))
