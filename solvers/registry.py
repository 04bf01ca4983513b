"""The solver kinds granflow knows: name -> config model, solver class and cost estimate.

Adding a kind is one :class:`SolverKind` entry in :data:`SOLVERS`. The entries name their
parts as ``"module:attribute"`` and import them on first use, so listing the kinds (the
HTTP client, the schemas) imports no solver code and no numba.

``make_solver(kind, scene, config)`` builds a reset solver; ``estimate_cost(kind, scene,
config)`` says what it would allocate (compute cells, expected particles) without building it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from .presets import load_scene
from .scene import Scene

if TYPE_CHECKING:
    from .base import Solver

__all__ = [
    "SOLVERS",
    "SOLVER_KINDS",
    "SolverCost",
    "SolverKind",
    "config_model",
    "estimate_cost",
    "make_solver",
    "solver_kind",
]


@dataclass(frozen=True)
class SolverCost:
    """What a solver would allocate for a scene, estimated from the solver's own sizing code.

    ``cells``: compute-grid cells; ``particles``: simulated particles expected in the
    domain; ``basis``: the settings that set them, for messages (e.g. ``"config.dx = 0.001 m"``).
    """

    cells: float = 0.0
    particles: float = 0.0
    basis: str = ""


@dataclass(frozen=True)
class SolverKind:
    """One solver kind; ``config``, ``solver`` and ``cost`` are ``"module:attribute"`` paths.

    ``cost`` names a function ``(scene, config) -> SolverCost``.
    """

    name: str
    config: str
    solver: str
    cost: str

    def config_model(self) -> type[BaseModel]:
        return _load(self.config)

    def solver_class(self) -> type[Solver]:
        return _load(self.solver)

    def cost_function(self) -> Callable[[Scene, BaseModel], SolverCost]:
        return _load(self.cost)


SOLVERS: dict[str, SolverKind] = {
    kind.name: kind
    for kind in (
        SolverKind(
            name="continuum",
            config="solvers.continuum.config:ContinuumConfig",
            solver="solvers.continuum.solver:ContinuumSolver",
            cost="solvers.continuum.cost:estimate_cost",
        ),
        SolverKind(
            name="dem",
            config="solvers.dem.config:DEMConfig",
            solver="solvers.dem.solver:DEMSolver",
            cost="solvers.dem.cost:estimate_cost",
        ),
        SolverKind(
            name="lammps",
            config="solvers.lammps.config:LammpsConfig",
            solver="solvers.lammps.solver:LammpsSolver",
            cost="solvers.lammps.solver:estimate_cost",
        ),
    )
}
"""Every solver kind, by name."""

SOLVER_KINDS: tuple[str, ...] = tuple(SOLVERS)
"""The kind names, in registry order."""


@cache
def _load(path: str) -> Any:
    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)


def solver_kind(kind: str) -> SolverKind:
    """The registry entry of ``kind``; ValueError listing the known kinds otherwise."""
    try:
        return SOLVERS[kind]
    except (KeyError, TypeError):
        raise ValueError(f"solver kind must be one of {SOLVER_KINDS}, got {kind!r}") from None


def config_model(kind: str) -> type[BaseModel]:
    """The pydantic config model of solver ``kind``."""
    return solver_kind(kind).config_model()


def _config(kind: str, config: BaseModel | Mapping | None) -> BaseModel:
    model = config_model(kind)
    if config is None:
        return model()
    if isinstance(config, Mapping):
        return model.model_validate(dict(config))
    if not isinstance(config, model):
        raise TypeError(f"config for the {kind} solver must be a {model.__name__} or a mapping")
    return config


def estimate_cost(kind: str, scene: Scene, config: BaseModel | Mapping | None = None) -> SolverCost:
    """Cells and particles solver ``kind`` would allocate for ``scene``, without building it."""
    return solver_kind(kind).cost_function()(scene, _config(kind, config))


def make_solver(kind: str, scene: Scene | str, config: BaseModel | Mapping | None = None) -> Solver:
    """Build a solver of ``kind`` (one of :data:`SOLVER_KINDS`) for ``scene`` (a Scene, preset or file).

    ``config`` is the solver's config model, a mapping validated into it, or None
    for the defaults. The solver is returned reset to t = 0.
    """
    entry = solver_kind(kind)
    config = _config(kind, config)
    solver = entry.solver_class()(load_scene(scene), config)
    solver.reset()
    return solver
