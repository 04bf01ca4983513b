"""The stepping interface shared by every granflow solver.

Solvers are built by :func:`solvers.registry.make_solver`; every solver offers

* ``reset(seed=None) -> Observation``: back to t = 0 (empty chute);
* ``rescene(scene) -> bool``: take a new scene without a new solver where it can (then reset);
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
from collections.abc import Callable
from typing import Any, ClassVar

from pydantic import BaseModel

from .errors import SolverStopped
from .observation import Observation
from .scene import Scene

__all__ = ["Solver"]

_TIME_EPS = 1e-12


class Solver(abc.ABC):
    """Common orchestration: time, inlet state and the scene's inlet schedule."""

    kind: ClassVar[str]

    def __init__(self, scene: Scene, config: BaseModel):
        self.scene = scene
        self.config = config
        self._t = 0.0
        self._inlet_on = scene.inlet_on_at(0.0)
        self._should_stop: Callable[[], bool] | None = None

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

    def rescene(self, scene: Scene) -> bool:
        """Make ``scene`` this solver's scene if the solver can run it as a new one built for
        it would (here: an equal scene; a subclass may take more), to be reset before the
        next step; whether it did (False: build a new solver)."""
        return scene == self.scene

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

    def stop_when(self, should_stop: Callable[[], bool] | None) -> None:
        """Make ``step`` end early once ``should_stop()`` is true (None: never).

        It is polled between two solver time steps, so it must be cheap; the step then
        raises :class:`SolverStopped` with the solver at that time step.
        """
        self._should_stop = should_stop

    def _stop_point(self, t: float) -> None:
        """Called by subclasses between two time steps, at simulated time ``t`` (s)."""
        if self._should_stop is not None and self._should_stop():
            self._t = t
            raise SolverStopped(t)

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
