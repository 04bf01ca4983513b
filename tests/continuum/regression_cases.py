"""Short continuum runs covering every scheme, obstacle geometry, grid reduction and law, whose
final states ``tests/data/continuum_states.npz`` records (see ``tests/data/README.md``).

Regenerate (only on purpose, from the commit whose results become the reference):

    PYTHONPATH=$PWD python tests/continuum/regression_cases.py tests/data/continuum_states.npz
"""

from __future__ import annotations

import sys

import numpy as np

from solvers import Chute, MuIbFriction, Obstacle, Scene, make_solver
from solvers.scene import SavageHutterPressure

CHUTE = {"x_min": 0.15, "x_max": 0.25, "y_min": 0.0, "y_max": 0.04}
MU_IB = {"mu1": 0.3939, "mu2": 0.25, "I_b1": 0.05, "I_b2": 0.4}
EARTH = SavageHutterPressure(internal_deg=26.0)


def _scene(center: tuple[float, float] | None, mu_ib: bool = False, earth: bool = False,
           lateral: str = "wall") -> Scene:
    scene = Scene(chute=Chute(**CHUTE, lateral=lateral),
                  obstacles=[] if center is None else [Obstacle(center=center, diameter=0.012)],
                  t_end=0.2, obs_dx=0.004)
    law = scene.friction
    if mu_ib:
        law = MuIbFriction(**MU_IB)
    if earth:
        law = law.model_copy(update={"earth_pressure": EARTH})
        law = type(law).model_validate(law.model_dump())
    return scene.model_copy(update={"friction": law})


HALF, FULL = (0.2, 0.02), (0.2003, 0.0191)
"""A cylinder on the chute's mirror line (half domain) and one off it (full grid)."""
KP = {"scheme": "kp-rk2", "dx": 2e-3}
MH = {"scheme": "muscl-hancock", "dx": 2e-3}
CASES = {
    # name: (scene, config, expected grid mode)
    "kp_1d": (_scene(None), KP, "1d"),
    "mh_1d_muib": (_scene(None, mu_ib=True), MH, "1d"),
    "kp_half_staircase": (_scene(HALF), KP, "half"),
    "mh_half_staircase": (_scene(HALF), {**MH, "obstacles": "staircase"}, "half"),
    "mh_half_cut": (_scene(HALF), {**MH, "obstacles": "cut-cell"}, "half"),
    "kp_full_staircase_earth": (_scene(FULL, earth=True), KP, "full"),
    "mh_full_cut_earth_muib": (_scene(FULL, mu_ib=True, earth=True), MH, "full"),
    "mh_full_cut_periodic_fidelity_full": (_scene(FULL, lateral="periodic"),
                                           {**MH, "fidelity": "full"}, "full"),
    "kp_full_open_fidelity_full": (_scene(FULL, lateral="open"), {**KP, "fidelity": "full"}, "full"),
}
DURATIONS = (0.08, 0.03)
"""Seconds run with the inlet on, then with it off (the closed gate)."""


def run(name: str) -> np.ndarray:
    """Case ``name``'s state (h, m, n) on the padded compute grid after :data:`DURATIONS`."""
    scene, config, mode = CASES[name]
    solver = make_solver("continuum", scene, config)
    if solver.grid.mode != mode:
        raise AssertionError(f"case {name}: grid mode {solver.grid.mode!r}, expected {mode!r}")
    solver.step(DURATIONS[0], inlet=True)
    solver.step(DURATIONS[1], inlet=False)
    return np.array(solver._ws.U)


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **{name: run(name) for name in CASES})
