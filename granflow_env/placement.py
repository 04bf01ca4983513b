"""``granflow/ObstaclePlacement-v0``: where to put obstacles, as a one-step episode.

The action places ``n_obstacles`` cylinders: ``[x_1, y_1, x_2, y_2, ...]`` inside the
admissible ``region = (x_lo, x_hi, y_lo, y_hi)`` (m), or ``[x_1, y_1, d_1, ...]`` with
diameters in ``diameter_range`` (m) when it is given (otherwise every obstacle has
``diameter``). The action space is a float32 ``Box`` in metres, or with
``normalized_actions=True`` the ``Box(-1, 1)`` that RL libraries expect, mapped
affinely onto the region (-1: x_lo, y_lo, d_lo; +1: x_hi, y_hi, d_hi). The step
replaces the scene's obstacles with that placement, runs the scene (its inlet schedule
included) from an empty chute until the thickness field is steady or t_end
(:func:`solvers.steady.run_to_steady`), and returns the objective of the final state.
Every episode is that one step (``terminated``), a contextual bandit: black-box
optimisers call ``reset(); step(x)`` per candidate, RL agents learn as usual.

Admissible actions: an action outside the Box is **clipped** onto it
(``info["clipped"]`` says so, ``info["placement"]`` gives the obstacles actually run);
the region's bounds themselves, in float64 or rounded to the Box's float32, are inside.
A non-finite action or one of the wrong shape raises ``ValueError``.

Designs that cannot run end the episode with ``reward = failure_reward`` (finite),
``terminated`` and ``info["failure"]`` with the reason in ``info["termination"]``:

* ``"infeasible"``: the obstacles touch or overlap (the Scene schema's message);
* ``"diverged"``: the solver could not finish the run
  (:class:`~solvers.SolverDivergedError`, naming time and place).

``failure_reward`` defaults to the worst value of the named reward on the scene
(:data:`~granflow_env.rewards.PLACEMENT_WORST`); a callable reward needs it given.

Default continuum config: the solver's own, whose obstacles are cut cells (with the
default muscl-hancock scheme): the reward moves smoothly with the obstacles' positions
(the staircase of whole cells ripples with the cell size) and slip walls at an angle to
the grid converge to the exact solutions (docs/speed-accuracy.md, obstacle representation).

Default DEM config: ``particle_scale = 8`` (parcels of 8 particle diameters). A design
study runs the scene once per candidate, and at the DEM's own default (4) a paper-2022
candidate costs about 16 times more (the cost goes as particle_scale^-4): about 2 CPU
minutes instead of 7 CPU seconds here. Pass ``config={}`` for the DEM's own defaults.
The DEM's parcel noise keeps its h from settling to ``steady_tol``, so its runs go to
t_end.

Steady state: every ``check_interval`` s (default 0.05) the relative L1 change of h,
sum|h(t) - h(t - check_interval)| / sum h(t), is compared with ``steady_tol`` (default
0.01); ``info["steady"]`` says whether the run got steady or ended at t_end. The reward is
then read from the time mean over the next ``steady_window`` s (default 0.1, sampled every
``check_interval``; :func:`solvers.steady.run_to_steady`): the observation averaged, the
diagnostics the mean of the samples'. Read at the detecting check itself (``steady_window =
0``) the reward jumps where that check moves from one to the next along a line of
placements: on the paper scene at dx = 2 mm the protect-zone reward is still 2.2 % from
its steady value at the detecting check, 0.6 % one check later and 0.13 % two checks later.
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

from solvers import Scene, SolverDivergedError, make_solver
from solvers.geometry import require_cylinders
from solvers.steady import check_steady_settings, run_to_steady

from .overrides import SceneOverrideError, override_scene
from .randomization import SceneRandomization
from .rewards import PLACEMENT_REWARDS, PLACEMENT_WORST, RewardFn, StepOutcome, resolve_reward
from .solver_env import SolverEnv

__all__ = ["ObstaclePlacementEnv", "default_region"]

DEFAULT_DIAMETER = 0.028
"""Obstacle diameter, m, when neither the keyword nor the scene gives one (the paper's)."""
DEM_PARTICLE_SCALE = 8.0
"""The env's default DEM parcel size, in particle diameters (a screening model)."""


def _mean_diagnostics(samples: list[dict[str, float]]) -> dict[str, float]:
    """Per diagnostic, its mean over the samples that define it (NaN where none does)."""
    out = {}
    for key in samples[-1]:
        values = np.array([s.get(key, math.nan) for s in samples], dtype=float)
        out[key] = float(np.mean(values[np.isfinite(values)])) if np.isfinite(values).any() else math.nan
    return out


def default_region(scene: Scene, diameter: float) -> tuple[float, float, float, float]:
    """From 15 % to 60 % of the chute length, one diameter clear of the side edges, m."""
    c = scene.chute
    return (c.x_min + 0.15 * c.length, c.x_min + 0.60 * c.length,
            c.y_min + diameter, c.y_max - diameter)


class ObstaclePlacementEnv(SolverEnv[np.ndarray]):
    """Obstacle-placement design as a one-step episode (see the module docstring).

    Reward: ``reward`` names one of :data:`~granflow_env.rewards.PLACEMENT_REWARDS`
    (default "protect_zone", whose ``zone`` goes in ``reward_kwargs``) or is a callable
    ``fn(outcome) -> float``. Info after the step: ``t``, ``inlet``, ``diagnostics``,
    ``clipped_cells``, ``placement`` (list of (x, y, diameter), m), ``clipped``,
    ``steady`` (runs that finished), ``failure`` and ``termination`` (designs that
    could not run) and, with ``report_timing``, ``wall_time`` (s). Other keywords:
    :class:`SolverEnv`.

    ``last_outcome`` keeps the :class:`~granflow_env.rewards.StepOutcome` of the last
    finished run, so other objectives of the same run can be evaluated without rerunning.
    """

    default_configs = {"dem": {"particle_scale": DEM_PARTICLE_SCALE}}

    def __init__(self, scene: Scene | str | Path = "paper-2022", solver: str = "continuum",
                 config: BaseModel | Mapping | None = None, n_obstacles: int = 1,
                 region: tuple[float, float, float, float] | None = None,
                 diameter: float | None = None,
                 diameter_range: tuple[float, float] | None = None,
                 normalized_actions: bool = False,
                 reward: str | RewardFn = "protect_zone",
                 reward_kwargs: Mapping[str, Any] | None = None,
                 steady_tol: float = 0.01, check_interval: float = 0.05,
                 steady_window: float = 0.1, failure_reward: float | None = None,
                 obs_shape: tuple[int, int] | None = None, h_max: float | None = None,
                 speed_max: float | None = None,
                 randomize: SceneRandomization | Mapping | None = None,
                 report_timing: bool = False, render_mode: str | None = None):
        self._reward = resolve_reward(reward, PLACEMENT_REWARDS, reward_kwargs)
        super().__init__(scene=scene, solver=solver, config=config, obs_shape=obs_shape,
                         h_max=h_max, speed_max=speed_max, randomize=randomize,
                         report_timing=report_timing, render_mode=render_mode)
        if not (isinstance(n_obstacles, int) and n_obstacles >= 1):
            raise ValueError(f"n_obstacles must be an integer >= 1, got {n_obstacles!r}")
        check_steady_settings(check_interval, steady_tol, steady_window)
        base = self.base_scene
        require_cylinders(base, "granflow/ObstaclePlacement-v0 (it places cylinders)")
        if failure_reward is None:
            if not isinstance(reward, str):
                raise ValueError("failure_reward must be given with a callable reward: the "
                                 "(finite) score of a design that cannot run")
            failure_reward = PLACEMENT_WORST[reward](self.extreme_scene)
        if not math.isfinite(failure_reward):
            raise ValueError(f"failure_reward must be a finite number, got {failure_reward!r}")
        if diameter is None:
            diameter = base.obstacles[0].diameter if base.obstacles else DEFAULT_DIAMETER
        self.n_obstacles = n_obstacles
        self.diameter = float(diameter)
        self.diameter_range = None if diameter_range is None else tuple(map(float, diameter_range))
        self.region = tuple(map(float, region or default_region(base, self.diameter)))
        self._check_region()
        self.steady_tol = float(steady_tol)
        self.check_interval = float(check_interval)
        self.steady_window = float(steady_window)
        self.failure_reward = float(failure_reward)
        self.normalized_actions = bool(normalized_actions)
        per_low, per_high = [self.region[0], self.region[2]], [self.region[1], self.region[3]]
        if self.diameter_range is not None:
            per_low.append(self.diameter_range[0])
            per_high.append(self.diameter_range[1])
        self._low = np.array(per_low * n_obstacles, dtype=np.float64)
        self._high = np.array(per_high * n_obstacles, dtype=np.float64)
        if self.normalized_actions:
            self.action_space = spaces.Box(-1.0, 1.0, shape=self._low.shape, dtype=np.float32)
        else:
            self.action_space = spaces.Box(self._low.astype(np.float32),
                                           self._high.astype(np.float32), dtype=np.float32)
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
        """The obstacles (x, y, diameter), m, an action places, and whether it was clipped.

        An action within float32 rounding of the Box's bounds is on the bound, not clipped.
        """
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.isfinite(a).all():
            unit = "in [-1, 1]" if self.normalized_actions else "(m)"
            raise ValueError(f"action must be a finite array of shape {self.action_space.shape} "
                             f"{unit}, got {action!r}")
        space_low = self.action_space.low.astype(np.float64)
        space_high = self.action_space.high.astype(np.float64)
        exact_low, exact_high = ((-1.0, 1.0) if self.normalized_actions
                                 else (self._low, self._high))
        inside = np.clip(a, np.minimum(space_low, exact_low), np.maximum(space_high, exact_high))
        clipped = not np.array_equal(inside, a)
        inside = np.clip(inside, exact_low, exact_high)
        if self.normalized_actions:
            inside = self._low + 0.5 * (inside + 1.0) * (self._high - self._low)
        per = inside.reshape(self.n_obstacles, -1)
        obstacles = [(float(p[0]), float(p[1]), float(p[2]) if per.shape[1] == 3 else self.diameter)
                     for p in per]
        return obstacles, clipped

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        """Empty chute at t = 0 of the base scene (``options`` override its fields)."""
        self._seed = self._start_episode(seed, options)
        self._ended = False
        observation, clipped = self._adapter(self._obs)
        return observation, self._info(self._obs, self._diagnostics, clipped)

    def _failed(self, failure: str, err: Exception, extra: dict[str, Any]):
        """The step result of a design that cannot run: failure_reward, the reason in info."""
        observation, clipped = self._adapter(self._obs)
        info = self._info(self._obs, self._diagnostics, clipped) | extra
        info.update(failure=failure, termination=str(err))
        return observation, self.failure_reward, True, False, info

    def step(self, action):
        if self._ended:
            raise RuntimeError("each placement is one episode: call reset() before the next step")
        obstacles, was_clipped = self.placement(action)
        self._ended = True
        start = time.perf_counter()
        extra: dict[str, Any] = {"placement": obstacles, "clipped": was_clipped}
        try:
            scene = override_scene(self.scene, {"obstacles": [
                {"center": [x, y], "diameter": d} for x, y, d in obstacles]},
                source="the placement")
        except SceneOverrideError as err:
            return self._failed("infeasible", err, extra)
        previous_obs, previous_diagnostics = self._obs, self._diagnostics
        try:
            self._solver = make_solver(self.solver_kind, scene, self.config)
            self._solver.reset(seed=self._seed)
            window: list[dict[str, float]] = []
            obs, extra["steady"] = run_to_steady(
                self._solver, self.check_interval, self.steady_tol, window=self.steady_window,
                on_sample=lambda _: window.append(self._solver.diagnostics()))
            diagnostics = _mean_diagnostics(window) if window else self._solver.diagnostics()
            observation, clipped = self._adapter(obs)
        except SolverDivergedError as err:
            return self._failed("diverged", err, extra)
        self._obs, self._diagnostics = obs, diagnostics
        self.last_outcome = StepOutcome(obs, diagnostics, previous_obs, previous_diagnostics, scene)
        reward = float(self._reward(self.last_outcome))
        info = self._info(obs, diagnostics, clipped, {"wall_time": time.perf_counter() - start})
        return observation, reward, True, False, info | extra
