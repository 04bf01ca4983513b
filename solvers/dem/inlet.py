"""The DEM inlet: a conveyor of randomly placed particle rows feeding the chute at a set mass flow.

Upstream of the release line x = x_min lies a zone of length ``ZONE_SPACINGS`` spacings
a = 1.1 d_max (d_max the largest parcel diameter) where particles move kinematically (no
forces act on them, they push the free particles downstream of them). The zone is stacked
in layers of height a; layer k moves at the inlet velocity profile's value u_k at its
mid-height, and a new row is appended at the zone's upstream end every time the previous
row has moved a. A row holds at most n_row = floor(W / a) particles across the inlet span
W; its particles sit at seeded random cross-slope positions, a uniformly random
configuration of hard rods of length a on the span (sorted uniform gaps, so they never
overlap and no lattice lanes form), jittered by less than (a - d_max) / 2 downslope and
normal to the bed. Diameters are drawn uniformly in d (1 -/+ s) (s the size spread).

Mass flow: each layer owes ``layer_fill[k]`` n_row mean parcel masses per row
(``layer_acc`` holds what it still owes, in mean masses); a row takes parcels while the
next drawn parcel's mass fits in what is owed (a parcel that does not fit is drawn again
first in the next row), so the delivered mass equals the scene's
m_dot = h0 W u0 rho_s (Eq. 15, rho_s the density carried by h, ``carried_density``) up to
the owed remainder, less than one parcel per layer, whatever the size spread. Full layers
fill ``ROW_FILL`` of a row on average (room for random gaps and for large parcels); the
top layer takes the rest. This **loose** stream enters at a solid fraction of about 0.32
(one size), several h0 deep (``depth``: 48 mm for the paper's solid-equivalent h0 = 15 mm
at 4 mm parcels) and collapses as it runs down the chute.

A **settled** stream (``solid_fraction`` phi_in given) enters at phi_in instead: rows and
layers a = ``SETTLED_SPACING`` d_max apart, full layers filled to
phi_in a^2 W / (n_row pi E[D^3] / 6) of a row's n_row places, their sites covering at most
``MAX_FILL`` of the span (so phi_in is at most about 0.48 for one size; ``docs/density.md`` gives the dense flowing
layer's measured value on the paper's obstacle-free chute). Velocity profiles:
uniform u0, or linear from u_b = ratio * u0 at the bed to 2 u0 - u_b at the top, which
keeps the depth average at u0 (the paper's Sec. V A).

Particles become free when they cross x_min, or earlier when a free particle touches
them: a jam that backs up into the zone (an obstacle close to the inlet) is then not
rammed by the conveyor, and a layer whose entry free particles occupy skips its rows, so
a choked inlet delivers less than m_dot (the particle counts stay exact). With
``jam_release=False`` (``DEMConfig.inlet_jam_release``) neither happens: particles are
released at x_min only and every row is placed on schedule, as the ``lammps`` kind's inlet
does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["InletStream", "MAX_FILL", "SETTLED_SPACING", "ZONE_SPACINGS"]

ZONE_SPACINGS = 2.0
"""Length of the kinematic inlet zone upstream of x_min, in lattice spacings."""
SPACING_OVER_DMAX = 1.1
"""Row spacing (downslope, between layers and the cross-slope rod length) / largest parcel
diameter."""
ROW_FILL = 0.8
"""Mean fraction of a row's n_row places taken in the full layers of the loose stream."""
SETTLED_SPACING = 1.01
"""Row spacing / largest parcel diameter of the settled stream."""
MAX_FILL = 0.95
"""Largest mean fraction of the span a settled row's parcel sites cover (random gaps remain)."""


def mean_cube(d: float, dispersity: float) -> float:
    """E[D^3], m^3, for D uniform in [d (1 - s), d (1 + s)]."""
    lo, hi = d * (1.0 - dispersity), d * (1.0 + dispersity)
    if hi == lo:
        return d**3
    return (hi**4 - lo**4) / (4.0 * (hi - lo))


