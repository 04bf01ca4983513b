"""Run a solver until its thickness field is steady: the loop of steady-state studies.

Beside :func:`solvers.run.run_to_file` (which writes every frame), this loop keeps
nothing but the last snapshot: every ``check_interval`` simulated seconds it compares h
with the previous check and stops once the relative L1 change
sum|h(t) - h(t - check_interval)| / sum h(t) is below ``steady_tol``, or at t_end.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Solver
from .observation import Observation

__all__ = ["check_steady_settings", "run_to_steady"]


def check_steady_settings(check_interval: float, steady_tol: float) -> None:
    """Raise ValueError naming the setting unless both are finite numbers > 0."""
    for name, value in (("check_interval", check_interval), ("steady_tol", steady_tol)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def run_to_steady(solver: Solver, check_interval: float, steady_tol: float,
                  t_end: float | None = None) -> tuple[Observation, bool]:
    """Step ``solver`` from its current state until h is steady or ``t_end`` (s; the scene's).

    ``check_interval`` (s) and ``steady_tol`` (relative L1 change per interval) must be
    finite and > 0. Returns the final observation and whether it is steady (False: the
    run reached t_end first). An empty chute (no material) is never steady.
    """
    check_steady_settings(check_interval, steady_tol)
    t_end = solver.scene.t_end if t_end is None else float(t_end)
    obs = solver.observe()
    while obs.t < t_end - 1e-9:
        before = obs.h
        obs = solver.step(min(check_interval, t_end - obs.t))
        volume = float(obs.h.sum())
        if volume > 0.0 and float(np.abs(obs.h - before).sum()) < steady_tol * volume:
            return obs, True
    return obs, False
