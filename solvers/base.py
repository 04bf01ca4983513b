"""The stepping interface shared by every granflow solver, and the solver registry.

``make_solver(kind, scene, config)`` builds a solver; every solver then offers

* ``reset(seed=None) -> Observation``: back to t = 0 (empty chute);
* ``step(duration, inlet=None) -> Observation``: advance ``duration`` simulated
  seconds, after switching the inlet on/off when ``inlet`` is given; the scene's
  inlet schedule switches the inlet at its times during the step;
* ``observe() -> Observation`` and ``diagnostics() -> dict[str, float]``;
* ``describe() -> dict``: the model and the reductions chosen for the scene, with reasons.

Subclasses implement ``_reset``, ``_advance_to``, ``observe``, ``diagnostics`` and
``describe``; the inlet schedule logic lives here once.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping
from typing import Any, ClassVar

from pydantic import BaseModel

from .observation import Observation
from .scene import Scene, load_scene

__all__ = ["Solver", "SOLVER_KINDS", "make_solver", "config_model"]

SOLVER_KINDS = ("continuum", "dem", "lammps")

_TIME_EPS = 1e-12


class Solver(abc.ABC):
    """Common orchestration: time, inlet state and the scene's inlet schedule."""

    kind: ClassVar[str]

    def __init__(self, scene: Scene, config: BaseModel):
        self.scene = scene
        self.config = config
        self._t = 0.0
        self._inlet_on = scene.inlet_on_at(0.0)

    @property
    def t(self) -> float:
        """Simulated time, s."""
        return self._t

    @property
    def inlet_on(self) -> bool:
        """Whether the inlet is delivering material now."""
        return self._inlet_on

    def reset(self, seed: int | None = None) -> Observation:
        """Restart at t = 0 with an empty chute; ``seed`` fixes any randomness."""
        self._t = 0.0
        self._inlet_on = self.scene.inlet_on_at(0.0)
        self._reset(seed)
        return self.observe()

    def step(self, duration: float, inlet: bool | None = None) -> Observation:
        """Advance ``duration`` s (> 0); ``inlet`` switches the inlet first when given."""
        if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a finite number of seconds > 0, got {duration!r}")
        if inlet is not None:
            self._inlet_on = bool(inlet)
        t_stop = self._t + float(duration)
        for switch in self.scene.inlet_schedule:
            if self._t + _TIME_EPS < switch.t <= t_stop + _TIME_EPS:
                self._advance_to(min(switch.t, t_stop))
                self._t = min(switch.t, t_stop)
                self._inlet_on = switch.on
        if t_stop > self._t + _TIME_EPS:
            self._advance_to(t_stop)
        self._t = t_stop
        return self.observe()

    @abc.abstractmethod
    def _reset(self, seed: int | None) -> None:
        """Set the state to t = 0."""

    @abc.abstractmethod
    def _advance_to(self, t_stop: float) -> None:
        """Integrate from ``self.t`` to exactly ``t_stop`` with the current inlet state."""

    @abc.abstractmethod
    def observe(self) -> Observation:
        """The current state on the scene's observation grid."""

    @abc.abstractmethod
    def diagnostics(self) -> dict[str, float]:
        """Diagnostics of the current state (see :mod:`solvers.diagnostics`) plus masses, kg."""

    @abc.abstractmethod
    def describe(self) -> dict[str, Any]:
        """What model and reductions this solver runs for its scene, and why."""


def config_model(kind: str) -> type[BaseModel]:
    """The pydantic config model of solver ``kind``."""
    if kind == "continuum":
        from .continuum.config import ContinuumConfig

        return ContinuumConfig
    if kind == "dem":
        from .dem.config import DEMConfig

        return DEMConfig
    if kind == "lammps":
        from .lammps.config import LammpsConfig

        return LammpsConfig
    raise ValueError(f"solver kind must be one of {SOLVER_KINDS}, got {kind!r}")


def make_solver(kind: str, scene: Scene | str, config: BaseModel | Mapping | None = None) -> Solver:
    """Build a solver of ``kind`` ("continuum", "dem" or "lammps") for ``scene`` (a Scene, preset or file).

    ``config`` is the solver's config model, a mapping validated into it, or None
    for the defaults. The solver is returned reset to t = 0.
    """
    model = config_model(kind)
    scene = load_scene(scene)
    if config is None:
        config = model()
    elif isinstance(config, Mapping):
        config = model.model_validate(dict(config))
    elif not isinstance(config, model):
        raise TypeError(f"config for the {kind} solver must be a {model.__name__} or a mapping")
    if kind == "continuum":
        from .continuum.solver import ContinuumSolver as cls
    elif kind == "lammps":
        from .lammps.solver import LammpsSolver as cls
    else:
        from .dem.solver import DEMSolver as cls
    solver = cls(scene, config)
    solver.reset()
    return solver
