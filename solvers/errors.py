"""granflow's exception tree: every error granflow raises derives from :class:`GranflowError`.

Solvers: SolverDivergedError, StabilityLimitError, SceneNotSupportedError; scenes:
``solvers.overrides.SceneOverrideError``; LAMMPS: ``solvers.lammps.process.LammpsError``;
the server: ``server.limits.LimitError`` (and DiskSpaceError), ``server.schemas.RequestError``,
``server.sessions.SessionLimitError``, ``server.workers.JobError``,
``server.session_host.HostDiedError`` and SessionStateError, ``server.runfiles.RunFileError``,
``server.datadir.DataDirInUseError``. Each keeps its builtin base (ValueError, RuntimeError)
where it had one, so existing handlers still catch it.
"""

from __future__ import annotations

__all__ = ["GranflowError", "SceneNotSupportedError", "SolverDivergedError", "SolverStopped", "StabilityLimitError"]


class GranflowError(Exception):
    """Base class of every error granflow raises (solvers, scenes, LAMMPS, the server)."""


class SolverDivergedError(GranflowError):
    """The numerical solution became invalid (NaN, infinite or negative thickness).

    Carries the simulated time ``t`` (s) and the place ``where`` (a description such
    as ``"cell (i=12, j=40) at x=0.1745 m, y=0.0810 m"``).
    """

    def __init__(self, message: str, *, t: float, where: str):
        super().__init__(f"{message} at t={t:.6g} s, {where}")
        self.t = t
        self.where = where


class StabilityLimitError(GranflowError, ValueError):
    """A requested numerical setting exceeds the solver's stability limit."""


class SolverStopped(Exception):
    """A step ended early because its stop check (``Solver.stop_when``) asked it to.

    Not a failure: the solver holds a valid state at time ``t`` (s), between two of its
    time steps.
    """

    def __init__(self, t: float):
        super().__init__(f"stopped on request at t={t:.6g} s")
        self.t = t


class SceneNotSupportedError(GranflowError, ValueError):
    """A scene feature the chosen solver cannot model; ``field`` names it (e.g. ``initial[0].h``)."""

    def __init__(self, message: str, *, field: str):
        super().__init__(f"{field}: {message}")
        self.field = field
