"""What both granflow envs share: a solver built from a scene and a config, the observation
space, per-episode scene overrides and randomisation, seeding, step info and rendering.

The envs hold no physics: every number comes from a solver made by
:func:`solvers.make_solver`, the observation bounds from :mod:`solvers.bounds`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Generic, TypeVar

import gymnasium as gym
import numpy as np
from pydantic import BaseModel

from solvers import SOLVER_KINDS, Observation, Scene, Solver, load_scene, make_solver
from solvers.bounds import speed_bound, thickness_bound

from .observations import ObservationAdapter
from .overrides import SceneOverrideError, override_scene
from .randomization import SceneRandomization
from .render import render_thickness_map

__all__ = ["ActType", "ObsType", "SolverEnv"]

ObsType = dict[str, np.ndarray]
"""An observation: float32 arrays ``h``, ``u``, ``v`` (ny, nx) and ``V_pa`` (1,)."""
ActType = TypeVar("ActType")

RENDER_THICKNESS_SCALE = 4.0
"""Top of the render colour scale in units of the inlet thickness h0."""


class SolverEnv(gym.Env[ObsType, ActType], Generic[ActType]):
    """Base of the granflow envs (not registered itself).

    Keywords common to both envs:

    * ``scene``: a :class:`~solvers.Scene`, a preset name or a scene file;
    * ``solver``: "continuum" or "dem"; ``config``: that solver's config model or a
      mapping of its fields (None: the env's ``default_configs`` entry for the solver,
      else the solver's own defaults);
    * ``obs_shape``: (ny, nx) to block-average the observation grid onto (None: the
      scene's grid); ``h_max`` (m) and ``speed_max`` (m/s): observation bounds (None: the
      estimates of :mod:`solvers.bounds` for the scene given here, or for the thickest,
      fastest scene ``randomize`` can draw; raise them when ``reset(options=...)`` makes
      the flow thicker or faster);
    * ``randomize``: a :class:`~granflow_env.randomization.SceneRandomization` (or a
      mapping of its fields): scene quantities drawn anew from the env's seeded generator
      at every reset (None: the same scene every episode). ``reset(options=...)`` fields
      apply on top of the drawn ones; ``options={"randomize": {...}}`` replaces the
      ranges for one episode;
    * ``report_timing``: put the step's wall times (s) in ``info`` (default off: they
      differ from run to run, which Gymnasium's determinism checks reject);
    * ``render_mode``: None or "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}
    default_configs: dict[str, dict[str, Any]] = {}
    """Config fields per solver kind used when ``config`` is None (empty: the solver's own)."""

    def __init__(self, *, scene: Scene | str | Path, solver: str,
                 config: BaseModel | Mapping | None, obs_shape: tuple[int, int] | None,
                 h_max: float | None, speed_max: float | None,
                 randomize: SceneRandomization | Mapping | None, report_timing: bool,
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
        self.randomize = self._randomization(randomize)
        if config is None:
            config = self.default_configs.get(solver)
        self._solver: Solver = make_solver(solver, self.base_scene, config)
        self.config = self._solver.config
        self.extreme_scene = (self.randomize.extreme_scene(self.base_scene) if self.randomize
                              else self.base_scene)
        """The thickest, fastest scene the env draws (the base scene without ``randomize``)."""
        speed_max = speed_bound(self.extreme_scene) if speed_max is None else float(speed_max)
        h_max = thickness_bound(self.extreme_scene) if h_max is None else float(h_max)
        self._adapter = ObservationAdapter(self.base_scene.obs_shape(), obs_shape, h_max, speed_max)
        self.observation_space = self._adapter.space
        self._latest: tuple[Observation, Mapping[str, float]]
        self._readings: Callable[[], tuple[Observation, Mapping[str, float]]] | None = None
        self._keep(self._solver.observe(), self._solver.diagnostics())

    @property
    def scene(self) -> Scene:
        """The scene of the current episode."""
        return self._solver.scene

    @property
    def solver(self) -> Solver:
        """The solver running the current episode."""
        return self._solver

    def close(self) -> None:
        """Release the solver (its work arrays); stepping or resetting afterwards raises."""
        self._solver = None
        self._closed = True
        super().close()

    def _check_open(self) -> None:
        if getattr(self, "_closed", False):
            raise RuntimeError(f"{type(self).__name__} is closed (close() released its solver): "
                               "make a new env")

    def _randomization(self, randomize: SceneRandomization | Mapping | None,
                       ) -> SceneRandomization | None:
        """``randomize`` as a model checked against the base scene (None: no randomisation)."""
        if randomize is None:
            return None
        try:
            model = (randomize if isinstance(randomize, SceneRandomization)
                     else SceneRandomization.model_validate(dict(randomize)))
            model.check(self.base_scene)
        except ValueError as err:  # pydantic's ValidationError and the family checks
            raise SceneOverrideError(f"randomize gives an invalid scene family: {err}") from err
        return model

    def _episode_scene(self, scene: Scene) -> Scene:
        """The scene an episode runs (subclasses adapt it, e.g. clear the inlet schedule)."""
        return scene

    def _start_episode(self, seed: int | None, options: Mapping[str, Any] | None) -> int:
        """Seed, build the episode's scene and solver, reset it; returns the solver's seed."""
        self._check_open()
        super().reset(seed=seed)
        options = dict(options or {})
        randomize = self.randomize
        if "randomize" in options:
            randomize = self._randomization(options.pop("randomize"))
        scene = self.base_scene
        if randomize is not None:
            scene = override_scene(scene, randomize.draw(scene, self.np_random), source="randomize")
        scene = self._episode_scene(override_scene(scene, options))
        if scene.obs_shape() != self.base_scene.obs_shape():
            raise SceneOverrideError(
                "reset(options=...) changes the observation grid from "
                f"{self.base_scene.obs_shape()} to {scene.obs_shape()} cells; the domain and "
                "obs_dx must keep the grid's shape"
            )
        solver_seed = int(self.np_random.integers(2**31 - 1))
        if not self._solver.rescene(scene):  # a new solver only for a new layout
            self._solver = make_solver(self.solver_kind, scene, self.config)
        self._keep(self._solver.reset(seed=solver_seed), self._solver.diagnostics())
        return solver_seed

    def _keep(self, obs: Observation, diagnostics: Mapping[str, float]) -> None:
        """Make ``obs`` and ``diagnostics`` the env's latest solver readings."""
        self._latest, self._readings = (obs, diagnostics), None

    def _keep_readings(self, readings: Callable[[], tuple[Observation, Mapping[str, float]]]) -> None:
        """Keep the latest solver readings as ``readings()`` (observation, diagnostics), made
        when first read: a native vector env's sub-env, whose steps read the batch's arrays."""
        self._readings = readings

    @property
    def _obs(self) -> Observation:
        """The latest solver observation (the last step's or reset's)."""
        return self._latest_readings()[0]

    @property
    def _diagnostics(self) -> Mapping[str, float]:
        """The latest solver diagnostics (the last step's or reset's)."""
        return self._latest_readings()[1]

    def _latest_readings(self) -> tuple[Observation, Mapping[str, float]]:
        if self._readings is not None:
            self._keep(*self._readings())
        return self._latest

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