@dataclass
class InletStream:
    """Inlet geometry and schedule state handed to the kernels (see the module docstring).

    Args:
        x_release: x_min, m; particles are free downstream of it.
        y_span: (lo, hi) cross-slope extent of the inlet, m.
        h0, u0, v0: solid-equivalent thickness (m) and depth-averaged velocities (m/s).
        profile: "uniform" or "linear"; basal_ratio: u_b / u0 for "linear".
        density: parcel density, kg/m^3; diameter: mean parcel diameter, m;
        dispersity: half-width of the uniform diameter distribution relative to it.
        carried_density: density carried by h0 in m_dot = rho_s h0 W u0, kg/m^3 (None:
            ``density``).
        solid_fraction: the settled stream's solid fraction phi_in (None: the loose one).
        jam_release: release zone particles a free particle touches and skip the rows of
            layers whose entry free particles occupy (False: the conveyor keeps its
            schedule and releases at x_min only, whatever the flow does).
    """

    x_release: float
    y_span: tuple[float, float]
    h0: float
    u0: float
    v0: float
    profile: str
    basal_ratio: float
    density: float
    diameter: float
    dispersity: float
    carried_density: float | None = None
    solid_fraction: float | None = None
    jam_release: bool = True
    layer_z: np.ndarray = field(init=False)
    layer_u: np.ndarray = field(init=False)
    layer_fill: np.ndarray = field(init=False)
    row_y: np.ndarray = field(init=False)
    """Scratch (n_row,) the kernel fills with the cross-slope positions of the row it places."""

    def __post_init__(self) -> None:
        d_max = self.diameter * (1.0 + self.dispersity)
        if self.carried_density is None:
            self.carried_density = self.density
        settled = self.solid_fraction is not None
        self.spacing = (SETTLED_SPACING if settled else SPACING_OVER_DMAX) * d_max
        self.jitter = 0.45 * (self.spacing - d_max)
        lo, hi = self.y_span
        n_row = int((hi - lo) / self.spacing)
        if n_row < 1:
            raise ValueError(
                f"the inlet span ({hi - lo:.4g} m) is narrower than one parcel site "
                f"({self.spacing:.4g} m); widen the inlet or lower particle_scale"
            )
        self.row_y = np.zeros(n_row)
        mean_volume = math.pi / 6.0 * mean_cube(self.diameter, self.dispersity)
        self.mean_mass = self.density * mean_volume
        self.row_fill = ROW_FILL
        if settled:
            # n_row fill parcels per row of the span W, one spacing downslope and high
            per_fill = n_row * mean_volume / (self.spacing**2 * (hi - lo))
            self.row_fill = self.solid_fraction / per_fill
            most = min(1.0, MAX_FILL * (hi - lo) / (n_row * self.spacing))
            if self.row_fill > most:
                top = most * per_fill
                raise ValueError(
                    f"inlet_solid_fraction={self.solid_fraction:.4g} is denser than the settled "
                    f"inlet's rows can hold at this size spread ({self.dispersity:.3g}): at "
                    f"most {top:.4f}")
        self.x_spawn = self.x_release - ZONE_SPACINGS * self.spacing
        self._layers(n_row)

    @property
    def target_mass_flow(self) -> float:
        """m_dot = h0 W u0 rho_s (rho_s the carried density), kg/s."""
        return self.h0 * (self.y_span[1] - self.y_span[0]) * self.u0 * self.carried_density

    @property
    def mass_flow(self) -> float:
        """Mean mass flow the conveyor delivers while on, kg/s."""
        rows_per_metre = len(self.row_y) / self.spacing
        return self.mean_mass * rows_per_metre * float(self.layer_u @ self.layer_fill)

    def _layers(self, n_row: int) -> None:
        a = self.spacing
        if self.u0 <= 0.0:
            self.layer_z = self.layer_u = self.layer_fill = np.zeros(0)
            return
        # sum_k f_k u_k needed for the target number flux
        need = self.target_mass_flow / self.mean_mass * a / n_row
        layers = need / (self.row_fill * self.u0)
        full = int(math.floor(layers))
        u_b = self.basal_ratio * self.u0 if self.profile == "linear" else self.u0
        u_s = 2.0 * self.u0 - u_b

        def speed(zeta: float) -> float:
            return u_b + (u_s - u_b) * zeta

        u = [speed((k + 0.5) / layers) for k in range(full)]
        fill = [self.row_fill] * full
        top = speed(min(1.0, (full + 0.5 * (layers - full)) / layers))
        rest = (need - self.row_fill * sum(u)) / top if top > 0.0 else 0.0
        if rest > 1e-9:
            u.append(top)
            fill.append(min(rest, 1.0))
        self.layer_u = np.array(u, dtype=np.float64)
        self.layer_fill = np.array(fill, dtype=np.float64)
        self.layer_z = a * (np.arange(len(u)) + 0.5)

    def max_rows_per_step(self, dt: float) -> int:
        """Upper bound on the particles appended in one step of dt s."""
        if not len(self.layer_u):
            return 0
        rows = np.floor(self.layer_u * dt / self.spacing) + 1
        return int(rows.sum()) * len(self.row_y)

    def kernel_params(self, on: bool) -> np.ndarray:
        d_lo = self.diameter * (1.0 - self.dispersity)
        d_hi = self.diameter * (1.0 + self.dispersity)
        return np.array([1.0 if on else 0.0, self.spacing, self.jitter, self.x_spawn, self.v0,
                         d_lo, d_hi, self.density, self.y_span[0], self.y_span[1],
                         self.mean_mass, 1.0 if self.jam_release else 0.0], dtype=np.float64)

    @property
    def depth(self) -> float:
        """Height of the inlet stream, m."""
        return float(len(self.layer_u) * self.spacing)

    @property
    def entry_solid_fraction(self) -> float:
        """Mean solid fraction of the stream's full layers as it enters."""
        lo, hi = self.y_span
        return (self.row_fill * len(self.row_y) * self.mean_mass / self.density
                / (self.spacing**2 * (hi - lo)))
