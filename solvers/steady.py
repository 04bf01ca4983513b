"""Run a solver until its thickness field is steady: the loop of steady-state studies.

Beside :func:`solvers.run.run_to_file` (which writes every frame), this loop keeps
nothing but the last snapshot: every ``check_interval`` simulated seconds it compares h
with the previous check and stops once the relative L1 change
sum|h(t) - h(t - check_interval)| / sum h(t) is below ``steady_tol``, or at t_end.

The state at that check still relaxes (on the paper scene a design objective moves by a
few tenths of the change per check), and which check first passes the test jumps from
one to the next as a design parameter varies, so an objective read there jumps with the
stopping time. With ``window`` > 0 the run goes on for ``window`` s after the steady check
and returns the time mean over that window instead (sampled every ``check_interval``):
the mean of states that are all past the detection, whose remainder from the detection
time decays across the window, so the jump where the detecting check changes is a small
fraction of the per-check change.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .base import Solver
from .observation import Observation

__all__ = ["check_steady_settings", "mean_observation", "run_to_steady"]


def check_steady_settings(check_interval: float, steady_tol: float, window: float = 0.0) -> None:
    """Raise ValueError naming the setting unless check_interval and steady_tol are finite
    numbers > 0 and window a finite number >= 0."""
    for name, value, least in (("check_interval", check_interval, None),
                               ("steady_tol", steady_tol, None), ("window", window, 0.0)):
        ok = isinstance(value, int | float) and math.isfinite(value)
        ok = ok and (value > 0.0 if least is None else value >= least)
        if not ok:
            bound = "> 0" if least is None else ">= 0"
            raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")


def mean_observation(samples: list[Observation]) -> Observation:
    """The time mean of equally spaced snapshots of one grid: h, V_pa (and the DEM's surface
    height and solid fraction) averaged, u and v from the averaged momenta h u, h v (0 where
    the mean h is 0), t and inlet the last's."""
    last = samples[-1]
    if len(samples) == 1:
        return last
    h = np.mean([o.h for o in samples], axis=0)
    wet = h > 0.0
    safe = np.where(wet, h, 1.0)
    u = np.where(wet, np.mean([o.h * o.u for o in samples], axis=0) / safe, 0.0)
    v = np.where(wet, np.mean([o.h * o.v for o in samples], axis=0) / safe, 0.0)
    extra = {name: np.mean([getattr(o, name) for o in samples], axis=0)
             for name in ("surface_height", "solid_fraction") if getattr(last, name) is not None}
    return replace(last, h=h, u=u, v=v, V_pa=float(np.mean([o.V_pa for o in samples])), **extra)


def run_to_steady(solver: Solver, check_interval: float, steady_tol: float,
                  t_end: float | None = None, window: float = 0.0,
                  on_sample: Callable[[Observation], None] | None = None) -> tuple[Observation, bool]:
    """Step ``solver`` from its current state until h is steady or ``t_end`` (s; the scene's),
    then (``window`` > 0) on over ``window`` s, sampled every ``check_interval``.

    ``check_interval`` (s) and ``steady_tol`` (relative L1 change per interval) must be
    finite and > 0, ``window`` (s) finite and >= 0. Returns the observation, the
    :func:`mean_observation` of the window's samples when the run got steady with a window
    (the window ends at t_end at the latest), and whether the run got steady (False: it
    reached t_end first; then the final observation). ``on_sample(obs)`` is called after
    each window sample (e.g. to read the solver's diagnostics there). An empty chute (no
    material) is never steady.
    """
    check_steady_settings(check_interval, steady_tol, window)
    t_end = solver.scene.t_end if t_end is None else float(t_end)
    obs = solver.observe()
    while obs.t < t_end - 1e-9:
        before = obs.h
        obs = solver.step(min(check_interval, t_end - obs.t))
        volume = float(obs.h.sum())
        if volume > 0.0 and float(np.abs(obs.h - before).sum()) < steady_tol * volume:
            break
    else:
        return obs, False
    samples: list[Observation] = []
    t_stop = min(obs.t + window, t_end)
    while obs.t < t_stop - 1e-9:
        obs = solver.step(min(check_interval, t_stop - obs.t))
        samples.append(obs)
        if on_sample is not None:
            on_sample(obs)
    return (mean_observation(samples) if samples else obs), True
