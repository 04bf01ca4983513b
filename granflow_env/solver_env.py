"""What both granflow envs share: a solver built from a scene and a config, the observation
space, per-episode scene overrides, seeding, step info and rendering.

The envs hold no physics: every number comes from a solver made by
:func:`solvers.make_solver`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from pydantic import BaseModel

from solvers import SOLVER_KINDS, Observation, Scene, Solver, load_scene, make_solver

from .observations import ObservationAdapter, speed_bound, thickness_bound
from .overrides import SceneOverrideError, override_scene
from .render import render_thickness_map

__all__ = ["SolverEnv"]

RENDER_THICKNESS_SCALE = 4.0
"""Top of the render colour scale in units of the inlet thickness h0."""


class SolverEnv(gym.Env):
    """Base of the granflow envs (not registered itself).

    Keywords common to both envs:

    * ``scene``: a :class:`~solvers.Scene`, a preset name or a scene file;
    * ``solver``: "continuum" or "dem"; ``config``: that solver's config model or a
      mapping of its fields (None: defaults);
    * ``obs_shape``: (ny, nx) to block-average the observation grid onto (None: the
      scene's grid); ``h_max`` (m) and ``speed_max`` (m/s): observation bounds (None: the
      physical estimates of :mod:`granflow_env.observations` for the scene given here;
      raise them when ``reset(options=...)`` makes the flow thicker or faster);
    * ``report_timing``: put the step's wall times (s) in ``info``; they differ from run
      to run, so Gymnasium's determinism checks need it off;
    * ``render_mode``: None or "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, *, scene: Scene | str | Path, solver: str,
                 config: BaseModel | Mapping | None, obs_shape: tuple[int, int] | None,
                 h_max: float | None, speed_max: float | None, report_timing: bool,
                 render_mode: str | None):
        if solver not in SOLVER_KINDS:
            raise ValueError(f"solver must be one of {SOLVER_KINDS}, got {solver!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.solver_kind = solver
        self.report_timing = bool(report_timing)
        self.base_scene = self._episode_scene(load_scene(scene))
        self._solver: Solver = make_solver(solver, self.base_scene, config)
        self.config = self._solver.config
        speed_max = speed_bound(self.base_scene) if speed_max is None else float(speed_max)
        h_max = thickness_bound(self.base_scene, speed_max) if h_max is None else float(h_max)
        self._adapter = ObservationAdapter(self.base_scene.obs_shape(), obs_shape, h_max, speed_max)
        self.observation_space = self._adapter.space
        self._obs: Observation = self._solver.observe()
        self._diagnostics: dict[str, float] = self._solver.diagnostics()

    @property
    def scene(self) -> Scene:
        """The scene of the current episode."""
        return self._solver.scene

    @property
    def solver(self) -> Solver:
        """The solver running the current episode."""
        return self._solver

    def _episode_scene(self, scene: Scene) -> Scene:
        """The scene an episode runs (subclasses adapt it, e.g. clear the inlet schedule)."""
        return scene

    def _start_episode(self, seed: int | None, options: Mapping[str, Any] | None) -> int:
        """Seed, build the episode's scene and solver, reset it; returns the solver's seed."""
        super().reset(seed=seed)
        scene = self._episode_scene(override_scene(self.base_scene, options))
        if scene.obs_shape() != self.base_scene.obs_shape():
            raise SceneOverrideError(
                "reset(options=...) changes the observation grid from "
                f"{self.base_scene.obs_shape()} to {scene.obs_shape()} cells; the domain and "
                "obs_dx must keep the grid's shape"
            )
        solver_seed = int(self.np_random.integers(2**31 - 1))
        if scene != self._solver.scene:
            self._solver = make_solver(self.solver_kind, scene, self.config)
        self._obs = self._solver.reset(seed=solver_seed)
        self._diagnostics = self._solver.diagnostics()
        return solver_seed

    def _info(self, obs: Observation, diagnostics: Mapping[str, float], clipped: int,
              timing: Mapping[str, float] | None = None) -> dict[str, Any]:
        """Step info: t (s), inlet, the defined (finite) diagnostics, clipped cell count, timing."""
        info: dict[str, Any] = {
            "t": float(obs.t),
            "inlet": bool(obs.inlet),
            "diagnostics": {k: float(v) for k, v in diagnostics.items() if math.isfinite(v)},
            "clipped_cells": int(clipped),
        }
        if self.report_timing and timing:
            info.update({k: float(v) for k, v in timing.items()})
        return info

    def _particles(self) -> np.ndarray | None:
        """Particle centres (x, y), (n, 2) m, for the render when the solver has particles."""
        particles = getattr(self._solver, "particle_positions", None)
        return None if particles is None else np.asarray(particles()["positions"])[:, :2]

    def render(self) -> np.ndarray | None:
        """RGB array of the current thickness map (render_mode="rgb_array"), else None."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; make the env with "
                            "render_mode='rgb_array'")
            return None
        h_scale = RENDER_THICKNESS_SCALE * self.scene.inlet.h0
        return render_thickness_map(self._obs, self.scene, h_scale=h_scale,
                                    particles=self._particles())
