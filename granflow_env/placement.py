"""``granflow/ObstaclePlacement-v0``: where to put obstacles, as a one-step episode.

The action places ``n_obstacles`` cylinders: a float32 ``Box`` of
``[x_1, y_1, x_2, y_2, ...]`` (m) inside the admissible ``region = (x_lo, x_hi, y_lo,
y_hi)``, or ``[x_1, y_1, d_1, ...]`` with diameters (m) in ``diameter_range`` when it is
given (otherwise every obstacle has ``diameter``). The step replaces the scene's
obstacles with that placement, runs the scene (its inlet schedule included) from an
empty chute until the thickness field is steady or t_end, and returns the objective of
the final state. Every episode is that one step (``terminated``), a contextual bandit:
black-box optimisers call ``reset(); step(x)`` per candidate, RL agents learn as usual.

Admissible actions: an action outside the Box is **clipped** onto it (``info["clipped"]``
says so, ``info["placement"]`` gives the obstacles actually run); a placement whose
obstacles touch or overlap is **rejected** with a ``ValueError`` from the Scene schema;
a non-finite action is rejected too.

Steady state: every ``check_interval`` s (default 0.05) the relative L1 change of h,
sum|h(t) - h(t - check_interval)| / sum h(t), is compared with ``steady_tol`` (default
0.01); ``info["steady"]`` says whether the run ended steady or at t_end.

A run the solver cannot finish (:class:`~solvers.SolverDivergedError`) ends with reward
``failure_reward`` (default -inf, the worst design) and ``info["termination"]``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pydantic import BaseModel

from solvers import Observation, Scene, Solver, SolverDivergedError, make_solver

from .overrides import override_scene
from .rewards import PLACEMENT_REWARDS, RewardFn, StepOutcome, resolve_reward
from .solver_env import SolverEnv

__all__ = ["ObstaclePlacementEnv", "default_region", "run_to_steady"]

DEFAULT_DIAMETER = 0.028
"""Obstacle diameter, m, when neither the keyword nor the scene gives one (the paper's)."""


def default_region(scene: Scene, diameter: float) -> tuple[float, float, float, float]:
    """From 15 % to 60 % of the chute length, one diameter clear of the side edges, m."""
    c = scene.chute
    return (c.x_min + 0.15 * c.length, c.x_min + 0.60 * c.length,
            c.y_min + diameter, c.y_max - diameter)


def run_to_steady(solver: Solver, check_interval: float,
                  steady_tol: float) -> tuple[Observation, bool]:
    """Step ``solver`` until h changes by less than ``steady_tol`` (relative L1) per interval.

    Returns the final observation and whether it is steady (False: reached t_end).
    """
    t_end = solver.scene.t_end
    obs = solver.observe()
    while obs.t < t_end - 1e-9:
        before = obs.h
        obs = solver.step(min(check_interval, t_end - obs.t))
        volume = float(obs.h.sum())
        if volume > 0.0 and float(np.abs(obs.h - before).sum()) < steady_tol * volume:
            return obs, True
    return obs, False


class ObstaclePlacementEnv(SolverEnv):
    """Obstacle-placement design as a one-step episode (see the module docstring).

    Reward: ``reward`` names one of :data:`~granflow_env.rewards.PLACEMENT_REWARDS`
    (default "protect_zone", whose ``zone`` goes in ``reward_kwargs``) or is a callable
    ``fn(outcome) -> float``. Info after the step: ``t``, ``inlet``, ``diagnostics``,
    ``clipped_cells``, ``placement`` (list of (x, y, diameter), m), ``clipped``,
    ``steady`` and, with ``report_timing``, ``wall_time`` (s). Other keywords:
    :class:`SolverEnv`.

    ``last_outcome`` keeps the :class:`~granflow_env.rewards.StepOutcome` of the last
    finished run, so other objectives of the same run can be evaluated without rerunning.
    """

    def __init__(self, scene: Scene | str | Path = "paper-2022", solver: str = "continuum",
                 config: BaseModel | Mapping | None = None, n_obstacles: int = 1,
                 region: tuple[float, float, float, float] | None = None,
                 diameter: float | None = None,
                 diameter_range: tuple[float, float] | None = None,
                 reward: str | RewardFn = "protect_zone",
                 reward_kwargs: Mapping[str, Any] | None = None,
                 steady_tol: float = 0.01, check_interval: float = 0.05,
                 failure_reward: float = -math.inf,
                 obs_shape: tuple[int, int] | None = None, h_max: float | None = None,
                 speed_max: float | None = None, report_timing: bool = True,
                 render_mode: str | None = None):
        self._reward = resolve_reward(reward, PLACEMENT_REWARDS, reward_kwargs)
        super().__init__(scene=scene, solver=solver, config=config, obs_shape=obs_shape,
                         h_max=h_max, speed_max=speed_max, report_timing=report_timing,
                         render_mode=render_mode)
        if not (isinstance(n_obstacles, int) and n_obstacles >= 1):
            raise ValueError(f"n_obstacles must be an integer >= 1, got {n_obstacles!r}")
        for name, value in (("steady_tol", steady_tol), ("check_interval", check_interval)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        base = self.base_scene
        if diameter is None:
            diameter = base.obstacles[0].diameter if base.obstacles else DEFAULT_DIAMETER
        self.n_obstacles = n_obstacles
        self.diameter = float(diameter)
        self.diameter_range = None if diameter_range is None else tuple(map(float, diameter_range))
        self.region = tuple(map(float, region or default_region(base, self.diameter)))
        self._check_region()
        self.steady_tol = float(steady_tol)
        self.check_interval = float(check_interval)
        self.failure_reward = float(failure_reward)
        per_low, per_high = [self.region[0], self.region[2]], [self.region[1], self.region[3]]
        if self.diameter_range is not None:
            per_low.append(self.diameter_range[0])
            per_high.append(self.diameter_range[1])
        self.action_space = spaces.Box(np.array(per_low * n_obstacles, dtype=np.float32),
                                       np.array(per_high * n_obstacles, dtype=np.float32),
                                       dtype=np.float32)
        self._seed = 0
        self._ended = True
        self.last_outcome: StepOutcome | None = None

    def _check_region(self) -> None:
        c = self.base_scene.chute
        x_lo, x_hi, y_lo, y_hi = self.region
        if not (c.x_min <= x_lo < x_hi <= c.x_max and c.y_min <= y_lo < y_hi <= c.y_max):
            raise ValueError(
                f"region {self.region} must be (x_lo, x_hi, y_lo, y_hi) with {c.x_min} <= "
                f"x_lo < x_hi <= {c.x_max} and {c.y_min} <= y_lo < y_hi <= {c.y_max} (m)"
            )
        if self.diameter_range is not None:
            d_lo, d_hi = self.diameter_range
            if not 0.0 < d_lo <= d_hi:
                raise ValueError(f"diameter_range {self.diameter_range} must be (d_lo, d_hi) "
                                 "with 0 < d_lo <= d_hi (m)")

    def placement(self, action) -> tuple[list[tuple[float, float, float]], bool]:
        """The obstacles (x, y, diameter) an action places, and whether it was clipped."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.isfinite(a).all():
            raise ValueError(f"action must be a finite array of shape {self.action_space.shape} "
                             f"(m), got {action!r}")
        low = self.action_space.low.astype(np.float64)
        high = self.action_space.high.astype(np.float64)
        inside = np.clip(a, low, high)
        per = inside.reshape(self.n_obstacles, -1)
        obstacles = [(float(p[0]), float(p[1]), float(p[2]) if per.shape[1] == 3 else self.diameter)
                     for p in per]
        return obstacles, not np.array_equal(inside, a)

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        """Empty chute at t = 0 of the base scene (``options`` override its fields)."""
        self._seed = self._start_episode(seed, options)
        self._ended = False
        observation, clipped = self._adapter(self._obs)
        return observation, self._info(self._obs, self._diagnostics, clipped)

    def step(self, action):
        if self._ended:
            raise RuntimeError("each placement is one episode: call reset() before the next step")
        obstacles, was_clipped = self.placement(action)
        start = time.perf_counter()
        scene = override_scene(self.scene, {"obstacles": [
            {"center": [x, y], "diameter": d} for x, y, d in obstacles]}, source="the placement")
        self._ended = True
        previous_obs, previous_diagnostics = self._obs, self._diagnostics
        extra: dict[str, Any] = {"placement": obstacles, "clipped": was_clipped}
        try:
            self._solver = make_solver(self.solver_kind, scene, self.config)
            self._solver.reset(seed=self._seed)
            obs, extra["steady"] = run_to_steady(self._solver, self.check_interval, self.steady_tol)
            diagnostics = self._solver.diagnostics()
            observation, clipped = self._adapter(obs)
        except SolverDivergedError as err:
            observation, clipped = self._adapter(previous_obs)
            info = self._info(previous_obs, previous_diagnostics, clipped) | extra
            info["termination"] = str(err)
            return observation, self.failure_reward, True, False, info
        self._obs, self._diagnostics = obs, diagnostics
        self.last_outcome = StepOutcome(obs, diagnostics, previous_obs, previous_diagnostics, scene)
        reward = float(self._reward(self.last_outcome))
        info = self._info(obs, diagnostics, clipped, {"wall_time": time.perf_counter() - start})
        return observation, reward, True, False, info | extra
