"""The job runner: failures become JobError, and a stop request interrupts a solver step."""

from __future__ import annotations

import threading
import time
from unittest import mock

import pytest
from service_cases import TINY_CONFIG, TINY_SCENE

from server.schemas import JobRequest
from server.workers import JobError, JobStopped, _StoppableSolver, execute_job
from solvers import SolverDivergedError


class SlowSolver:
    """Stands in for a solver whose step is a long Python loop over time steps."""

    t = 0.0

    def step(self, duration, inlet=None):
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:  # bytecode boundaries, like a solver's dt loop
            pass
        return "observation"


def test_stop_interrupts_a_step_within_a_fraction_of_a_second():
    stop = threading.Event()
    solver = _StoppableSolver(SlowSolver(), stop.is_set)
    threading.Timer(0.2, stop.set).start()
    t0 = time.monotonic()
    with pytest.raises(JobStopped):
        solver.step(10.0)
    assert time.monotonic() - t0 < 0.6
    with pytest.raises(JobStopped):  # and every later step refuses to start
        solver.step(0.01)
    solver.close()


def test_a_stop_between_steps_never_fires_outside_a_step():
    stop = threading.Event()
    solver = _StoppableSolver(SlowSolver(), stop.is_set)
    assert solver.step(0.05) == "observation"
    stop.set()
    time.sleep(0.3)  # the watcher sees the flag while no step runs: nothing is raised here
    with pytest.raises(JobStopped):
        solver.step(0.01)
    solver.close()


def test_a_diverging_solver_fails_the_job_naming_time_and_place(tmp_path):
    spec = JobRequest(scene=TINY_SCENE, config=TINY_CONFIG).resolve().model_dump(mode="json")
    diverged = SolverDivergedError("negative thickness", t=0.123, where="cell (i=3, j=4)")
    with mock.patch("solvers.make_solver", side_effect=diverged):
        with pytest.raises(JobError, match=r"SolverDivergedError: negative thickness at t=0.123 s, cell"):
            execute_job(spec, str(tmp_path / "run.h5"), lambda: False)
