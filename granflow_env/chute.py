"""``granflow/Chute-v1`` (and ``-v0``): inlet control of a granular chute flow.

Each step advances ``control_dt`` simulated seconds (default 0.01 s) with the inlet on
(action 1) or off (action 0), so a policy produces run-up, steady state and run-out.
The agent *is* the inlet schedule: the env clears the scene's ``inlet_schedule`` (a
preset's "inlet off at 1.0 s" does not apply) and ``reset(options=...)`` may not set one.

Episode length: an episode covers the episode scene's ``t_end`` in
``episode_steps(t_end, control_dt) = ceil(t_end / control_dt)`` steps (the last one
shortened to end exactly at t_end), after which the env reports ``truncated``;
``env.unwrapped.max_steps`` is the current episode's length. Chute-v1 registers
``max_episode_steps`` = that count for its default scene and control_dt (paper-2022 at
0.01 s: 130), so ``TimeAwareObservation`` works out of the box; for another scene or
control_dt pass ``max_episode_steps=episode_steps(t_end, control_dt)`` to ``gym.make``
(Gymnasium's ``TimeLimit`` is outside the env, which cannot see it: a longer episode is
cut at 130 steps; the native vector env checks and raises). Chute-v0 registers none (its
only truncation is t_end's).

Termination happens only when the solver reports an invalid state
(:class:`~solvers.SolverDivergedError`): that step returns the last valid observation,
reward 0 and ``info["termination"]`` with the solver's message (time and place).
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

from solvers import Scene, SolverDivergedError

from .overrides import SceneOverrideError
from .randomization import SceneRandomization
from .rewards import CHUTE_REWARDS, RewardFn, StepOutcome, resolve_reward
from .solver_env import SolverEnv

__all__ = ["ChuteEnv", "episode_steps"]


def episode_steps(t_end: float, control_dt: float) -> int:
    """Number of env steps covering ``t_end`` s in steps of ``control_dt`` s."""
    return max(1, math.ceil(t_end / control_dt - 1e-9))


class ChuteEnv(SolverEnv[np.int64]):
    """Inlet control: ``Discrete(2)`` actions (0 inlet off, 1 inlet on) every ``control_dt`` s.

    Observation: see :mod:`granflow_env.observations`. Reward: ``reward`` names one of
    :data:`~granflow_env.rewards.CHUTE_REWARDS` (default "mass_delivered", kg per step) or
    is a callable ``fn(outcome) -> float``; ``reward_kwargs`` are bound to it. Info: ``t``
    (s), ``inlet``, ``diagnostics`` (the finite ones), ``clipped_cells`` and, with
    ``report_timing``, ``wall_time`` (the whole step) and ``solver_wall_time`` (inside the
    solver's step and diagnostics), s. Other keywords: :class:`SolverEnv`.
    """

    def __init__(self, scene: Scene | str | Path = "paper-2022", solver: str = "continuum",
                 config: BaseModel | Mapping | None = None, control_dt: float = 0.01,
                 reward: str | RewardFn = "mass_delivered",
                 reward_kwargs: Mapping[str, Any] | None = None,
                 obs_shape: tuple[int, int] | None = None, h_max: float | None = None,
                 speed_max: float | None = None,
                 randomize: SceneRandomization | Mapping | None = None,
                 report_timing: bool = False, render_mode: str | None = None):
        if not (isinstance(control_dt, int | float) and math.isfinite(control_dt)
                and control_dt > 0):
            raise ValueError(f"control_dt must be a finite number of seconds > 0, "
                             f"got {control_dt!r}")
        self.control_dt = float(control_dt)
        self._reward = resolve_reward(reward, CHUTE_REWARDS, reward_kwargs)
        self.builtin_reward = isinstance(reward, str)
        """Whether the reward is one of CHUTE_REWARDS (then it also takes a StepOutcomes batch)."""
        super().__init__(scene=scene, solver=solver, config=config, obs_shape=obs_shape,
                         h_max=h_max, speed_max=speed_max, randomize=randomize,
                         report_timing=report_timing, render_mode=render_mode)
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.control_dt}
        self.action_space = spaces.Discrete(2)
        self._max_steps = episode_steps(self.scene.t_end, self.control_dt)
        self._steps = 0
        self._ended = True

    def _episode_scene(self, scene: Scene) -> Scene:
        return scene.model_copy(update={"inlet_schedule": []})

    @property
    def max_steps(self) -> int:
        """Steps in the current episode: ``episode_steps(scene.t_end, control_dt)``."""
        return self._max_steps

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None):
        """Empty chute at t = 0; ``options`` override scene fields for this episode."""
        if options and options.get("inlet_schedule"):
            raise SceneOverrideError("Chute: the action is the inlet schedule, so options must "
                                     "not set inlet_schedule")
        self._start_episode(seed, options)
        self._max_steps = episode_steps(self.scene.t_end, self.control_dt)
        self._steps = 0
        self._ended = False
        observation, clipped = self._adapter(self._obs)
        return observation, self._info(self._obs, self._diagnostics, clipped)

    def _check_episode_limit(self, limit: int | None) -> None:
        """Raise ValueError when a ``max_episode_steps`` limit would cut this episode short."""
        if limit is not None and limit < self.max_steps:
            raise ValueError(
                f"this episode takes {self.max_steps} steps (t_end {self.scene.t_end:g} s, "
                f"control_dt {self.control_dt:g} s) but max_episode_steps is {limit}, which "
                f"would cut it: pass max_episode_steps={self.max_steps} to gym.make")

    def step(self, action):
        duration, inlet = self._begin_step(action)
        return self._end_step(lambda: self._solver.step(duration, inlet=inlet))

    def _begin_step(self, action) -> tuple[float, bool]:
        """Check the action and count the step: (duration to advance, s; inlet on)."""
        self._check_open()
        self._check_action(action)
        return self._count_step(bool(action))

    def _check_action(self, action) -> None:
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 (inlet off) or 1 (inlet on), got {action!r}")

    def _count_step(self, inlet: bool) -> tuple[float, bool]:
        """Count a step of a checked action: (duration to advance, s; ``inlet``)."""
        if self._ended:
            raise RuntimeError("the episode has ended (terminated or at t_end): call reset()")
        self._steps += 1
        t_target = min(self.scene.t_end, self._steps * self.control_dt)
        return t_target - self._solver.t, inlet

    def _end_step(self, advance, diagnose=None):
        """The step's result once ``advance()`` has moved the solver (returning its
        observation, or raising :class:`~solvers.SolverDivergedError`); ``diagnose()``
        gives the solver's diagnostics (default: ``solver.diagnostics``)."""
        previous_obs, previous_diagnostics = self._obs, self._diagnostics
        start = time.perf_counter()
        try:
            obs = advance()
            diagnostics = (diagnose or self._solver.diagnostics)()
            solver_wall_time = time.perf_counter() - start
            observation, clipped = self._adapter(obs)
        except SolverDivergedError as err:
            self._ended = True
            observation, clipped = self._adapter(previous_obs)
            info = self._info(previous_obs, previous_diagnostics, clipped)
            info["termination"] = str(err)
            return observation, 0.0, True, False, info
        truncated = self._record_step(obs, diagnostics)
        reward = float(self._reward(StepOutcome(obs, diagnostics, previous_obs,
                                                previous_diagnostics, self.scene)))
        timing = {"wall_time": time.perf_counter() - start, "solver_wall_time": solver_wall_time}
        return observation, reward, False, truncated, self._info(obs, diagnostics, clipped, timing)

    def _record_step(self, obs, diagnostics: dict[str, float]) -> bool:
        """Keep a step's solver observation and diagnostics; whether it reached t_end
        (truncated: the episode has ended)."""
        self._keep(obs, diagnostics)
        return self._step_ends()

    def _step_ends(self) -> bool:
        """Whether the step just recorded reached t_end (then the episode has ended)."""
        self._ended = self._steps >= self.max_steps
        return self._ended
