"""The continuum kernels' scalar parameters, by name.

A time step receives two small arrays, one of floats and one of integers; the
constants below name their slots (as the DEM kernels name theirs), and
:func:`pack_floats` / :func:`pack_ints` fill them from keywords, refusing a missing or
unknown name, so no caller counts positions.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FLOAT_NAMES", "INT_NAMES", "pack_floats", "pack_ints"]

# float parameters
THETA = 0        # generalised-minmod parameter of the slope limiter
G_N = 1          # g cos(zeta), m/s^2
G_X = 2          # g sin(zeta), m/s^2
H_DRY = 3        # dry threshold, m
CFL = 4          # Courant number on the sum of the directional rates
DX = 5           # grid spacing along x, m
DY = 6           # grid spacing along y, m
H_IN = 7         # inlet thickness, m
M_IN = 8         # inlet momentum h0 u0, m^2/s
N_IN = 9         # inlet momentum h0 v0, m^2/s
UNIFORM_TOL = 10  # relative tolerance of the uniform-row block
K_ACT = 11       # Savage-Hutter active K_x (earth pressure on)
K_PASS = 12      # Savage-Hutter passive K_x
TAN2_DELTA = 13  # tan^2 of the basal angle in K_y
K_RAMP = 14      # compressive strain rate over which K goes from active to passive
N_FLOATS = 15

# integer parameters
SOUTH = 0        # ghost rule of the y_min border (MIRROR, COPY, WRAP)
NORTH = 1        # ghost rule of the y_max border
USE_Y = 2        # 1: 2D (y-fluxes computed), 0: one row
SKIP_DRY = 3     # 1: cells far from material are skipped
REACH = 4        # cells a disturbance travels in one time step
WRAP = 5         # 1: periodic in y on the computed grid
LAW = 6          # friction law code (COULOMB, MU_IB, POULIQUEN)
REP = 7          # representative row of the uniform block, -1 for none
SCHEME = 8       # KP_RK2 or MUSCL_HANCOCK
CUT = 9          # 1: cut-cell obstacles (apertures, fluid fractions, merged small cells)
EARTH = 10       # 1: Savage-Hutter earth pressure (K per cell), 0: hydrostatic (K = 1)
N_INTS = 11

FLOAT_NAMES = ("theta", "g_n", "g_x", "h_dry", "cfl", "dx", "dy", "h_in", "m_in", "n_in",
               "uniform_tol", "k_act", "k_pass", "tan2_delta", "k_ramp")
INT_NAMES = ("south", "north", "use_y", "skip_dry", "reach", "wrap", "law", "rep", "scheme", "cut",
             "earth")


def _pack(names: tuple[str, ...], values: dict, dtype) -> np.ndarray:
    missing = set(names) - set(values)
    unknown = set(values) - set(names)
    if missing or unknown:
        raise ValueError(f"kernel parameters: missing {sorted(missing)}, unknown {sorted(unknown)}")
    return np.array([values[name] for name in names], dtype=dtype)


def pack_floats(**values: float) -> np.ndarray:
    """The float parameter array, slots named by :data:`FLOAT_NAMES` (same order as the constants)."""
    return _pack(FLOAT_NAMES, values, np.float64)


def pack_ints(**values: int) -> np.ndarray:
    """The integer parameter array, slots named by :data:`INT_NAMES`."""
    return _pack(INT_NAMES, values, np.int64)
